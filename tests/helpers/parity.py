"""One run of the cores for the build parity test (tests/test_native.py):
prints, as one JSON object, which build each package loaded, and digests of
a shipped floor's event log and windows and of a set of A* plans. Run it
twice, with and without ``FC_ESC_PURE``; the digests must be equal."""

import dataclasses
import functools
import hashlib
import json
import random

import fc_native
from fc_digout.plan import FREE, CostWeights, DigoutRequest
from fc_sim_node.floor import load_floor
from fc_sim_node.simulation import SimConfig, Simulation
from planner_node.search import plan_digout


def _digest(value) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()


def floor_run() -> dict:
    """MAP1 aged, then 20 min with 120 robots, the A* planner and a rho change."""
    trace: list = []
    planner = functools.partial(plan_digout, weights=CostWeights(gamma=6.0))
    sim = Simulation(load_floor("MAP1"), SimConfig(robots=120, seed=7, rho=2.0, aging_s=1800.0), planner,
                     trace=lambda t, kind, a, b: trace.append([t, kind.name, repr(a), repr(b)]))
    windows = sim.run_until(600.0)
    sim.set_rho(4.0)
    windows += sim.run_until(1200.0)
    summary = sim.summary()
    summary.pop("planner_ms")  # wall time
    return {"events": len(trace), "trace": _digest(trace),
            "windows": _digest([dataclasses.asdict(w) for w in windows]), "summary": summary}


def plans(n: int = 40, rows: int = 7, cols: int = 7, density: float = 0.85) -> dict:
    """``n`` random blocks planned at three dig costs; every action of every plan."""
    rng = random.Random(11)
    cells = rows * cols
    out = []
    for _ in range(n):
        occupancy = [FREE] * cells
        for pod, cell in enumerate(rng.sample(range(cells), round(density * cells))):
            occupancy[cell] = pod
        request = DigoutRequest(rows, cols, tuple(occupancy), rng.randrange(round(density * cells)))
        for gamma in (0.5, 4.0, 20.0):
            plan = plan_digout(request, CostWeights(gamma=gamma))
            out.append([plan.status.name, plan.cost, plan.nodes_expanded,
                        [(a.type.name, a.pod, a.src, a.dst, a.robot, a.step) for a in plan.actions]])
    return {"n": len(out), "plans": _digest(out)}


if __name__ == "__main__":
    print(json.dumps({"builds": fc_native.BUILDS, "floor": floor_run(), "plans": plans()}))
