"""Robot motion times: a trapezoid speed profile, turns, lifts and lowers."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from mypy_extensions import mypyc_attr

if TYPE_CHECKING:
    from fc_sim_node.config import SimConfig


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class Kinematics:
    """Times (s) derived from a drive unit's figures and the floor's cell size.

    ``cell_s`` is the cruising time per cell, ``accel_pen_s`` the time lost
    starting or stopping, ``slide_s`` one cell with a pod from standstill to
    standstill plus aligning, ``crossing_s`` the time a robot takes to clear
    a lane crossing (moves on different axes of a 2 x 2 crossing overlap, so
    about one cell time).
    """

    __slots__ = ("cell_m", "speed_m_s", "accel_m_s2", "turn_s", "lift_s", "lower_s",
                 "cell_s", "accel_pen_s", "slide_s", "crossing_s")

    def __init__(self, cell_m: float, speed_m_s: float, accel_m_s2: float,
                 turn_s: float, lift_s: float, lower_s: float):
        self.cell_m, self.speed_m_s, self.accel_m_s2 = cell_m, speed_m_s, accel_m_s2
        self.turn_s, self.lift_s, self.lower_s = turn_s, lift_s, lower_s
        self.cell_s = cell_m / speed_m_s
        self.accel_pen_s = speed_m_s / (2.0 * accel_m_s2)
        self.slide_s = self.stop_to_stop_s(1) + turn_s
        self.crossing_s = cell_m / speed_m_s

    def walk_end(self, start_s: float, a: tuple[float, float], b: tuple[float, float]) -> float:
        """When a robot leaving at ``start_s`` unladen under the pods from cell
        ``a`` reaches cell ``b``: Manhattan distance, standstill to standstill,
        one turn."""
        return start_s + self.stop_to_stop_s(abs(a[0] - b[0]) + abs(a[1] - b[1])) + self.turn_s

    def stop_to_stop_s(self, cells: float) -> float:
        """Travel time of ``cells`` from standstill to standstill (0 for none)."""
        if cells <= 0:
            return 0.0
        d, v, a = cells * self.cell_m, self.speed_m_s, self.accel_m_s2
        if d >= v * v / a:
            return d / v + v / a
        return 2.0 * math.sqrt(d / a)


def run_kinematics(cell_m: float, config: SimConfig) -> Kinematics:
    """The kinematics of a run on cells of ``cell_m`` metres with ``config``'s drive unit."""
    return Kinematics(cell_m, config.speed_m_s, config.accel_m_s2, config.turn_s, config.lift_s, config.lower_s)


def operational_weights(kin: Kinematics) -> tuple[float, float]:
    """The plan cost's ``(alpha, beta)`` in seconds of robot time: what one
    SLIDE and one LIFT cost a crew robot in this model (fc_sim_node/digout.py,
    ``step_times``), so that ``alpha * n_slide + beta * n_lift`` is the
    robot-seconds of a plan's moves inside the block and ``gamma`` is a DIG's
    cost in the same unit (the paper: alpha and beta "fixed based on
    operational considerations").

    - ``alpha`` = ``slide_s`` = ``stop_to_stop_s(1) + turn_s``: the lifted
      pod carried one cell, standstill to standstill, and the robot aligned.
    - ``beta`` = ``stop_to_stop_s(1) + turn_s + lift_s``: the robot walks one
      cell under the pods to the pod (the usual distance from where it
      lowered the one before), turns and lifts it.

    LOWER is left out, as in the paper's cost: a plan lowers every pod it
    lifts but does not dig or bring out (``n_lower = n_lift - n_dig - 1``),
    so its ``lower_s`` would only move from ``gamma`` to ``beta``. With the
    defaults (1.2 m cells, 1.5 m/s, 1 m/s^2, 2 s turn, 1.5 s lift): alpha
    4.19 s, beta 5.69 s.
    """
    walk = kin.stop_to_stop_s(1) + kin.turn_s
    return kin.slide_s, walk + kin.lift_s
