"""The experiments' runner on Ray against the process pool it replaced: one JSON line.

    python bench/bench_runner.py [--hours 8] [--subset N] [--jobs 2]

The same runs (default: RQ3's 150 MAP1 runs, exactly as ``experiments rq3``
builds them; ``--hours`` shortens each, ``--subset N`` keeps the first N) go
through a process pool of ``--jobs`` workers (the old path, kept here only
as the baseline) and through :func:`fc_harness.study.run_all` on a
local Ray with ``--jobs`` CPUs, each into a scratch directory. Prints runs,
hours, jobs, pool_wall_s, ray_startup_s (``ray.init``), ray_wall_s (the
runs, start-up excluded), ratio (ray_wall_s / pool_wall_s) and identical:
whether every run's summary is the same on both paths, wall-clock figures
(``config.wall_s``, ``sim.planner_ms``) left out; ``differing`` names the
runs that are not. The runner's progress goes to stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from unittest import mock

from fc_harness import experiments, runner, study
from fc_harness.inprocess import RunSpec, run
from fc_harness.summary import write_summary


class _Captured(Exception):
    pass


def rq3_specs(hours: float, scratch: Path) -> dict[str, RunSpec]:
    """The specs ``experiments rq3 --hours hours`` runs (its run_all stubbed)."""
    def capture(specs, out, jobs):
        raise _Captured(specs)

    try:
        with mock.patch.object(experiments, "run_all", capture):
            experiments.main(["rq3", "--out", str(scratch), "--hours", str(hours)])
    except _Captured as captured:
        return captured.args[0]
    raise AssertionError("experiments rq3 ran no run_all")


def pool_run_all(specs: dict[str, RunSpec], out: Path, jobs: int) -> dict[str, dict]:
    """The baseline: every spec in a process pool, each summary saved as it arrives."""
    results = {}
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for name, summary in zip(specs, pool.map(run, specs.values())):
            write_summary(summary, out / f"{name}.json")
            results[name] = summary
    return results


def deterministic(summary: dict) -> dict:
    """``summary`` without its wall-clock figures."""
    return {**summary, "config": {k: v for k, v in summary["config"].items() if k != "wall_s"},
            "sim": {k: v for k, v in summary["sim"].items() if k != "planner_ms"}}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=8.0, help="sim hours per run (RQ3's default: 8)")
    ap.add_argument("--subset", type=int, default=None, help="only the first N runs")
    ap.add_argument("--jobs", type=int, default=2, help="workers on both paths")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_runner_") as tmp:
        scratch = Path(tmp)
        specs = dict(list(rq3_specs(a.hours, scratch / "rq3").items())[: a.subset])
        (scratch / "pool").mkdir()
        t0 = time.monotonic()
        pool = pool_run_all(specs, scratch / "pool", a.jobs)
        pool_s = time.monotonic() - t0
        t0 = time.monotonic()
        runner.connect(a.jobs)
        startup_s = time.monotonic() - t0
        t0 = time.monotonic()
        with contextlib.redirect_stdout(sys.stderr):
            ray = study.run_all(specs, scratch / "ray", a.jobs)
        ray_s = time.monotonic() - t0
    differing = [name for name in specs if deterministic(pool[name]) != deterministic(ray[name])]
    print(json.dumps({"runs": len(specs), "hours": a.hours, "jobs": a.jobs, "pool_wall_s": round(pool_s, 2),
                      "ray_startup_s": round(startup_s, 2), "ray_wall_s": round(ray_s, 2),
                      "ratio": round(ray_s / pool_s, 3), "identical": not differing, "differing": differing}))


if __name__ == "__main__":
    main()
