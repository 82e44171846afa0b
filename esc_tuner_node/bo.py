"""On-line Bayesian optimisation with Optuna over a sliding window. Pure Python, no ROS.

One ask/tell per update period: the point asked is applied over the next
period, and the normalised throughput measured over that period is told for
it. Only the :data:`WINDOW` most recent observations are kept, so the model
follows a floor that changes; each ask builds a fresh in-memory study from the
kept observations (``add_trial``) with a sampler seeded by ``(seed, number of
asks so far)``, so the study never holds an observation that has dropped out
and the state (window, pending point, count) resumes exactly. The first point
is theta_0. A held period (no measurement) applies the same point again.

The sampler is Optuna's TPE (:class:`optuna.samplers.TPESampler`, its default
10 random start-up trials): the GP sampler needs PyTorch, which this stack
does not carry. Optuna's per-trial INFO log is silenced on import.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import optuna

from esc_tuner_node.checks import json_number, json_object
from esc_tuner_node.esc import EscSettings, TunedParameter
from esc_tuner_node.tuners import DEFAULT_SETTINGS, StepTuner, count, vector

WINDOW = 24
"""Observations kept: 2 h at 300-s periods, long enough for TPE past its 10
start-up trials, short enough to forget a floor that has changed."""

optuna.logging.set_verbosity(optuna.logging.WARNING)


class BoTuner(StepTuner):
    """Sliding-window Bayesian optimisation (see the module docstring); ``window``
    observations are kept (ValueError below 2)."""

    method = "bo"

    def __init__(self, params: Sequence[TunedParameter], settings: EscSettings = DEFAULT_SETTINGS,
                 t_start_s: float = 0.0, seed: int = 0, window: int = WINDOW) -> None:
        super().__init__(params, settings, t_start_s, seed)
        if window < 2:
            raise ValueError(f"window must be >= 2 observations, got {window}")
        self.window = window
        self._observed: list[tuple[list[float], float]] = []  # (point, y_n), oldest first
        self._pending = list(self._theta0)
        self._asks = 0

    @property
    def observations(self) -> list[tuple[list[float], float]]:
        """The kept (point, normalised throughput) pairs, oldest first."""
        return [(list(x), y) for x, y in self._observed]

    def _point(self) -> list[float]:
        return list(self._pending)

    def _estimate(self) -> list[float]:
        if not self._observed:
            return list(self._pending)
        return list(max(self._observed, key=lambda o: o[1])[0])

    def _observe(self, y_n: float) -> None:
        observed = [*self._observed, (list(self._pending), y_n)][-self.window:]
        self._pending, self._observed, self._asks = self._ask(observed), observed, self._asks + 1

    def _ask(self, observed: list[tuple[list[float], float]]) -> list[float]:
        """The next point, from a study holding exactly ``observed``."""
        names = [f"x{i}" for i in range(len(self.params))]
        space: dict[str, optuna.distributions.BaseDistribution] = {
            name: optuna.distributions.FloatDistribution(0.0, 1.0) for name in names}
        seed = int(np.random.SeedSequence([self.seed, self._asks]).generate_state(1)[0])
        study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=seed))
        for x, y in observed:
            study.add_trial(optuna.trial.create_trial(params=dict(zip(names, x)), distributions=space, value=y))
        trial = study.ask(space)
        return [float(trial.params[name]) for name in names]

    def _state(self) -> dict[str, Any]:
        return {"observed": [{"x": list(x), "y": y} for x, y in self._observed], "pending": list(self._pending),
                "asks": self._asks}

    def _load(self, state: dict[str, Any]) -> None:
        n = len(self.params)
        if not isinstance(state["observed"], list) or len(state["observed"]) > self.window:
            raise ValueError(f"state.observed must be a list of at most {self.window}, got {state['observed']!r}")
        observed = []
        for i, o in enumerate(state["observed"]):
            o = json_object(o, f"state.observed[{i}]", {"x", "y"})
            observed.append((vector(o["x"], f"state.observed[{i}].x", n, 0.0, 1.0),
                             json_number(o["y"], f"state.observed[{i}].y")))
        self._observed, self._pending = observed, vector(state["pending"], "state.pending", n, 0.0, 1.0)
        self._asks = count(state["asks"], "state.asks")
