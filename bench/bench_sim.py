"""Simulator speed: one JSON line per case.

    python bench/bench_sim.py [--cases MAP1:300:8,MAP2:1600:8] [--gamma 8] [--rho 2] [--profile N]

Each case runs ``hours`` of sim time with the in-process A* planner
(planner_node.search.plan_digout with its default budgets, under which the
expansion budget binds, so runs are deterministic) and prints map, robots, sim_hours, wall_s, sim_s_per_wall_s,
events, events_per_s, peak_mem_mb (ru_maxrss of this process so far),
planner_calls, planner_ms, completed. ``--profile N`` prints the top N
functions by cumulative time of the last case to stderr.
"""

from __future__ import annotations

import argparse
import cProfile
import functools
import json
import pstats
import resource
import sys
import time

from fc_digout.plan import CostWeights
from fc_sim_node.floor import load_floor
from fc_sim_node.simulation import SimConfig, Simulation
from planner_node.search import plan_digout


def run_case(map_name: str, robots: int, hours: float, gamma: float, rho: float, seed: int = 1) -> dict:
    planner = functools.partial(plan_digout, weights=CostWeights(gamma=gamma))
    floor = load_floor(map_name)
    t0 = time.perf_counter()
    sim = Simulation(floor, SimConfig(robots=robots, seed=seed, rho=rho), planner)
    sim.run_until(hours * 3600.0)
    wall = time.perf_counter() - t0
    s = sim.summary()
    return {
        "map": map_name, "robots": robots, "sim_hours": hours, "wall_s": round(wall, 2),
        "sim_s_per_wall_s": round(hours * 3600.0 / wall, 1), "events": s["events"],
        "events_per_s": round(s["events"] / wall),
        "peak_mem_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "planner_calls": s["planner_calls"], "planner_ms": round(s["planner_ms"]), "completed": s["completed"],
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default="MAP1:300:8,MAP2:1600:8", help="map:robots:hours,...")
    ap.add_argument("--gamma", type=float, default=8.0)
    ap.add_argument("--rho", type=float, default=2.0)
    ap.add_argument("--profile", type=int, default=0, help="print the top N functions of the last case")
    args = ap.parse_args(argv)
    cases = [c.split(":") for c in args.cases.split(",")]
    for i, (m, r, h) in enumerate(cases):
        if args.profile and i == len(cases) - 1:
            prof = cProfile.Profile()
            row = prof.runcall(run_case, m, int(r), float(h), args.gamma, args.rho)
            pstats.Stats(prof, stream=sys.stderr).sort_stats("tottime").print_stats(args.profile)
        else:
            row = run_case(m, int(r), float(h), args.gamma, args.rho)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
