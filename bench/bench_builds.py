"""The compiled cores against their Python source, side by side in one run:
one JSON line per case and build, then one per case with the ratios.

    python bench/bench_builds.py [--rounds 3] [--sim MAP1:300:2,MAP2:1600:1] [--planner-n 100]
                                 [--graph MAP2:1600:0.5] [--source NAME=DIR ...]

Each round runs every case once per build, in turn, each in a process of
its own (bench/bench_sim.py, bench/bench_planner.py, bench/bench_graph.py):
``compiled`` as installed, ``pure`` with ``FC_ESC_PURE=1`` (the same
install loading its Python source), and for each ``--source NAME=DIR`` the
packages in DIR (an older checkout, ``git archive REV fc_digout fc_sim_node
planner_node fc_ros | tar -x -C DIR``) run as source ahead of the install.

Figures per case: the simulator's ``events_per_s`` and ``aging_wall_s``,
the planner's ``expansions_per_s`` and ``p99_ms`` per dig cost at the
default budget, the graph's real-time factors (end to end, run phase, in
process). The ratio lines give, per build against ``pure`` and
``compiled`` against each ``--source``, the
median over rounds of the round's ratio (pairs measured next to each other,
so load that drifts between rounds cancels).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parent


def _env(build: str, sources: dict[str, str]) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("FC_ESC_PURE", None)
    env.pop("PYTHONPATH", None)
    if build != "compiled":
        env["FC_ESC_PURE"] = "1"
    if build in sources:
        env["PYTHONPATH"] = sources[build]
    return env


def _lines(cmd: list[str], env: dict[str, str]) -> list[dict]:
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    return [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]


def sim_case(case: str, env: dict[str, str]) -> dict[str, float]:
    row, = _lines([sys.executable, str(BENCH / "bench_sim.py"), "--cases", case], env)
    return {"events_per_s": row["events_per_s"], "aging_wall_s": row["aging_wall_s"], "events": row["events"],
            "peak_mem_mb": row["peak_mem_mb"]}


def planner_case(n: int, env: dict[str, str]) -> dict[str, float]:
    rows = _lines([sys.executable, str(BENCH / "bench_planner.py"), "--n", str(n), "--latency-ms", "0"], env)
    out: dict[str, float] = {}
    for row in rows:
        out[f"expansions_per_s_g{row['gamma']:g}"] = row["expansions_per_s"]
        out[f"p99_ms_g{row['gamma']:g}"] = row["p99_ms"]
    return out


def graph_case(case: str, env: dict[str, str]) -> dict[str, float]:
    row, = _lines([sys.executable, str(BENCH / "bench_graph.py"), "--cases", case], env)
    return {k: row[k] for k in ("sim_s_per_wall_s_graph", "sim_s_per_wall_s_graph_running",
                                "sim_s_per_wall_s_inprocess")}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--sim", default="MAP1:300:2,MAP2:1600:1", help="bench_sim cases, map:robots:hours,... ('' none)")
    ap.add_argument("--planner-n", type=int, default=100, help="bench_planner blocks per dig cost (0: none)")
    ap.add_argument("--graph", default="", help="bench_graph cases, map:robots:hours,... (default none)")
    ap.add_argument("--source", action="append", default=[], metavar="NAME=DIR",
                    help="also run the packages in DIR as build NAME")
    args = ap.parse_args(argv)
    sources = dict(s.split("=", 1) for s in args.source)
    builds = ["pure", "compiled", *sources]
    cases = [(f"sim {c}", sim_case, c) for c in args.sim.split(",") if c]
    cases += [(f"planner 8x8 90% n={args.planner_n}", planner_case, args.planner_n)] if args.planner_n else []
    cases += [(f"graph {c}", graph_case, c) for c in args.graph.split(",") if c]
    results: dict[str, dict[str, list[dict[str, float]]]] = {name: {b: [] for b in builds} for name, _, _ in cases}
    for r in range(args.rounds):
        for name, fn, arg in cases:
            for build in builds:
                row = fn(arg, _env(build, sources))
                results[name][build].append(row)
                print(json.dumps({"case": name, "build": build, "round": r + 1, **row}), flush=True)
    pairs = [(b, "pure") for b in builds[1:]] + [("compiled", source) for source in sources]
    for name, _, _ in cases:
        for build, base_build in pairs:
            base = results[name][base_build]
            ratios = {k: round(statistics.median(b[k] / p[k] for b, p in zip(results[name][build], base)), 2)
                      for k in base[0] if base[0][k]}
            print(json.dumps({"case": name, "ratio": f"{build}/{base_build}", "rounds": args.rounds, **ratios}),
                  flush=True)


if __name__ == "__main__":
    main()
