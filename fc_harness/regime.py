"""The regime report: is the floor stationary at fixed parameters, and what binds?

    python -m fc_harness.regime --map MAP2 --robots 1600 --rho 3 --gamma 0.5,5.5 \\
        --seeds 1,2,3 --hours 8 --every-min 10 --warmup-min 10 --out runs/regime [--sim KEY=VALUE ...]

Runs every (gamma, seed) at fixed parameters with the A* planner in process
(``planner_node.search.plan_digout``, weights ``alpha``, ``beta``, gamma;
default budgets, so runs are deterministic) and samples the floor every
``--every-min`` minutes (:mod:`fc_sim_node.regime`: storage, targets, plans,
robots, lanes and crossings, stations, throughput). Runs are Ray tasks
(:mod:`fc_harness.runner`, as ``fc_harness.sweeps``): each is saved as
``<out>/runs/regime_<map>_<robots>_rho<rho>_g<gamma>_s<seed>.json`` as it
ends and reused by a rerun with the same settings (``--warmup-min`` only
changes the analysis, not the runs), so an interrupted report resumes.

From ``--warmup-min`` on, per run:

- the **trend test** of the per-sample throughput and of the free edge and
  free inner cells: the least-squares slope over time (``scipy.stats.linregress``,
  samples weighted equally) in % of the run's mean per hour with its 95 %
  interval, and the last hour's mean over the first hour's (%); a series is
  ``stationary`` when ``|slope| <= 1 %/h`` and ``|last/first - 1| <= 2 %``.
  The throughput, and the storage (edge and inner cells both), get a flag;
- the **bottleneck**: the mean utilisation of each resource, stations (busy
  over online time), robots (1 - idle share), lanes (occupancy), the queue
  limit (outstanding over limit) and blocks (share of pending requests
  blocked; and of outstanding requests), with the resource nearest 1 named.
  The queue limit and the pending-blocked share are listed but not ranked:
  stations issue a request whenever they are below the limit, and the
  dispatcher starts every unblocked pending request while a robot is idle,
  so both are 1 by construction (the second unless no robot is idle). The
  ranked blocks' figure is the share of outstanding requests held at a
  blocked block.

It writes ``<out>/<map>_<robots>_rho<rho>_regime.json`` (per run the samples, the
trend tests, the bottleneck; per gamma the hourly table),
``<out>/<map>_<robots>_rho<rho>_regime.md`` (per gamma an hourly table, means over
seeds +- standard error over seeds; the trend tests; the bottlenecks) and
``<out>/<map>_<robots>_rho<rho>_regime.png`` (the measures over time, a line per gamma:
the mean over seeds, light lines per seed). A failed run: the command exits
non-zero and writes no report (rerun to run only it).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import statistics
import warnings
from pathlib import Path
from typing import Any

from fc_digout.plan import CostWeights
from fc_harness import runner
from fc_harness.inprocess import MODEL_VERSION, parse_sim_overrides, sim_config
from fc_harness.study import md_table, pyplot
from fc_sim_node.config import SimConfig
from fc_sim_node.floor import FloorError, load_floor
from fc_sim_node.regime import SAMPLER_VERSION, RegimeSampler, interval_measures
from fc_sim_node.simulation import Simulation

SLOPE_TOL_PCT_PER_H = 1.0
CHANGE_TOL_PCT = 2.0
TREND_SERIES = ("throughput_per_h", "free_edge_cells", "free_inner_cells")
MIN_TREND_SAMPLES = 3

RESOURCES = ("stations", "robots", "lanes", "queue_limit", "blocks_pending", "blocks_outstanding")
RANKED = ("stations", "robots", "lanes", "blocks_outstanding")
"""The resources the binding one is chosen from (the module docstring says why not the others)."""

RUN_KEYS = ("map", "robots", "rho", "gamma", "seed", "hours", "every_min", "alpha", "beta", "sim",
            "sampler_version", "model_version")
"""A saved run is reused when all of these match."""

EPS_S = 1e-6


def _num(v: Any) -> float:
    """A saved value as a float (NaN for a None, which is how JSON stores NaN)."""
    return math.nan if v is None else float(v)


# --- the runs ---------------------------------------------------------------------------------------------------

def run_one(map_name: str, robots: int, rho: float, gamma: float, seed: int, hours: float, every_min: float,
            alpha: float, beta: float, sim_overrides: dict | None = None) -> dict:
    """One fixed-parameter run, sampled at 0 and every ``every_min`` minutes up to ``hours``."""
    from planner_node.search import plan_digout

    floor = load_floor(map_name)
    planner = functools.partial(plan_digout, weights=CostWeights(alpha=alpha, beta=beta, gamma=gamma))
    sim = Simulation(floor, sim_config(robots, seed, rho, sim_overrides or {}), planner)
    sampler = RegimeSampler(sim)
    samples = [sampler.sample()]
    end_s, every_s = hours * 3600.0, every_min * 60.0
    k = 1
    while True:
        t = min(k * every_s, end_s)
        sim.run_until(t)
        samples.append(sampler.sample())
        if t >= end_s - EPS_S:
            break
        k += 1
    summary = sim.summary()
    summary.pop("event_times_s", None)
    return {"map": map_name, "robots": robots, "rho": rho, "gamma": gamma, "seed": seed, "hours": hours,
            "every_min": every_min, "alpha": alpha, "beta": beta, "sim": dict(sim_overrides or {}),
            "sampler_version": SAMPLER_VERSION, "model_version": MODEL_VERSION,
            "lane_capacity": floor.lane_capacity, "samples": samples, "summary": summary}


def _same_run(saved: dict, want: dict) -> bool:
    return all(saved.get(k) == want[k] for k in RUN_KEYS)


def after_warmup(samples: list[dict], warmup_min: float) -> list[dict]:
    """The samples whose interval starts at or after the warm-up (the t = 0 sample, an empty interval, never)."""
    w = warmup_min * 60.0 - EPS_S
    return [s for s in samples if _num(s["t0_s"]) >= w and s["t_s"] > s["t0_s"]]


def _describe(row: dict, warmup_min: float) -> str:
    kept = after_warmup(row["samples"], warmup_min)
    if not kept:
        return "no samples after warm-up"
    start = next(s for s in row["samples"] if abs(s["t_s"] - kept[0]["t0_s"]) < EPS_S)
    rate = interval_measures(start, kept[-1], row["lane_capacity"], int(kept[-1]["queue_limit"]))["throughput_per_h"]
    return f"{rate:.0f}/h after warm-up" if math.isfinite(rate) else "no throughput after warm-up"


# --- the analysis -----------------------------------------------------------------------------------------------

def trend(t_h: list[float], y: list[float], start_h: float | None = None) -> dict:
    """The trend test of series ``y`` sampled at hours ``t_h``, from ``start_h`` (default: its first time) on.

    ``slope_pct_per_h`` is the least-squares slope in % of the mean per hour,
    ``ci95_pct_per_h`` its 95 % interval (t distribution, n - 2 degrees of
    freedom), ``last_vs_first_pct`` the mean of the samples in the last hour
    over those in the first hour after ``start_h``, minus 1, in %; when the
    series spans less than two hours, its last and first halves instead
    (``compare_h`` says how long).
    ``stationary``: ``|slope| <= 1 %/h`` and ``|last/first - 1| <= 2 %``.
    NaN values are dropped; fewer than 3 samples: NaN and not stationary.
    An all-zero series is stationary (0 %/h).
    """
    from scipy import stats

    pts = [(t, v) for t, v in zip(t_h, y) if math.isfinite(t) and math.isfinite(v)]
    out: dict[str, Any] = {"n": len(pts), "mean": math.nan, "slope_pct_per_h": math.nan,
                           "ci95_pct_per_h": [math.nan, math.nan], "last_vs_first_pct": math.nan,
                           "compare_h": math.nan, "stationary": False}
    if len(pts) < MIN_TREND_SAMPLES:
        return out
    ts, vs = [p[0] for p in pts], [p[1] for p in pts]
    mean = statistics.fmean(vs)
    out["mean"] = mean
    t0 = ts[0] if start_h is None else min(start_h, ts[0])
    compare_h = min(1.0, (ts[-1] - t0) / 2.0)
    out["compare_h"] = compare_h
    first = [v for t, v in pts if t <= t0 + compare_h + 1e-9] or [vs[0]]
    last = [v for t, v in pts if t > ts[-1] - compare_h + 1e-9] or [vs[-1]]
    if all(v == 0 for v in vs):
        out.update(slope_pct_per_h=0.0, ci95_pct_per_h=[0.0, 0.0], last_vs_first_pct=0.0, stationary=True)
        return out
    res = stats.linregress(ts, vs)
    half = float(stats.t.ppf(0.975, len(pts) - 2)) * float(res.stderr)
    scale = 100.0 / mean if mean else math.inf
    slope = float(res.slope) * scale
    lo, hi = sorted(((float(res.slope) - half) * scale, (float(res.slope) + half) * scale))
    f_mean, l_mean = statistics.fmean(first), statistics.fmean(last)
    change = 100.0 * (l_mean / f_mean - 1.0) if f_mean else (0.0 if l_mean == 0 else math.inf)
    out.update(slope_pct_per_h=slope, ci95_pct_per_h=[lo, hi], last_vs_first_pct=change,
               stationary=bool(abs(slope) <= SLOPE_TOL_PCT_PER_H and abs(change) <= CHANGE_TOL_PCT))
    return out


def run_trends(row: dict, warmup_min: float) -> dict:
    """The trend tests of one run (from the warm-up on) and its two flags."""
    kept = after_warmup(row["samples"], warmup_min)
    t_h = [s["t_h"] for s in kept]
    out: dict[str, Any] = {name: trend(t_h, [_num(s[name]) for s in kept], warmup_min / 60.0)
                           for name in TREND_SERIES}
    out["throughput_stationary"] = out["throughput_per_h"]["stationary"]
    out["storage_stationary"] = out["free_edge_cells"]["stationary"] and out["free_inner_cells"]["stationary"]
    return out


def _mean(values: list[float]) -> float:
    vals = [v for v in values if math.isfinite(v)]
    return statistics.fmean(vals) if vals else math.nan


def bottleneck(row: dict, warmup_min: float) -> dict:
    """Mean utilisation of each resource after the warm-up, and the ranked one nearest 1 (``binding``)."""
    kept = after_warmup(row["samples"], warmup_min)

    def m(key: str) -> float:
        return _mean([_num(s[key]) for s in kept])

    util = {"stations": m("station_utilisation"), "robots": 1.0 - m("idle_share"), "lanes": m("lane_occupancy"),
            "queue_limit": m("queue_fill"), "blocks_pending": m("pending_blocked_share"),
            "blocks_outstanding": m("blocked_of_outstanding")}
    ranked = [k for k in RANKED if math.isfinite(util[k])]
    binding = min(ranked, key=lambda k: abs(1.0 - util[k])) if ranked else None
    return {"utilisation": util, "binding": binding, "ranked": list(RANKED),
            "crossing_wait_robots": m("crossing_wait_robots"), "dispatch_wait_s": m("dispatch_wait_s")}


HOURLY = ("throughput_per_h", "free_edge_cells", "free_inner_cells", "target_depth_mean", "direct_lift_share",
          "digs_per_plan", "slides_per_plan", "idle_share", "lane_occupancy", "crossing_wait_robots",
          "station_utilisation", "dispatch_wait_s", "pending_blocked_share", "blocked_of_outstanding", "queue_fill")
HOURLY_HEAD = ("hour", "throughput /h", "free edge", "free inner", "target depth", "direct lifts", "digs/plan",
               "slides/plan", "idle share", "lane occ.", "crossing wait robot-s/s", "station util.",
               "dispatch wait s", "blocked / pending", "blocked / outstanding", "queue fill")


def hourly(row: dict) -> list[dict]:
    """One row per sim hour: the interval measures over the hour (from the samples
    at its ends; cumulative counters) and the means of the state samples within it."""
    samples = row["samples"]
    out = []
    hours = math.ceil(row["hours"] - 1e-9)
    for h in range(hours):
        a = max((s for s in samples if s["t_s"] <= h * 3600.0 + EPS_S), key=lambda s: s["t_s"])
        b = max((s for s in samples if s["t_s"] <= (h + 1) * 3600.0 + EPS_S), key=lambda s: s["t_s"])
        inside = [s for s in samples if a["t_s"] < s["t_s"] <= b["t_s"]]
        if not inside:
            continue
        item: dict[str, Any] = {"hour": h}
        item.update({k: _mean([_num(s[k]) for s in inside]) for k in HOURLY})  # state: the samples' mean
        meas = interval_measures(a, b, row["lane_capacity"], int(b["queue_limit"]))
        item.update({k: v for k, v in meas.items() if k in HOURLY})
        out.append(item)
    return out


def _se(vals: list[float]) -> float:
    """Standard error of the mean (NaN for fewer than two values)."""
    vals = [v for v in vals if math.isfinite(v)]
    return statistics.stdev(vals) / math.sqrt(len(vals)) if len(vals) > 1 else math.nan


def gamma_hourly(rows: list[dict]) -> dict[float, list[dict]]:
    """Per gamma, per hour: each measure's mean over seeds and its standard error (``<key>_se``)."""
    out: dict[float, list[dict]] = {}
    for g in sorted({r["gamma"] for r in rows}):
        per_run = [hourly(r) for r in rows if r["gamma"] == g]
        hours = sorted({item["hour"] for items in per_run for item in items})
        table = []
        for h in hours:
            items = [item for items in per_run for item in items if item["hour"] == h]
            entry: dict[str, Any] = {"hour": h, "seeds": len(items)}
            for k in HOURLY:
                vals = [item[k] for item in items]
                entry[k], entry[k + "_se"] = _mean(vals), _se(vals)
            table.append(entry)
        out[g] = table
    return out


