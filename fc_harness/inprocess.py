"""The fast in-process mode: the simulator, planner and ESC cores in one loop, no ROS.

It follows the graph's lockstep exactly: sim time runs to the next update
time ``t_k + dt``; the mean throughput of the windows inside ``[t_k, t_k + dt]``
goes to the law; its new values are applied (gamma to the planner's weights,
rho to the simulator) before sim time moves on. As in the tuner node, an
interval its windows do not cover holds (no law step, nothing applied), and
a last interval shorter than ``dt`` gets no update. So for the same seed and
settings it gives the same windows and updates as ``fc-run`` through ROS (a
test holds it to that), only faster: used for sweeps and the experiments.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from esc_tuner_node.esc import EscSettings, ExtremumSeeker, TunedParameter
from esc_tuner_node.throughput import TIME_EPS_S, interval_throughput
from esc_tuner_node.tuned import builtin_parameters
from fc_digout.plan import CostWeights
from fc_harness.summary import PARAM_FIELDS, clean, totals
from fc_sim_node.floor import load_floor
from fc_sim_node.simulation import SimConfig, Simulation, WindowReport
from planner_node.search import plan_digout


@dataclass
class RunSpec:
    """One run: floor, fleet, seed, initial parameters, policy and law settings."""

    map: str = "MAP1"
    robots: int = 300
    hours: float = 8.0
    seed: int = 1
    rho0: float = 2.0
    gamma0: float = 8.0
    policy: str = "esc"  # or "fixed"
    tuned: tuple[str, ...] = ("gamma", "rho")
    esc: dict = field(default_factory=dict)  # EscSettings overrides
    events: list = field(default_factory=list)  # simulator scenario events

    def parameters(self) -> list[TunedParameter]:
        return builtin_parameters(self.tuned, {"gamma": self.gamma0, "rho": self.rho0})


def window_row(r: WindowReport) -> dict:
    """A summary.json window row (same keys as rows built from a bag)."""
    row = dataclasses.asdict(r)
    row["station_completed"] = dict(zip(row.pop("station_ids"), row.pop("station_completed")))
    row["robot_states"] = dict(zip(row.pop("robot_state_names"), row.pop("robot_state_counts")))
    return row


def run(spec: RunSpec, progress: Callable[[float, float], None] | None = None) -> dict:
    """Run ``spec`` to its end and return its summary (summary.json's shape, no bag)."""
    settings = EscSettings(**spec.esc)
    seeker = ExtremumSeeker(spec.parameters(), settings)
    weights = {"alpha": 1.0, "beta": 1.0, "gamma": spec.gamma0}
    sim = Simulation(load_floor(spec.map), SimConfig(robots=spec.robots, seed=spec.seed, rho=spec.rho0,
                                                     events=list(spec.events)),
                     lambda request: plan_digout(request, CostWeights(**weights)))
    active = spec.policy == "esc"

    def apply(states) -> None:
        for s in states:
            if s.name == "gamma":
                weights["gamma"] = s.applied_raw
            else:
                sim.set_rho(s.applied_raw)

    if active:
        apply(seeker.states())
    end_s, dt_s = spec.hours * 3600.0, settings.dt_s
    windows, updates = [], []
    wall0 = time.monotonic()
    t_k = 0.0
    while t_k + dt_s <= end_s + TIME_EPS_S:
        t_next = t_k + dt_s
        rows = [window_row(r) for r in sim.run_until(t_next)]
        windows += rows
        measured = interval_throughput(rows, t_k, t_next)
        held = not measured.covers(dt_s)
        y = math.nan if held else measured.rate_per_hour
        if active and held:
            seeker.hold(t_next)
        elif active:
            apply(seeker.update(t_next, y))
        nominal = seeker.nominal_throughput
        updates.append({
            "t": t_next, "update_index": len(updates) + 1, "active": active, "throughput": y,
            "throughput_normalised": y / nominal if nominal else math.nan,
            "parameters": {s.name: {**{f: getattr(s, f) for f in PARAM_FIELDS if f != "set_ok"},
                                    "set_ok": active and not held}
                           for s in seeker.states()},
        })
        t_k = t_next
        if progress is not None:
            progress(t_k, end_s)
    windows += [window_row(r) for r in sim.run_until(end_s)]
    config = dataclasses.asdict(spec)
    config.update(wall_s=time.monotonic() - wall0, warmup_s=settings.warmup_s, mode="in-process",
                  ranges={p.name: [p.lower, p.upper] for p in seeker.params})
    return clean({"config": config, "windows": windows, "esc_updates": updates, "sim": sim.summary(),
                  "totals": totals(windows, settings.warmup_s)})
