"""Sliding-window UCB over a grid of the parameters (Garivier & Moulines 2011). Pure Python, no ROS.

The arms are the points of a grid, :data:`GRID_POINTS` levels per parameter
evenly spaced on [0, 1] (5 x 5 = 25 arms for two parameters). One pull per
update period: the arm chosen is applied over the next period and the
normalised throughput measured over it is its reward. Only the
:data:`WINDOW` most recent pulls count. An arm with no pull in the window is
played first; otherwise the arm with the largest::

    mean_i + EXPLORATION * sqrt(log(pulls in window) / pulls_i in window)

Ties go to the arm nearest theta_0, then to the lowest arm index (the grid in
row-major order), so the first pull is the grid point nearest theta_0 and the
policy is deterministic. The estimate reported as ``theta_hat`` is the arm
with the best mean in the window. A held period applies the same arm again.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from esc_tuner_node.checks import json_number
from esc_tuner_node.esc import EscSettings, TunedParameter
from esc_tuner_node.tuners import DEFAULT_SETTINGS, StepTuner, count

GRID_POINTS = 5
"""Levels per parameter: a step of 0.25 of the range, about the distance the
ESC law moves in an 8-h run, so the grid resolves what ESC can reach."""
WINDOW = 48
"""Pulls kept: 4 h at 300-s periods, about two pulls of each of 25 arms."""
EXPLORATION = 0.05
"""Scale of the UCB bonus in normalised throughput: UCB1's sqrt(2) assumes
rewards spread over [0, 1]; throughput normalised to about 1 varies by a few
per cent over the box and between 5-min periods, so the bonus is that size."""


class BanditTuner(StepTuner):
    """Sliding-window UCB on the grid (see the module docstring)."""

    method = "bandit"

    def __init__(self, params: Sequence[TunedParameter], settings: EscSettings = DEFAULT_SETTINGS,
                 t_start_s: float = 0.0, seed: int = 0) -> None:
        super().__init__(params, settings, t_start_s, seed)
        levels = np.linspace(0.0, 1.0, GRID_POINTS).tolist()
        self.arms = [list(a) for a in itertools.product(levels, repeat=len(self.params))]
        # Arm indices in tie-breaking order: nearest theta_0 first, then the lowest index.
        self._order = sorted(range(len(self.arms)), key=lambda i: (math.dist(self.arms[i], self._theta0), i))
        self._pulls: list[tuple[int, float]] = []  # (arm, y_n), oldest first
        self._arm = self._order[0]

    @property
    def pulls(self) -> list[tuple[int, float]]:
        """The (arm index, reward) pulls in the window, oldest first."""
        return list(self._pulls)

    def _point(self) -> list[float]:
        return list(self.arms[self._arm])

    def _estimate(self) -> list[float]:
        means = self._means()
        if not means:
            return self._point()
        return list(self.arms[max(self._order, key=lambda i: means.get(i, -math.inf))])

    def _means(self) -> dict[int, float]:
        rewards: dict[int, list[float]] = {}
        for arm, y in self._pulls:
            rewards.setdefault(arm, []).append(y)
        return {arm: sum(ys) / len(ys) for arm, ys in rewards.items()}

    def _observe(self, y_n: float) -> None:
        self._pulls = [*self._pulls, (self._arm, y_n)][-WINDOW:]
        self._arm = self._choose()

    def _choose(self) -> int:
        n = {arm: 0 for arm in range(len(self.arms))}
        for arm, _ in self._pulls:
            n[arm] += 1
        unpulled = [i for i in self._order if n[i] == 0]
        if unpulled:
            return unpulled[0]
        means, log_t = self._means(), math.log(len(self._pulls))
        # max() keeps the first of equal scores: the tie-breaking order.
        return max(self._order, key=lambda i: means[i] + EXPLORATION * math.sqrt(log_t / n[i]))

    def _state(self) -> dict[str, Any]:
        return {"pulls": [[arm, y] for arm, y in self._pulls], "arm": self._arm}

    def _load(self, state: dict[str, Any]) -> None:
        if not isinstance(state["pulls"], list) or len(state["pulls"]) > WINDOW:
            raise ValueError(f"state.pulls must be a list of at most {WINDOW}, got {state['pulls']!r}")
        pulls = []
        for i, pull in enumerate(state["pulls"]):
            if not isinstance(pull, list) or len(pull) != 2:
                raise ValueError(f"state.pulls[{i}] must be [arm, reward], got {pull!r}")
            arm = self._arm_index(pull[0], f"state.pulls[{i}][0]")
            pulls.append((arm, json_number(pull[1], f"state.pulls[{i}][1]")))
        self._pulls, self._arm = pulls, self._arm_index(state["arm"], "state.arm")

    def _arm_index(self, raw: object, where: str) -> int:
        arm = count(raw, where)
        if arm >= len(self.arms):
            raise ValueError(f"{where} must be an arm index below {len(self.arms)}, got {arm}")
        return arm