def _fmt(v: float, se: float | None = None) -> str:
    if not math.isfinite(v):
        return "-"
    mag = abs(v)
    digits = 0 if mag >= 100 else 1 if mag >= 10 else 2 if mag >= 1 else 3
    text = f"{v:.{digits}f}"
    return text if se is None or not math.isfinite(se) else f"{text} ± {se:.{digits}f}"


def _run_name(row: dict) -> str:
    return f"g{row['gamma']:g} s{row['seed']}"


def markdown(title: str, rows: list[dict], hourly_by_gamma: dict[float, list[dict]], warmup_min: float) -> str:
    parts = [f"# {title}\n",
             "Hourly rows: throughput, direct lifts, digs and slides per buried-target plan, idle share, lane "
             "occupancy, crossing waits, station utilisation, dispatch wait and queue fill over the hour (from the "
             "run's cumulative counters); free cells, target depth (rings from the block edge) and blocked shares: "
             "the mean of the samples in the hour.\n"]
    for g, table in hourly_by_gamma.items():
        n = max((e["seeds"] for e in table), default=0)
        spread = f"{n} seeds; means over seeds ± standard error over seeds" if n > 1 else "1 seed"
        parts.append(f"## gamma = {g:g} ({spread}; per sim hour)\n")
        parts.append(md_table(list(HOURLY_HEAD), [[f"{e['hour']}-{e['hour'] + 1}"]
                                                  + [_fmt(e[k], e[k + "_se"]) for k in HOURLY] for e in table]))
    parts.append(f"## Trend tests (from {warmup_min:g} min on; stationary: |slope| <= {SLOPE_TOL_PCT_PER_H:g} %/h "
                 f"and |last hour / first hour - 1| <= {CHANGE_TOL_PCT:g} %; under two hours after the warm-up, "
                 "last and first halves)\n")
    trows = []
    for r in rows:
        for name in TREND_SERIES:
            t = r["trend"][name]
            lo, hi = (_num(v) for v in t["ci95_pct_per_h"])
            trows.append([_run_name(r), name, _fmt(_num(t["mean"])), _fmt(_num(t["slope_pct_per_h"])),
                          f"[{_fmt(lo)}, {_fmt(hi)}]", _fmt(_num(t["last_vs_first_pct"])),
                          "yes" if t["stationary"] else "no"])
    parts.append(md_table(["run", "series", "mean", "slope %/h", "95 % CI %/h", "last vs first hour %", "stationary"],
                          trows))
    parts.append(md_table(["run", "throughput stationary", "storage stationary"],
                          [[_run_name(r), "yes" if r["trend"]["throughput_stationary"] else "no",
                            "yes" if r["trend"]["storage_stationary"] else "no"] for r in rows]))
    parts.append(f"## Bottleneck (means from {warmup_min:g} min on; binding: nearest 1 among "
                 f"{', '.join(RANKED)}; queue limit and blocked/pending are 1 by construction)\n")
    parts.append(md_table(["run", "stations", "robots", "lanes", "queue limit", "blocks: blocked / pending",
                           "blocks: blocked / outstanding", "crossing wait robot-s/s", "dispatch wait s", "binding"],
                          [[_run_name(r)] + [_fmt(_num(r["bottleneck"]["utilisation"][k])) for k in RESOURCES]
                           + [_fmt(_num(r["bottleneck"]["crossing_wait_robots"])),
                              _fmt(_num(r["bottleneck"]["dispatch_wait_s"])), str(r["bottleneck"]["binding"])]
                           for r in rows]))
    return "\n".join(parts)


