"""The tuner's step rules: what it does at the end of each update interval.
Pure Python, no ROS; the node, the in-process mode and the tests use it.

The tuner measures ``[t_k, t_k + dt_s]`` from the throughput windows lying
inside it (:func:`esc_tuner_node.throughput.interval_throughput`) and, once
a window ends at or after ``t_k + dt_s``, closes the interval with one
:class:`Step`:

- **held** (``y`` NaN): the windows do not cover the whole interval; the
  tuner holds (its state does not change, the same values apply again);
- **measured**: a passive tuner (``active`` false) only reports ``y``;
- **held**, ``y`` kept: an operator set a tuned parameter
  (``manual_override hold``), or the law refused the step (it would
  overflow; such a step is not saved, so a restart measures it again);
- **update**: the law stepped; ``states`` are the values to apply now.

More than ``max_held_replay`` intervals with no window at all (a simulator
that was away) close in one held step. The simulator's side of lockstep (it
holds sim time at each sync point until the tuner's step for it is out) is
:class:`fc_sim_node.schedule.RunSchedule`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from esc_tuner_node.esc import ParameterState
from esc_tuner_node.throughput import TIME_EPS_S, interval_throughput
from esc_tuner_node.tuners import Tuner

MAX_HELD_REPLAY = 12
"""Intervals with no window at all that are held one by one (one warning and
one /esc/state each); a longer run of them is skipped in one hold."""


@dataclass(frozen=True)
class Step:
    """The close of one update interval at ``t`` (update ``index``).

    ``y`` is its throughput (NaN when not measured), ``states`` the values
    to apply (an update's; None otherwise), ``hold_reason`` why it held ('' for
    an update or a passive measurement), ``warning`` what to tell the user
    ('' for none), ``save`` whether the tuner's state is saved for it.
    """

    t: float
    index: int
    y: float
    states: list[ParameterState] | None = None
    hold_reason: str = ""
    warning: str = ""
    save: bool = True

    @property
    def applies(self) -> bool:
        """True for an update: its states are to be set on their nodes."""
        return self.states is not None


class UpdateSteps:
    """The update intervals of ``tuner``, every ``dt_s`` from its ``t_s``
    (a resumed tuner goes on from its saved interval).

    :meth:`offer` buffers windows; :meth:`next` closes the next interval they
    have measured, or returns None while it is still open.
    """

    def __init__(self, tuner: Tuner, dt_s: float, active: bool, max_held_replay: int = MAX_HELD_REPLAY):
        self.tuner, self.dt_s, self.active, self.max_held_replay = tuner, dt_s, active, max_held_replay
        self.t_k = tuner.t_s  # start of the interval being measured
        self.index = round(self.t_k / dt_s)
        self._windows: dict[float, Mapping[str, Any]] = {}  # t_end -> window row, not yet used

    def offer(self, windows: Iterable[Mapping[str, Any]]) -> None:
        """Windows (``t_start``, ``t_end``, ``completed``) for the intervals to come."""
        for w in windows:
            self._windows[w["t_end"]] = w

    def next(self, held_by: str = "") -> Step | None:
        """Close the next interval the windows have measured (see the module
        docstring); ``held_by`` names an operator's override that holds the
        tuner ('' for none). None while the interval is still open."""
        t_next = self.t_k + self.dt_s
        if not self._windows or max(self._windows) < t_next - TIME_EPS_S:
            return None
        empty = math.floor((min(w["t_start"] for w in self._windows.values()) - self.t_k + TIME_EPS_S) / self.dt_s)
        if empty > self.max_held_replay:
            return self._skip(empty)
        t_k = self.t_k
        ended = [w for t, w in self._windows.items() if t <= t_next + TIME_EPS_S]
        self._windows = {t: w for t, w in self._windows.items() if t > t_next + TIME_EPS_S}
        self.t_k, self.index = t_next, self.index + 1
        measured = interval_throughput(ended, t_k, t_next)
        if not measured.covers(self.dt_s):
            if self.active:
                self.tuner.hold(t_next)
            return Step(t_next, self.index, math.nan, hold_reason="missing throughput windows",
                        warning=f"update at t={t_next:g} s held: windows cover {measured.covered_s:g} of "
                                f"{self.dt_s:g} s")
        y = measured.rate_per_hour
        if not self.active:
            return Step(t_next, self.index, y)
        if held_by:
            self.tuner.hold(t_next)
            return Step(t_next, self.index, y, hold_reason=f"manual override: {held_by}; held until ~/resume")
        try:
            states = self.tuner.update(t_next, y)
        except ValueError as err:  # the step would overflow: refused, the interval holds
            self.tuner.hold(t_next)
            return Step(t_next, self.index, y, hold_reason=f"law step refused: {err}",
                        warning=f"update at t={t_next:g} s held: {err}", save=False)
        return Step(t_next, self.index, y, states=states)

    def _skip(self, n: int) -> Step:
        """Close ``n`` intervals with no window at all in one held step."""
        t_from, t_to = self.t_k, self.t_k + n * self.dt_s
        self.t_k, self.index = t_to, self.index + n
        if self.active:
            self.tuner.hold(t_to)
        return Step(t_to, self.index, math.nan, hold_reason=f"skipped {n} updates: no throughput windows",
                    warning=f"no throughput windows from t={t_from:g} to {t_to:g} s: {n} updates skipped in one hold")
