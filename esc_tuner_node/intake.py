"""Which ``/throughput`` windows the tuner takes. Pure Python, no ROS.

A window is a row ``{"t_start", "t_end", "completed"}`` (sim seconds,
retrievals), as :func:`esc_tuner_node.throughput.interval_throughput` reads
it. The tuner (:mod:`esc_tuner_node.node`) trusts none: :class:`WindowIntake`
checks each against sim time and against the windows taken before it, and only
a window it accepts can reach the law or the state file. The checks, in order:

- **Ahead of sim time** (``t_end`` after ``now``): the window waits, and is
  checked like any other once sim time reaches its end. ``/clock`` and
  ``/throughput`` are separate topics, so the simulator's window ending at T
  can arrive before its ``/clock`` message for T; in lockstep the simulator
  never runs more than one update period past the tuner's clock (it stops at
  every sync point until the tuner has taken that update's windows, which it
  does only once its clock has reached them). A window ending more than
  ``horizon_s`` ahead (the node: one update period) is refused, and so is one
  that finds ``max_waiting`` windows waiting.
- **Sim time not known yet** (``now_s`` None: no ``/clock`` yet, as for a
  tuner respawned while the simulator holds at a sync point, publishing no
  ``/clock`` until that tuner's update): a window is checked at once when it
  ends at most ``horizon_s`` after the last window taken (the simulator's
  windows follow one another, and in lockstep it holds at the next sync
  point); one ending later waits for sim time.
- **Stale**: it ends at or before the end of the last window taken (at first,
  ``since_s``: the start of the interval being measured). Already measured,
  a duplicate, or older.
- **Overlapping**: it starts before the end of the last window taken. The
  simulator's windows tile sim time, in order, on one reliable topic, so a
  window overlapping one already taken (or filling a gap behind it) is not
  one of them.
- **Beyond the floor**: more retrievals than the stations can pick,
  ``completed > RATE_MARGIN * pick_capacity * max(span, RATE_SPAN_S) / 3600``
  with ``pick_capacity`` the stations' mean pick capacity per hour
  (:attr:`fc_sim_node.floor.Floor.pick_capacity`; 0 = no check).

A refused window changes nothing: it is as if it never came.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any, NamedTuple

from esc_tuner_node.throughput import TIME_EPS_S

RATE_MARGIN = 2.0
"""A window may complete up to this multiple of the stations' pick capacity.
Pick times are random (gamma, cv 0.5 on the shipped maps), so a window can beat
the mean capacity by chance: the highest of 93,480 recorded 60-s windows on the
shipped maps was 1.125 times it (MAP1). Twice it still refuses any count that
would move the law far in one update."""
RATE_SPAN_S = 60.0
"""A window shorter than this is judged over this span: whether a station
finishes a pick inside a few seconds is luck, so a short window's rate says
little about the floor."""

STALE_WARNED_EVERY = 100
"""Stale windows are warned about once, then every this many (:class:`RefusalLog`)."""


class Refused(NamedTuple):
    """A window the intake will not take, and why; ``stale`` for one that is
    merely old (a restarted tuner receives many: they need no warning each)."""

    window: Mapping[str, Any]
    reason: str
    stale: bool = False


class WindowIntake:
    """The checks of the module docstring, for one tuner.

    ``since_s`` is the start of the interval being measured (nothing before
    it is taken), ``horizon_s`` how far ahead of sim time a window may end
    and still wait, ``pick_capacity`` the stations' pick capacity per hour
    (0 = no rate check), ``max_waiting`` how many windows may wait for sim
    time at once.
    """

    def __init__(self, since_s: float, horizon_s: float, pick_capacity: float = 0.0, max_waiting: int = 50) -> None:
        self._last_end = since_s
        self._horizon_s = horizon_s
        self._pick_capacity = pick_capacity
        self._max_waiting = max_waiting
        self._waiting: list[Mapping[str, Any]] = []

    def offer(self, window: Mapping[str, Any], now_s: float | None) -> tuple[list[Mapping[str, Any]], list[Refused]]:
        """A window has come at sim time ``now_s`` (None: not known yet).

        Returns the windows taken now, in time order (``window`` and any
        waiting ones now due), and those refused, with why.
        """
        if now_s is not None and window["t_end"] > now_s + self._horizon_s:
            return [], [self._too_far(window, now_s)]
        if not self._due(window, now_s) and len(self._waiting) >= self._max_waiting:
            return [], [Refused(window, f"ends at t={window['t_end']:g} s, after sim time, and "
                                        f"{len(self._waiting)} windows already wait for sim time")]
        self._waiting.append(window)
        return self.release(now_s)

    def release(self, now_s: float | None) -> tuple[list[Mapping[str, Any]], list[Refused]]:
        """Sim time is now ``now_s`` (None: not known yet): check the waiting
        windows now due, in time order, and refuse those sim time has left
        more than ``horizon_s`` behind (they came before it was known).
        Returns what :meth:`offer` does."""
        waiting, taken, refused = [], [], []
        for w in sorted(self._waiting, key=lambda w: w["t_end"]):  # stable: arrival order among equal ends
            if now_s is not None and w["t_end"] > now_s + self._horizon_s:
                refused.append(self._too_far(w, now_s))
            elif not self._due(w, now_s):
                waiting.append(w)
            elif (refusal := self._check(w)) is not None:
                refused.append(refusal)
            else:
                self._last_end = w["t_end"]
                taken.append(w)
        self._waiting = waiting
        return taken, refused

    def _due(self, window: Mapping[str, Any], now_s: float | None) -> bool:
        """Sim time has reached the window's end (not known: the window ends
        at most ``horizon_s`` after the last one taken)."""
        if now_s is None:
            return bool(window["t_end"] <= self._last_end + self._horizon_s + TIME_EPS_S)
        return bool(window["t_end"] <= now_s + TIME_EPS_S)

    def _too_far(self, window: Mapping[str, Any], now_s: float) -> Refused:
        return Refused(window, f"ends at t={window['t_end']:g} s, more than {self._horizon_s:g} s after "
                               f"sim time t={now_s:g} s")

    def _check(self, w: Mapping[str, Any]) -> Refused | None:
        """Why ``w``, which sim time has reached, is not taken, or None."""
        span = f"[{w['t_start']:g}, {w['t_end']:g}] s"
        if w["t_end"] <= self._last_end + TIME_EPS_S:
            return Refused(w, f"{span} ends by t={self._last_end:g} s, already measured", stale=True)
        if w["t_start"] < self._last_end - TIME_EPS_S:
            return Refused(w, f"{span} overlaps what was measured up to t={self._last_end:g} s")
        if self._pick_capacity > 0:
            allowed = RATE_MARGIN * self._pick_capacity * max(w["t_end"] - w["t_start"], RATE_SPAN_S) / 3600.0
            if w["completed"] > allowed:
                return Refused(w, f"{span} completed {w['completed']} retrievals, more than {allowed:g}: "
                                  f"{RATE_MARGIN:g} x the stations' pick capacity of {self._pick_capacity:g} "
                                  f"per hour")
        return None


class RefusalLog:
    """What to tell the user about refused windows: each one and why, but the
    stale ones (a restarted tuner receives up to 50 at once) only the first
    time and every :data:`STALE_WARNED_EVERY` after, with how many so far."""

    def __init__(self) -> None:
        self.stale = 0

    def warnings(self, refused: Iterable[Refused]) -> list[str]:
        """The warnings for ``refused``, in their order."""
        said = []
        for r in refused:
            if not r.stale:
                said.append(f"ignoring a throughput window: {r.reason}")
                continue
            self.stale += 1
            if self.stale == 1 or self.stale % STALE_WARNED_EVERY == 0:
                said.append(f"ignoring stale throughput windows ({self.stale} so far)")
        return said