# --- the figure -------------------------------------------------------------------------------------------------

# (title, y label, [(sample key or a function of a sample, quantity label, line style)], log y)
_STATE_GROUPS = (("idle", ("idle",), "-"), ("crew (fetch, in block)", ("fetch", "in_block"), "--"),
                 ("to / at station", ("to_station", "at_station"), ":"),
                 ("put-away, dig trip", ("put_away", "dig_trip"), "-."))


def _state_share(names: tuple[str, ...]):
    return lambda s: sum(_num(s[f"share_{n}"]) for n in names)


PANELS: tuple[tuple[str, str, tuple, bool], ...] = (
    ("Throughput", "retrievals / hour", (("throughput_per_h", "", "-"),), False),
    ("Storage", "free cells (floor)", (("free_edge_cells", "edge", "-"), ("free_inner_cells", "inner", "--")), True),
    ("Targets of pending requests", "depth (rings) / share",
     (("target_depth_mean", "mean depth", "-"), ("direct_lift_share", "direct-lift share", "--")), False),
    ("Digs and slides", "per buried-target plan",
     (("digs_per_plan", "digs", "-"), ("slides_per_plan", "slides", "--")), False),
    ("Robots by state", "share of robot time",
     tuple((_state_share(names), label, style) for label, names, style in _STATE_GROUPS), False),
    ("Lanes", "lane occupancy", (("lane_occupancy", "", "-"),), False),
    ("Crossing waits", "waiting at segment mouths (robot-s / s)", (("crossing_wait_robots", "", "-"),), False),
    ("Stations and blocks", "share",
     (("station_utilisation", "station util.", "-"), ("blocked_of_outstanding", "blocked / outstanding", "--")),
     False),
    ("Dispatch wait", "issue to plan start (s)", (("dispatch_wait_s", "", "-"),), False),
)


