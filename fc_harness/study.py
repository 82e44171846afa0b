"""What every study shares (the paper's experiments, :mod:`fc_harness.experiments`,
and the tuner comparison, :mod:`fc_harness.comparison`): the maps' tuning
ranges, running specs on Ray with resume (:func:`run_all`), the measures on
run summaries, and the tables and figures they write."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from functools import cache, partial
from pathlib import Path

import numpy as np

from esc_tuner_node.esc import EscSettings
from esc_tuner_node.throughput import interval_throughput
from fc_harness import runner
from fc_harness.inprocess import MODEL_VERSION, RunSpec, run
from fc_sim_node.config import RQ4_WINDOW_S
from fc_sim_node.floor import Floor, load_floor

RQ4_MIN_HOURS = (RQ4_WINDOW_S[1] + 3600.0) / 3600.0
"""The shortest RQ4 run: the logout falls at a time drawn in 150-250 min, and
rho after it and the recovery are measured over an hour after it."""


def check_rq4_hours(hours: float) -> None:
    """ValueError unless a run of ``hours`` has a full hour after the latest logout time."""
    if hours < RQ4_MIN_HOURS:
        raise ValueError(f"rq4: --hours must be >= {RQ4_MIN_HOURS:.2f}: the logout falls at a time drawn in "
                         f"{RQ4_WINDOW_S[0] / 60:g}-{RQ4_WINDOW_S[1] / 60:g} min, and rho after it and the "
                         "recovery are measured over an hour after it")


@cache
def floor_of(map_name: str) -> Floor:
    """The map ``map_name``, loaded once."""
    return load_floor(map_name)


def map_range(map_name: str, name: str) -> tuple[float, float]:
    """The tuning range of parameter ``name`` on ``map_name`` (its ``tuning:`` section, else the global default)."""
    return RunSpec(map=map_name).tuning_ranges(floor_of(map_name))[name]


def map_gamma_range(map_name: str) -> tuple[float, float]:
    """The gamma tuning range of ``map_name``."""
    return map_range(map_name, "gamma")


def gamma_at(map_name: str, normalised: float) -> float:
    """The raw dig cost at ``normalised`` in [0, 1] of the map's gamma range."""
    lo, hi = map_gamma_range(map_name)
    return lo + normalised * (hi - lo)


def saved_matches(saved: dict | None, spec: RunSpec) -> bool:
    """A saved run is this spec's: made by this model (``MODEL_VERSION``),
    every RunSpec field equal (initial gamma
    resolved; a field the saved run predates counts as its default, what
    such a run did), the same tuning ranges, and for a tuned run the same
    law settings with their defaults resolved (a run saved before the
    defaults changed, or without them, is run again)."""
    if saved is None or saved.get("config", {}).get("model_version") != MODEL_VERSION:
        return False
    settings = json.loads(json.dumps(asdict(EscSettings(**spec.esc))))
    if spec.policy != "fixed" and saved.get("config", {}).get("esc_settings") != settings:
        return False
    config, floor = saved.get("config", {}), floor_of(spec.map)
    want = spec.resolved(floor)
    fields = json.loads(json.dumps(asdict(want), default=str))
    defaults = json.loads(json.dumps(asdict(RunSpec()), default=str))
    fields.pop("ranges")  # the saved config holds the ranges in use, compared below
    ranges = {n: list(r) for n, r in want.tuning_ranges(floor).items() if n in spec.tuned}
    return all(config.get(k, defaults[k]) == v for k, v in fields.items()) and config.get("ranges") == ranges


def describe(summary: dict) -> str:
    rate = summary["totals"]["rate_per_hour_after_warmup"]
    return "no throughput after warm-up" if rate is None else f"{rate:.1f}/h after warm-up"


def run_all(specs: dict[str, RunSpec], out: Path, jobs: int) -> dict[str, dict]:
    """Run every spec not yet saved as ``out/runs/<name>.json`` on Ray, ``jobs`` at a time
    (:mod:`fc_harness.runner`: resume, progress, failures, Ctrl-C); return all summaries.
    Exits non-zero, making no table, when a run fails."""
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    return runner.run_jobs([runner.Job(name, spec.seed, run, (spec,), runs_dir / f"{name}.json",
                                       partial(saved_matches, spec=spec)) for name, spec in specs.items()],
                           jobs, describe)


# --- measures -------------------------------------------------------------
def rate(summary: dict, t_from_s: float = 0.0, t_to_s: float = math.inf) -> float:
    return interval_throughput(summary["windows"], t_from_s, t_to_s).rate_per_hour


def applied_mean(summary: dict, name: str, t_from_s: float = 0.0, t_to_s: float = math.inf) -> float:
    vals = [u["parameters"][name]["applied_raw"] for u in summary["esc_updates"] if t_from_s <= u["t"] <= t_to_s]
    return float(np.mean(vals)) if vals else math.nan


def gain_pct(esc: float, fixed: float) -> float:
    return 100.0 * (esc / fixed - 1.0)


def mean_ci(values: list[float]) -> tuple[float, float, float]:
    """Mean and 95% t-interval."""
    from scipy import stats

    a = np.asarray(values, dtype=float)
    if len(a) < 2:
        return float(a.mean()), math.nan, math.nan
    half = stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a))
    return float(a.mean()), float(a.mean() - half), float(a.mean() + half)


def md_table(header: list[str], rows: list[list]) -> str:
    def fmt(v):
        if isinstance(v, float):
            return f"{v:.2f}" if math.isfinite(v) else "-"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def pyplot():
    """matplotlib.pyplot on the Agg backend (files, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_results(out: Path, results: dict, table: str, title: str) -> None:
    """``results.json`` and ``results.md`` (``title`` and ``table``) in ``out``; the table is printed too."""
    (out / "results.json").write_text(json.dumps(results, indent=1, default=str) + "\n")
    (out / "results.md").write_text(f"# {title}\n\n{table}")
    print(table)
