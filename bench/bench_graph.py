"""Simulator speed with the planner over ROS (the whole graph) against the
in-process mode, measured back to back in one run. One JSON line per case.

    python bench/bench_graph.py [--cases MAP1:300:2,MAP2:1600:0.5]

``graph_over_inprocess`` is the wall-time ratio of the same run (same seed,
same lockstep schedule, identical results) through ROS and in process.
``sim_s_per_wall_s_graph`` counts fc-run's whole run (the nodes' start-up
and discovery included: about 2 s here); ``..._graph_running`` only the
simulator's run phase (``run_wall_s`` of its summary: from the start of sim
time to its end), the rate a long run approaches. ``planner_calls`` are the
digouts planned over ROS; ``direct_lifts`` the targets already on a boundary
cell, lifted without asking (the planner's answer for any weights).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fc_harness.inprocess import RunSpec, run


def case(map_name: str, robots: int, hours: float, seed: int = 1) -> dict:
    t0 = time.monotonic()
    fast = run(RunSpec(map=map_name, robots=robots, hours=hours, seed=seed))
    inprocess_s = time.monotonic() - t0
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        t0 = time.monotonic()
        proc = subprocess.run([sys.executable, "-m", "fc_harness.run", "--out", str(out), "--map", map_name,
                               "--robots", str(robots), "--hours", str(hours), "--seed", str(seed),
                               "--floor-view-s", "0"], capture_output=True, text=True)
        total_s = time.monotonic() - t0
        if proc.returncode:
            raise SystemExit(proc.stderr)
        summary = json.loads((out / "summary.json").read_text())
    sim_s = hours * 3600.0
    return {
        "bench": "graph", "map": map_name, "robots": robots, "sim_hours": hours,
        "inprocess_wall_s": round(inprocess_s, 2),
        "graph_run_wall_s": round(summary["config"]["wall_s"], 2),
        "graph_total_wall_s": round(total_s, 2),
        "graph_over_inprocess": round(summary["config"]["wall_s"] / inprocess_s, 3),
        "sim_s_per_wall_s_inprocess": round(sim_s / inprocess_s, 1),
        "sim_s_per_wall_s_graph": round(sim_s / summary["config"]["wall_s"], 1),
        "sim_s_per_wall_s_graph_running": round(sim_s / summary["sim"]["run_wall_s"], 1),
        "planner_calls": fast["sim"].get("planner_calls"), "direct_lifts": fast["sim"].get("direct_lifts"),
        "same_windows": fast["windows"] == summary["windows"],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default="MAP1:300:2,MAP2:1600:0.5", help="MAP:ROBOTS:HOURS,...")
    args = ap.parse_args(argv)
    for spec in args.cases.split(","):
        m, n, h = spec.split(":")
        print(json.dumps(case(m, int(n), float(h))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