def _value(sample: dict, key) -> float:
    return key(sample) if callable(key) else _num(sample[key])


def plot(rows: list[dict], path: str | None, title: str, warmup_min: float):
    """The figure (returned, and saved at ``path`` when given): a panel per measure over sim
    hours, a line per gamma and quantity (mean over seeds; light unlabelled lines per seed)."""
    plt = pyplot()
    ncols = 3
    nrows = math.ceil(len(PANELS) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 3.4 * nrows), squeeze=False)
    gammas = sorted({r["gamma"] for r in rows})
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    flat = [ax for line in axes for ax in line]
    end_h = max(s["t_h"] for r in rows for s in r["samples"])
    for ax, (ptitle, ylabel, quantities, log) in zip(flat, PANELS):
        for gi, g in enumerate(gammas):
            colour = colours[gi % len(colours)]
            group = [r for r in rows if r["gamma"] == g]
            for key, qlabel, style in quantities:
                series = []
                for r in group:
                    kept = [s for s in r["samples"] if s["t_s"] > s["t0_s"]]
                    series.append(([s["t_h"] for s in kept], [_value(s, key) for s in kept]))
                if len(group) > 1:
                    for t, y in series:
                        ax.plot(t, y, style, color=colour, alpha=0.25, linewidth=0.7, label="_seed")
                t = series[0][0]
                mean = [_mean([y[i] for _, y in series if i < len(y)]) for i in range(len(t))]
                label = f"{qlabel}, gamma={g:g}" if qlabel else f"gamma={g:g}"
                ax.plot(t, mean, style, color=colour, linewidth=1.6, label=label)
        if warmup_min > 0:
            ax.axvspan(0.0, warmup_min / 60.0, color="0.9", zorder=0)
        if log:
            ax.set_yscale("symlog", linthresh=10.0)
        ax.set_xlim(0.0, end_h)
        ax.set_title(ptitle)
        ax.set_xlabel("sim time (h)")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
    for ax in flat[len(PANELS):]:
        ax.set_visible(False)
    fig.suptitle(title + (f" (warm-up {warmup_min:g} min shaded)" if warmup_min > 0 else ""))
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100)
    return fig


