"""The simulator's hold at a lockstep sync point, without ROS: what holds
the run, when ``/clock`` is sent again, when to warn and when to give up.
The node feeds it the facts it sees and ``time.monotonic()``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

CLOCK_HOLD_S = 0.5
"""Wall seconds between /clock messages while sim time holds at a sync point."""
_EPS_S = 1e-6


@dataclass(frozen=True)
class Facts:
    """What the node sees at one look: the latest ``/esc/state``'s stamp (sim
    s), ``/throughput``'s subscribers, the parameter ``hold``."""

    esc_stamp_s: float
    subscribers: int
    hold: bool


def tuner_name(nodes: Iterable[str]) -> str:
    """The tuner as a hold's messages name it: ``<nodes> (/esc/state)``, the
    nodes that publish ``/esc/state`` (their full names, sorted, once each),
    or that none does."""
    names = sorted(set(nodes))
    return ", ".join(names) + " (/esc/state)" if names else "/esc/state (no node publishes it now)"


class SyncTimeout(Exception):
    """Nothing released the hold within its timeout; ``why`` names what held it."""

    def __init__(self, why: str, timeout_s: float):
        super().__init__(f"{why} within {timeout_s:g} s (sync_timeout_s); stopping the run")
        self.why = why


class SyncHold:
    """Sim time held at sync point ``t_sync`` from wall instant ``now_s``
    until ``/esc/state`` for it has arrived, ``/throughput`` has ``need``
    subscribers and ``hold`` is false (:meth:`released`). The node looks
    again (:meth:`look`) at ``next_look_s``, every ``CLOCK_HOLD_S``, after
    sending ``/clock`` again; a look warns every ``warn_period_s``, naming
    what holds the run, and raises SyncTimeout after ``timeout_s``."""

    def __init__(self, t_sync: float, need: int, timeout_s: float, warn_period_s: float, now_s: float):
        self.t_sync, self.need, self.timeout_s, self.t0 = t_sync, need, timeout_s, now_s
        self.next_look_s = now_s + min(CLOCK_HOLD_S, timeout_s)
        self._next_warn_s = now_s + warn_period_s

    def released(self, facts: Facts) -> bool:
        """Whether nothing holds the run any more."""
        return facts.esc_stamp_s >= self.t_sync - _EPS_S and facts.subscribers >= self.need and not facts.hold

    def why(self, facts: Facts, tuner: str) -> str:
        """What holds the run, the first of: the state of the ``tuner`` (its
        name as the graph lists it), the subscribers, ``hold``."""
        at = f"sync point t={self.t_sync:g} s"
        if facts.esc_stamp_s < self.t_sync - _EPS_S:
            return f"tuner {tuner} sent no state for {at}"
        if facts.subscribers < self.need:
            return f"/throughput has {facts.subscribers} of its {self.need} subscribers at {at}"
        return f"parameter hold is true (fc-run waits for a respawned recorder) at {at}"

    def look(self, now_s: float, facts: Facts, warn_period_s: float, tuner: Callable[[], str]) -> str | None:
        """A look at ``now_s`` (at or after ``next_look_s``, the run still
        held): the warning to give now (``<why>, after <n> s``), or None
        between warnings; the next warning is ``warn_period_s`` after this
        one. ``tuner()`` is asked only for a message. Raises SyncTimeout
        once ``timeout_s`` has passed."""
        self.next_look_s = min(now_s + CLOCK_HOLD_S, self.t0 + self.timeout_s)
        if now_s < self._next_warn_s and now_s - self.t0 < self.timeout_s:
            return None
        self._next_warn_s = now_s + warn_period_s
        why = self.why(facts, tuner())
        if now_s - self.t0 >= self.timeout_s:
            raise SyncTimeout(why, self.timeout_s)
        return f"{why}, after {now_s - self.t0:.0f} s"
