"""Fixed-parameter sweeps of the simulator (in process, planner in process).

    python -m fc_harness.sweeps --map MAP1 --robots 300 --rho 0.5,1,2,3,4,6 \\
        --gamma 8 --hours 2 --seeds 1,2 --out docs/sweeps/ [--sim KEY=VALUE ...]

Runs every (rho, gamma, seed) with the A* planner (expansion budget only, so
runs are deterministic), drops the first ``--warmup-min`` minutes, and writes
``<out>/<map>_<robots>_<rho|gamma|rho_gamma>.json`` (one row per run plus
means per setting) and PNG plots: ``<map>_<robots>_throughput_vs_rho.png``
(a line per gamma) with several rhos, ``<map>_<robots>_vs_gamma.png``
(throughput, digs and slides per retrieval) with several gammas. ``--sim
KEY=VALUE`` (repeatable) sets any other ``SimConfig`` field for every run
(JSON values: ``--sim unladen_in_lanes=false --sim window_s=30``).

Runs are Ray tasks (:mod:`fc_harness.runner`; ``--jobs`` at a time, on
``--address``'s cluster or a local Ray); each row is saved as
``<out>/runs/<map>_<robots>_rho<rho>_g<gamma>_s<seed>.json`` as its run
ends and reused by a rerun with the same settings, so an interrupted sweep
resumes. If a run fails, the command exits non-zero and writes no table.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import os
import statistics
from pathlib import Path

from esc_tuner_node.throughput import interval_throughput
from fc_digout.plan import CostWeights
from fc_harness import runner
from fc_harness.inprocess import MODEL_VERSION, parse_sim_overrides, sim_config
from fc_sim_node.floor import FloorError, load_floor
from fc_sim_node.simulation import Simulation


def run_one(map_name: str, robots: int, rho: float, gamma: float, seed: int, hours: float, warmup_min: float,
            sim_overrides: dict | None = None) -> dict:
    """One fixed-parameter run; measures over windows after the warm-up.
    ``sim_overrides``: other SimConfig fields (``--sim``)."""
    from planner_node.search import plan_digout

    planner = functools.partial(plan_digout, weights=CostWeights(gamma=gamma))
    sim = Simulation(load_floor(map_name), sim_config(robots, seed, rho, sim_overrides or {}), planner)
    reports = [r for r in sim.run_until(hours * 3600.0) if r.t_start >= warmup_min * 60.0]
    done = sum(r.completed for r in reports)

    def weighted(field):
        vals = [(getattr(r, field), r.completed) for r in reports if r.completed]
        return sum(v * n for v, n in vals) / done if done else math.nan

    s = sim.summary()
    return {
        "map": map_name, "robots": robots, "rho": rho, "gamma": gamma, "seed": seed, "hours": hours,
        "warmup_min": warmup_min, "sim": dict(sim_overrides or {}),
        "rate_per_hour": interval_throughput(map(dataclasses.asdict, reports)).rate_per_hour,
        "digs_per_retrieval": weighted("digs_per_retrieval"),
        "slides_per_retrieval": weighted("slides_per_retrieval"),
        "mean_retrieval_time_s": weighted("mean_retrieval_time_s"),
        "station_utilisation": statistics.fmean(r.station_utilisation for r in reports),
        "lane_occupancy": statistics.fmean(r.lane_occupancy for r in reports),
        "robot_state_share": s["robot_state_share"],
        "deadlock_recoveries": s["deadlock_recoveries"], "shuffled_putaways": s["shuffled_putaways"],
        "planner_failures": s["planner_failures"], "model_version": MODEL_VERSION,
    }


RUN_KEYS = ("map", "robots", "rho", "gamma", "seed", "hours", "warmup_min", "sim")
"""The fields of a row that are its run's settings: a saved row is reused when they all match and it was
made by this model (``MODEL_VERSION``)."""


def _same_run(saved: dict, want: dict) -> bool:
    return saved.get("model_version") == MODEL_VERSION and all(saved.get(k) == want[k] for k in RUN_KEYS)


def _describe(row: dict) -> str:
    return "no throughput" if row["rate_per_hour"] is None else f"{row['rate_per_hour']:.0f}/h"


def summarise(rows: list[dict]) -> list[dict]:
    """Mean and standard error over seeds per (rho, gamma)."""
    out = []
    for key in sorted({(r["rho"], r["gamma"]) for r in rows}):
        group = [r for r in rows if (r["rho"], r["gamma"]) == key]
        item = {"rho": key[0], "gamma": key[1], "seeds": len(group)}
        for field in ("rate_per_hour", "digs_per_retrieval", "slides_per_retrieval", "mean_retrieval_time_s",
                      "station_utilisation", "lane_occupancy"):
            vals = [math.nan if g[field] is None else g[field] for g in group]  # saved NaN is null
            item[field] = statistics.fmean(vals)
            item[field + "_se"] = statistics.stdev(vals) / math.sqrt(len(vals)) if len(vals) > 1 else 0.0
        out.append(item)
    return out


def plot(means: list[dict], prefix: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    rhos = sorted({m["rho"] for m in means})
    gammas = sorted({m["gamma"] for m in means})
    if len(rhos) > 1:
        fig, ax = plt.subplots(figsize=(5, 3.5))
        for g in gammas:
            pts = [m for m in means if m["gamma"] == g]
            ax.errorbar([m["rho"] for m in pts], [m["rate_per_hour"] for m in pts],
                        yerr=[m["rate_per_hour_se"] for m in pts], marker="o", label=f"gamma={g:g}")
        ax.set_xlabel("rho (queue scale)")
        ax.set_ylabel("retrievals / hour")
        ax.legend()
        ax.set_title(os.path.basename(prefix))
        fig.tight_layout()
        fig.savefig(prefix + "_throughput_vs_rho.png", dpi=110)
        plt.close(fig)
        files.append(prefix + "_throughput_vs_rho.png")
    if len(gammas) > 1:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.5))
        for rho in rhos:
            pts = [m for m in means if m["rho"] == rho]
            a1.errorbar([m["gamma"] for m in pts], [m["rate_per_hour"] for m in pts],
                        yerr=[m["rate_per_hour_se"] for m in pts], marker="o", label=f"rho={rho:g}")
            a2.plot([m["gamma"] for m in pts], [m["digs_per_retrieval"] for m in pts], "o-", label=f"digs rho={rho:g}")
            a2.plot([m["gamma"] for m in pts], [m["slides_per_retrieval"] for m in pts], "s--",
                    label=f"slides rho={rho:g}")
        for ax in (a1, a2):
            ax.set_xscale("symlog", linthresh=1.0)
            ax.set_xlabel("gamma (dig cost)")
        a1.set_ylabel("retrievals / hour")
        a2.set_ylabel("per retrieval")
        a1.legend()
        a2.legend(fontsize=7)
        a1.set_title(os.path.basename(prefix))
        fig.tight_layout()
        fig.savefig(prefix + "_vs_gamma.png", dpi=110)
        plt.close(fig)
        files.append(prefix + "_vs_gamma.png")
    return files


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description="Fixed-parameter sweeps of the FC simulator")
    ap.add_argument("--map", default="MAP1")
    ap.add_argument("--robots", type=int, default=300)
    ap.add_argument("--rho", default="2", help="comma-separated")
    ap.add_argument("--gamma", default="8", help="comma-separated")
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--seeds", default="1", help="comma-separated seeds, or a count N for 1..N")
    ap.add_argument("--warmup-min", type=float, default=10.0)
    runner.add_arguments(ap, jobs=1)
    ap.add_argument("--out", default="docs/sweeps/")
    ap.add_argument("--sim", action="append", default=[], metavar="KEY=VALUE",
                    help="SimConfig field for every run, JSON value (repeatable), e.g. --sim unladen_in_lanes=false")
    args = ap.parse_args(argv)
    runner.use_arguments(ap, args)
    try:
        sim_overrides = parse_sim_overrides(args.sim, load_floor(args.map))
    except (FloorError, ValueError) as err:
        ap.error(str(err))
    rhos = [float(x) for x in args.rho.split(",")]
    gammas = [float(x) for x in args.gamma.split(",")]
    seeds = [int(x) for x in args.seeds.split(",")] if "," in args.seeds else list(range(1, int(args.seeds) + 1))
    runs_dir = Path(args.out) / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    jobs = []
    for r in rhos:
        for g in gammas:
            for s in seeds:
                run_args = (args.map, args.robots, r, g, s, args.hours, args.warmup_min, sim_overrides)
                name = f"{Path(args.map).stem}_{args.robots}_rho{r:g}_g{g:g}_s{s}"
                jobs.append(runner.Job(name, s, run_one, run_args, runs_dir / f"{name}.json",
                                       functools.partial(_same_run, want=dict(zip(RUN_KEYS, run_args)))))
    rows = list(runner.run_jobs(jobs, args.jobs, _describe).values())
    means = summarise(rows)
    prefix = os.path.join(args.out, f"{Path(args.map).stem}_{args.robots}")  # a map given by path: its file name
    axes = "_".join((["rho"] if len(rhos) > 1 else []) + (["gamma"] if len(gammas) > 1 else [])) or "point"
    with open(f"{prefix}_{axes}.json", "w", encoding="utf-8") as fh:
        json.dump({"args": vars(args), "means": means, "runs": rows}, fh, indent=1)
    files = plot(means, prefix)
    for m in means:
        print(f"{args.map} robots={args.robots} rho={m['rho']:g} gamma={m['gamma']:g}: "
              f"{m['rate_per_hour']:.0f}/h (+-{m['rate_per_hour_se']:.0f}) digs={m['digs_per_retrieval']:.3f} "
              f"slides={m['slides_per_retrieval']:.3f} util={m['station_utilisation']:.3f} "
              f"lanes={m['lane_occupancy']:.3f}")
    print("wrote", f"{prefix}_{axes}.json", *files)


if __name__ == "__main__":
    main()