# --- the command ------------------------------------------------------------------------------------------------

def _floats(ap: argparse.ArgumentParser, flag: str, text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        ap.error(f"{flag} {text!r}: not a comma-separated list of numbers")
    if not vals or not all(math.isfinite(v) for v in vals):
        ap.error(f"{flag} {text!r}: not a comma-separated list of finite numbers")
    return list(dict.fromkeys(vals))


def _seeds(ap: argparse.ArgumentParser, text: str) -> list[int]:
    try:
        if "," in text:
            return list(dict.fromkeys(int(x) for x in text.split(",")))
        n = int(text)
    except ValueError:
        ap.error(f"--seeds {text!r}: not a comma-separated list of integers or a count")
    if n < 1:
        ap.error(f"--seeds {text!r}: a count must be >= 1")
    return list(range(1, n + 1))


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m fc_harness.regime",
        description="Regime report of the FC floor at fixed parameters: time series of storage, plans, robots, "
                    "lanes and stations, trend tests for stationarity, and the binding resource.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--map", default="MAP2", help="shipped map name or a .yaml path")
    ap.add_argument("--robots", type=int, default=1600, help="fleet size")
    ap.add_argument("--rho", type=float, default=3.0, help="queue scale (fixed)")
    ap.add_argument("--gamma", default="0.5,5.5", help="comma-separated dig costs, one set of runs each")
    ap.add_argument("--alpha", type=float, default=1.0, help="slide cost")
    ap.add_argument("--beta", type=float, default=1.0, help="lift cost")
    ap.add_argument("--seeds", default="1,2,3", help="comma-separated seeds, or a count N for 1..N")
    ap.add_argument("--hours", type=float, default=8.0, help="sim hours per run")
    ap.add_argument("--every-min", type=float, default=10.0, help="sample interval (sim minutes)")
    ap.add_argument("--warmup-min", type=float, default=10.0,
                    help="sim minutes left out of the trend tests, the bottleneck and the progress lines")
    ap.add_argument("--out", default="runs/regime", help="output directory (runs saved in <out>/runs/)")
    ap.add_argument("--sim", action="append", default=[], metavar="KEY=VALUE",
                    help="SimConfig field for every run, JSON value (repeatable), e.g. --sim unladen_in_lanes=false")
    runner.add_arguments(ap, jobs=1)
    return ap


