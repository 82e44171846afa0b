"""Constant vs adaptive dither, and phase compensation, on analytic maps.

Prints one JSON line per case. Map: J = 1 - c (theta - 0.6)^2 (normalised,
J* = 1, curvature c = 1 or a flat c = 0.1) plus bounded uniform noise
+-0.02, the paper's ESC settings. Loss is the mean of J* - J(applied theta)
over every interval of the run (warm-up included: it is the same for both
modes), averaged over seeds 0-4.

    python bench/bench_esc_dither.py
"""

import json
import random
import statistics

from esc_tuner_node.esc import EscSettings, ExtremumSeeker, TunedParameter, simulate

OPT = 0.6
NOISE = 0.02
SEEDS = range(5)


def loss_run(start: float, hours: float, seed: int, curvature: float = 1.0, **settings) -> dict:
    """One run: mean loss, final |theta_hat - opt| and final dither amplitude."""
    rng = random.Random(seed)
    losses = []

    def plant(t_s, th):
        loss = curvature * (th[0] - OPT) ** 2
        losses.append(loss)
        return 1.0 - loss + rng.uniform(-NOISE, NOISE)

    param = TunedParameter("planner_node", "gamma", 0.0, 1.0, start, 0.002)
    trace = simulate(ExtremumSeeker([param], EscSettings(**settings)), plant, hours * 3600.0)
    last = trace[-1][0]
    return {"loss": statistics.fmean(losses), "error": abs(last.theta_hat - OPT), "amplitude": last.amplitude}


def dither_cases():
    for curvature in (1.0, 0.1):
        for hours in (8, 72):
            for start in (OPT, 0.1):
                for adaptive in (False, True):
                    runs = [loss_run(start, hours, seed, curvature, adaptive_dither=adaptive) for seed in SEEDS]
                    yield {"bench": "dither", "curvature": curvature, "adaptive": adaptive,
                           "start": start, "hours": hours,
                           **{k: round(statistics.fmean(r[k] for r in runs), 5) for k in runs[0]}}


def dead_time_plant():
    """A plant with a 4-min dead time: y_k = 0.8 J(theta_{k-1}) + 0.2 J(theta_k), no noise."""
    last: list[float] = []

    def plant(t_s, th):
        j = 1.0 - (th[0] - OPT) ** 2
        j_prev = last[0] if last else j
        last[:] = [j]
        return 0.8 * j_prev + 0.2 * j

    return plant


def phase_cases():
    """The dead-time plant under several phase compensations tau."""
    for tau_s in (0.0, 120.0, 150.0, 240.0, 360.0):
        plant = dead_time_plant()
        param = TunedParameter("planner_node", "gamma", 0.0, 1.0, 0.1, 0.002)
        trace = simulate(ExtremumSeeker([param], EscSettings(phase_delay_s=tau_s)), plant, 24 * 3600.0)
        yield {"bench": "phase", "delay_s": 240.0, "tau_s": tau_s, "hours": 24, "start": 0.1,
               "error": round(abs(trace[-1][0].theta_hat - OPT), 5)}


if __name__ == "__main__":
    for case in (*dither_cases(), *phase_cases()):
        print(json.dumps(case))
