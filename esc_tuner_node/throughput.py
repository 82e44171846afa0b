"""Throughput over an interval, from the windows that measured it. Pure Python, no ROS.

The one definition behind the tuner's ``y_k``, the in-process mode, run
summaries, the experiments and the sweeps. A window is a mapping with
``t_start``, ``t_end`` (sim seconds) and ``completed`` (a ``summary.json``
window row). It counts when it lies inside the interval, to within
``TIME_EPS_S``; a window that straddles either end counts for neither side,
so retrievals made under earlier parameters never enter an interval's mean.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any, NamedTuple

TIME_EPS_S = 1e-6


class Measurement(NamedTuple):
    """Retrievals per hour over the windows that count (NaN when none does) and the seconds they cover."""

    rate_per_hour: float
    covered_s: float

    def covers(self, span_s: float) -> bool:
        """True when the windows cover ``span_s`` seconds: the whole interval was measured
        (the tuner steps the law only then, and holds otherwise)."""
        return self.covered_s >= span_s - TIME_EPS_S


def interval_throughput(windows: Iterable[Mapping[str, Any]], t_from_s: float = 0.0,
                        t_to_s: float = math.inf) -> Measurement:
    """The throughput of the ``windows`` lying inside ``[t_from_s, t_to_s]``."""
    inside = [w for w in windows if w["t_start"] >= t_from_s - TIME_EPS_S and w["t_end"] <= t_to_s + TIME_EPS_S]
    covered_s = sum(w["t_end"] - w["t_start"] for w in inside)
    completed = sum(w["completed"] for w in inside)
    return Measurement(completed * 3600.0 / covered_s if covered_s > 0 else math.nan, covered_s)