def main(argv: list[str] | None = None) -> None:
    ap = parser()
    args = ap.parse_args(argv)
    runner.use_arguments(ap, args)
    try:
        floor = load_floor(args.map)
        sim_overrides = parse_sim_overrides(args.sim, floor)
    except (FloorError, ValueError) as err:
        ap.error(str(err))
    gammas = _floats(ap, "--gamma", args.gamma)
    seeds = _seeds(ap, args.seeds)
    for g in gammas:
        bad = CostWeights(alpha=args.alpha, beta=args.beta, gamma=g).validate()
        if bad:
            ap.error(f"--alpha/--beta/--gamma: {bad}")
    if not (math.isfinite(args.hours) and args.hours > 0):
        ap.error(f"--hours must be finite and > 0, got {args.hours:g}")
    if not (math.isfinite(args.every_min) and args.every_min > 0):
        ap.error(f"--every-min must be finite and > 0, got {args.every_min:g}")
    if not (math.isfinite(args.warmup_min) and args.warmup_min >= 0):
        ap.error(f"--warmup-min must be finite and >= 0, got {args.warmup_min:g}")
    if args.hours * 60.0 <= args.warmup_min:
        ap.error(f"--hours {args.hours:g} ({args.hours * 60:g} min) must exceed --warmup-min {args.warmup_min:g}")
    if (args.hours * 60.0 - args.warmup_min) / args.every_min < MIN_TREND_SAMPLES:
        ap.error(f"--every-min {args.every_min:g}: fewer than {MIN_TREND_SAMPLES} samples after the warm-up "
                 f"({args.hours * 60 - args.warmup_min:g} min) for the trend tests")
    try:
        SimConfig(robots=args.robots, rho=args.rho, **sim_overrides).validate(floor)
    except (FloorError, ValueError, TypeError) as err:
        ap.error(str(err))

    stem = Path(args.map).stem  # a map given by path: its file name
    runs_dir = Path(args.out) / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    jobs = []
    for g in gammas:
        for s in seeds:
            run_args = (args.map, args.robots, args.rho, g, s, args.hours, args.every_min, args.alpha, args.beta,
                        sim_overrides)
            want = dict(zip(RUN_KEYS[:10], (args.map, args.robots, args.rho, g, s, args.hours, args.every_min,
                                            args.alpha, args.beta, sim_overrides)),
                        sampler_version=SAMPLER_VERSION, model_version=MODEL_VERSION)
            weights = "" if (args.alpha, args.beta) == (1.0, 1.0) else f"_a{args.alpha:g}_b{args.beta:g}"
            name = f"regime_{stem}_{args.robots}_rho{args.rho:g}_g{g:g}{weights}_s{s}"
            jobs.append(runner.Job(name, s, run_one, run_args, runs_dir / f"{name}.json",
                                   functools.partial(_same_run, want=json.loads(json.dumps(want)))))
    results = runner.run_jobs(jobs, args.jobs, functools.partial(_describe, warmup_min=args.warmup_min))
    rows = []
    for name, row in results.items():
        row = dict(row, name=name)
        row["trend"] = run_trends(row, args.warmup_min)
        row["bottleneck"] = bottleneck(row, args.warmup_min)
        rows.append(row)
    by_gamma = gamma_hourly(rows)
    prefix = os.path.join(args.out, f"{stem}_{args.robots}_rho{args.rho:g}_regime")
    title = f"{stem}, {args.robots} robots, rho {args.rho:g}: regime"
    from fc_harness.summary import clean

    report = {"args": vars(args), "ranked": list(RANKED),
              "hourly": {f"{g:g}": table for g, table in by_gamma.items()}, "runs": rows}
    with open(prefix + ".json", "w", encoding="utf-8") as fh:
        json.dump(clean(report), fh, separators=(",", ":"), allow_nan=False)
    with open(prefix + ".md", "w", encoding="utf-8") as fh:
        fh.write(markdown(title, rows, by_gamma, args.warmup_min))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # an all-NaN series (e.g. no buried target) has no limits
        fig = plot(rows, prefix + ".png", title, args.warmup_min)
    pyplot().close(fig)
    for r in rows:
        t, b = r["trend"], r["bottleneck"]
        print(f"{r['name']}: throughput {_fmt(_num(t['throughput_per_h']['mean']))}/h, "
              f"slope {_fmt(_num(t['throughput_per_h']['slope_pct_per_h']))} %/h, "
              f"stationary: throughput {'yes' if t['throughput_stationary'] else 'no'}, "
              f"storage {'yes' if t['storage_stationary'] else 'no'}; binding: {b['binding']}")
    print("wrote", prefix + ".json", prefix + ".md", prefix + ".png")


if __name__ == "__main__":
    main()
