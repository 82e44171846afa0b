"""The simulator's side of lockstep: the instants its run stops at. Pure
Python, no ROS; the node and the in-process mode use it.

A run goes from one instant to the next (:meth:`RunSchedule.target`): a
``/clock`` tick every ``clock_period_s``, a sync point every
``sync_period_s`` (when the run syncs) and a floor view every
``view_period_s`` (when on), up to ``end_s``. At a sync point the node saves
its checkpoint, then holds sim time until the tuner's step for it is out
(the tuner's rules: :mod:`esc_tuner_node.lockstep`); the in-process mode runs
the tuner's step there. The schedule's state goes into a checkpoint
(:meth:`to_dict`), so a resumed run stops at the same instants.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

_EPS_S = 1e-9


@dataclass(frozen=True)
class Reached:
    """What falls due at an instant: a floor view, a sync point (its time, or None)."""

    view: bool
    sync: float | None


class RunSchedule:
    """The instants of a run to ``end_s`` (``math.inf``: until stopped); a
    period of None (sync, view) turns that kind of instant off. ``saved``
    (:meth:`to_dict` of a checkpoint) goes on from where that run was."""

    def __init__(self, end_s: float, clock_period_s: float, sync_period_s: float | None = None,
                 view_period_s: float | None = None, saved: Mapping[str, float | None] | None = None):
        saved = saved or {}
        self.end_s, self.clock_period_s = end_s, clock_period_s
        self.sync_period_s, self.view_period_s = sync_period_s, view_period_s
        self.next_clock = _saved(saved, "next_clock", clock_period_s)
        self.next_sync = _saved(saved, "next_sync", sync_period_s) if sync_period_s else math.inf
        self.next_view = _saved(saved, "next_view", 0.0) if view_period_s else math.inf

    def target(self) -> float:
        """The next instant to run to."""
        return min(self.next_clock, self.end_s, self.next_sync)

    def reached(self, t: float) -> Reached:
        """The run is at instant ``t`` (the last :meth:`target`): what is due
        there. The counters move on past it, except a sync point's, which
        moves on at :meth:`synced` (a checkpoint saved at the sync point
        still names it, so a resumed run waits there again)."""
        view = t >= self.next_view - _EPS_S
        if view:
            assert self.view_period_s is not None
            self.next_view += self.view_period_s
        if t >= self.next_clock - _EPS_S:
            self.next_clock += self.clock_period_s
        return Reached(view, self.next_sync if t >= self.next_sync - _EPS_S else None)

    def synced(self) -> None:
        """The sync point just reached is done."""
        assert self.sync_period_s is not None
        self.next_sync += self.sync_period_s

    def to_dict(self) -> dict[str, float | None]:
        """The schedule's state for a checkpoint."""
        return {"next_clock": self.next_clock, "next_sync": self.next_sync if self.sync_period_s else None,
                "next_view": self.next_view if self.view_period_s else None}


def _saved(saved: Mapping[str, float | None], key: str, default: float) -> float:
    value = saved.get(key)
    return float(default if value is None else value)
