"""Soak: many long in-process runs with random seeds and logouts, watched for
deadlock and broken invariants. One JSON line per run, then one for the soak.

    python bench/soak.py [--runs 20] [--hours 8] [--map MAP2] [--robots 1600] [--seed 0] [--jobs 2]

Each run is the in-process ESC loop (both parameters adapted, rho0 3,
gamma0 0.4 of the map's range) with a seed and a station logout (fraction in
[0, 0.5], at a time drawn in 150-250 min) drawn from ``--seed``, so a soak is
reproducible. After every ESC update the simulator's invariants are checked
(``fc_sim_node.invariants.check``: pods, lanes, queue spaces, requests,
crews). A run fails on a broken invariant, an exception, or a stall: the
longest stretch of windows with no retrieval (``max_stall_s``) longer than
``--stall-s`` (30 sim min) with stations online. Exit status 1 when any
run failed.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor

from fc_harness.inprocess import RunSpec, run
from fc_sim_node import invariants
from fc_sim_node.config import rq4_events


def soak_specs(runs: int, hours: float, map_name: str, robots: int, seed: int) -> list[tuple[RunSpec, float]]:
    """The runs of a soak and their logout fractions, drawn from ``seed``."""
    rng = random.Random(f"soak:{seed}")
    out = []
    for _ in range(runs):
        fraction = round(rng.uniform(0.0, 0.5), 3)
        spec = RunSpec(map=map_name, robots=robots, hours=hours, seed=rng.randrange(1, 2**31 - 1), rho0=3.0,
                       events=list(rq4_events(fraction)) if fraction > 0 else [])
        out.append((spec, fraction))
    return out


def max_stall_s(windows: list[dict]) -> float:
    """Longest stretch of consecutive windows with no retrieval (sim seconds)."""
    longest = stall = 0.0
    for w in windows:
        stall = stall + (w["t_end"] - w["t_start"]) if w["completed"] == 0 else 0.0
        longest = max(longest, stall)
    return longest


def soak_one(args: tuple[RunSpec, float, float]) -> dict:
    spec, fraction, stall_limit_s = args
    t0 = time.monotonic()
    row = {"seed": spec.seed, "logout_fraction": fraction, "map": spec.map, "robots": spec.robots,
           "hours": spec.hours}
    checks = [0]

    def check(sim) -> None:
        invariants.check(sim)
        checks[0] += 1

    try:
        summary = run(spec, on_update=check)
    except Exception as err:  # noqa: BLE001 - a soak reports every failure and goes on
        return {**row, "ok": False, "error": f"{type(err).__name__}: {err}",
                "traceback": traceback.format_exc(limit=8), "wall_s": round(time.monotonic() - t0, 1)}
    stall = max_stall_s(summary["windows"])
    t = summary["totals"]
    return {**row, "ok": stall <= stall_limit_s, "invariant_checks": checks[0], "max_stall_s": stall,
            "completed": t["completed"], "rate_per_hour_after_warmup": t["rate_per_hour_after_warmup"],
            "deadlock_recoveries": summary["sim"].get("deadlock_recoveries"),
            "logout_at_s": summary["sim"].get("event_times_s"),
            "rho_last": summary["esc_updates"][-1]["parameters"]["rho"]["applied_raw"],
            "gamma_last": summary["esc_updates"][-1]["parameters"]["gamma"]["applied_raw"],
            "wall_s": round(time.monotonic() - t0, 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--hours", type=float, default=8.0)
    ap.add_argument("--map", default="MAP2")
    ap.add_argument("--robots", type=int, default=1600)
    ap.add_argument("--seed", type=int, default=0, help="draws every run's seed and logout")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--stall-s", type=float, default=1800.0, help="longest stretch without a retrieval")
    a = ap.parse_args(argv)
    t0 = time.monotonic()
    rows = []
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        jobs = [(spec, fraction, a.stall_s) for spec, fraction in soak_specs(a.runs, a.hours, a.map, a.robots, a.seed)]
        for row in pool.map(soak_one, jobs):
            rows.append(row)
            print(json.dumps(row), flush=True)
    failed = [r["seed"] for r in rows if not r["ok"]]
    print(json.dumps({"bench": "soak", "runs": len(rows), "failed": failed, "sim_hours": a.hours * len(rows),
                      "invariant_checks": sum(r.get("invariant_checks", 0) for r in rows),
                      "max_stall_s": max((r.get("max_stall_s", 0.0) for r in rows), default=0.0),
                      "wall_s": round(time.monotonic() - t0, 1)}), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
