"""On-line simultaneous-perturbation stochastic approximation (Spall 1998). Pure Python, no ROS.

One iteration ``k`` takes two update periods: ``theta + c_k Delta_k`` is
applied for one, ``theta - c_k Delta_k`` for the next (each clipped to
[0, 1]), with ``Delta_k`` a Rademacher vector (each entry +-1) drawn from a
generator seeded by ``(seed, k)``, so no generator state needs saving. With
``y+`` and ``y-`` the two normalised throughputs measured::

    g_k         = (y+ - y-) / (2 c_k Delta_k)          per parameter
    theta_{k+1} = proj(theta_k + a_k g_k)              (ascent: throughput is maximised)
    a_k = a / (k + 1 + A) ** 0.602,  c_k = c / (k + 1) ** 0.101

Constants (docs/esc.md "Other tuners"): ``c`` is the ESC dither amplitude
(``settings.amplitude``, 0.10), so both probe the same distance; ``A`` is 10 %
of the iterations of an 8-h run at 300-s periods (:data:`EXPECTED_ITERATIONS`);
``a`` makes the first step the distance ESC moves in the same two periods for
the same gradient: ESC steps ``gain * dt * xi_lp`` a period with
``xi_lp ~ (amplitude / 2) dJ/dtheta``, so ``a_0 = gain * dt * amplitude``.
A held period (no measurement) repeats the same perturbed point.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from esc_tuner_node.checks import json_number
from esc_tuner_node.esc import EscSettings, TunedParameter
from esc_tuner_node.tuners import DEFAULT_SETTINGS, StepTuner, count, vector

ALPHA = 0.602
"""Exponent of the step gain a_k (Spall's practical value)."""
GAMMA = 0.101
"""Exponent of the perturbation size c_k (Spall's practical value)."""
EXPECTED_ITERATIONS = 48
"""Iterations of an 8-h run at 300-s periods (two periods each); A is 10 % of it."""
STABILITY_A = 0.1 * EXPECTED_ITERATIONS


class SpsaTuner(StepTuner):
    """SPSA on the normalised parameters (see the module docstring).

    Raises ValueError as :class:`esc_tuner_node.tuners.StepTuner` does, and for
    an integer parameter whose raw perturbation ``c * (upper - lower)`` is below
    0.5 (the rounded value would never move).
    """

    method = "spsa"

    def __init__(self, params: Sequence[TunedParameter], settings: EscSettings = DEFAULT_SETTINGS,
                 t_start_s: float = 0.0, seed: int = 0) -> None:
        super().__init__(params, settings, t_start_s, seed)
        self.c = settings.amplitude
        self.a = settings.gain * settings.dt_s * settings.amplitude * (1.0 + STABILITY_A) ** ALPHA
        for p in self.params:
            if p.integer and self.c * (p.upper - p.lower) < 0.5:
                raise ValueError(f"integer parameter {p.node}/{p.name}: perturbation "
                                 f"{self.c * (p.upper - p.lower):g} < 0.5 never changes the rounded value")
        self._theta = list(self._theta0)
        self._k = 0
        self._y_plus: float | None = None  # None: theta + c_k Delta is applied now
        self._g = [0.0] * len(self.params)

    def c_k(self) -> float:
        return float(self.c / (self._k + 1) ** GAMMA)

    def a_k(self) -> float:
        return float(self.a / (self._k + 1 + STABILITY_A) ** ALPHA)

    def delta(self) -> list[float]:
        """Delta_k: the Rademacher perturbation of iteration k."""
        rng = np.random.default_rng([self.seed, self._k])
        return [float(v) for v in rng.choice([-1.0, 1.0], size=len(self.params))]

    def _point(self) -> list[float]:
        sign = 1.0 if self._y_plus is None else -1.0
        return [t + sign * self.c_k() * d for t, d in zip(self._theta, self.delta())]

    def _estimate(self) -> list[float]:
        return list(self._theta)

    recenters = True

    def _recenter(self, index: int, x: float) -> None:
        self._theta[index] = x

    def _gradient(self) -> list[float]:
        return list(self._g)

    def _amplitude(self) -> float:
        return self.c_k()

    def _observe(self, y_n: float) -> None:
        if self._y_plus is None:
            self._y_plus = y_n
            return
        c_k, a_k = self.c_k(), self.a_k()
        g = [(self._y_plus - y_n) / (2.0 * c_k * d) for d in self.delta()]
        self._theta = [min(1.0, max(0.0, t + a_k * gi)) for t, gi in zip(self._theta, g)]
        self._g, self._k, self._y_plus = g, self._k + 1, None

    def _state(self) -> dict[str, Any]:
        return {"theta": list(self._theta), "k": self._k, "y_plus": self._y_plus, "g": list(self._g)}

    def _load(self, state: dict[str, Any]) -> None:
        n = len(self.params)
        theta = vector(state["theta"], "state.theta", n, 0.0, 1.0)
        g = vector(state["g"], "state.g", n)
        k = count(state["k"], "state.k")
        y_plus = None if state["y_plus"] is None else json_number(state["y_plus"], "state.y_plus")
        self._theta, self._g, self._k, self._y_plus = theta, g, k, y_plus
