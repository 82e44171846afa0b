"""The tuners compared on the paper's scenarios (issue 13; docs/tuners.md).

    python -m fc_harness.experiments tuners --out runs/tuners [--scenarios rq3,rq4] [--methods esc,spsa]

Every tuner of :mod:`esc_tuner_node.tuners` (``RunSpec.method``) runs on
every selected scenario, on the same evaluation seeds (``--seed0`` on,
``--seeds`` of them), so each measure is paired by seed. ``fixed`` (the
scenario's start values held) and ``oracle`` (the best fixed values of the
scenario's floor) are the references and always run.

The oracle of a floor (map, fleet, logout or not) is chosen by a sweep of
fixed values over a ``--grid`` x ``--grid`` grid inside the floor's tuning
ranges (the midpoints of equal cells, so never a range end), each point on
``--sweep-seeds`` seeds offset by :data:`SWEEP_SEED_OFFSET`: disjoint from
the evaluation seeds, so the oracle is not chosen on the noise of the runs it
is compared with. The point of the highest mean throughput after warm-up is
the oracle; the oracle method then holds it on the evaluation seeds. Every
scenario on one floor shares its sweep and its oracle runs (one set of run
files), and the transfer and ``at_optimum`` scenarios start from MAP1/300's
oracle values (clipped into the test map's ranges).

All runs go through :func:`fc_harness.study.run_all` (Ray tasks, one
JSON file per run, a rerun runs only what is not saved, failures reported
without stopping the study) in two rounds: the sweeps, then the evaluation.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from itertools import accumulate
from pathlib import Path

import numpy as np

from esc_tuner_node.throughput import TIME_EPS_S
from esc_tuner_node.tuners import METHODS
from fc_harness.inprocess import RunSpec
from fc_harness.study import (
    applied_mean,
    check_rq4_hours,
    floor_of,
    gain_pct,
    gamma_at,
    map_range,
    md_table,
    mean_ci,
    pyplot,
    rate,
    run_all,
    save_results,
)
from fc_sim_node.simulation import rq4_events

WARMUP_S = 600.0  # throughput is counted from here (the tuners' warm-up)
LAST_S = 7200.0  # the "last 2 h" measure
SPAN_S = 3600.0  # trailing mean of the time-to-oracle and recovery measures
WITHIN = 0.98  # "within 2 % of the oracle"
SWEEP_SEED_OFFSET = 1000  # sweep seeds start at seed0 + this
PLOT_SPAN_S = 1800.0  # trailing mean in the plots
REFERENCES = ("fixed", "oracle")
TABLE1_LEVELS = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9)  # initial dig cost, normalised on MAP2's gamma range
TRANSFER_FLOORS = (("MAP1", 200), ("MAP1", 400), ("MAP1_N1", 200), ("MAP1_N1", 300), ("MAP1_N1", 400))


@dataclass(frozen=True)
class Floor:
    """Where an oracle is chosen: a map, a fleet and whether the RQ4 logout happens."""

    map: str
    robots: int
    logout: bool = False

    @property
    def key(self) -> str:
        return f"{self.map}_r{self.robots}" + ("_logout" if self.logout else "")

    def events(self) -> list:
        return rq4_events(0.5) if self.logout else []


REFERENCE_FLOOR = Floor("MAP1", 300)  # the transfer and at_optimum start values are its oracle's


@dataclass(frozen=True)
class Scenario:
    """A floor and where the tuners start: ``rho0`` and ``gamma0`` (None: 0.4 of
    the map's gamma range), or, with ``start_at``, that floor's oracle values
    clipped into this map's ranges. ``group`` is the ``--scenarios`` name it is
    also selected by."""

    name: str
    group: str
    floor: Floor
    rho0: float = 3.0
    gamma0: float | None = None
    start_at: Floor | None = None


def scenarios() -> list[Scenario]:
    """Every scenario of the study, in table order."""
    out = [Scenario(f"rq3_rho{r:g}", "rq3", REFERENCE_FLOOR, rho0=r) for r in (1.0, 2.0, 3.0)]
    out.append(Scenario("at_optimum", "at_optimum", REFERENCE_FLOOR, start_at=REFERENCE_FLOOR))
    out.append(Scenario("rq4", "rq4", Floor("MAP2", 1600, logout=True)))
    out += [Scenario(f"table1_g{g:g}", "table1", Floor("MAP2", 1600), gamma0=gamma_at("MAP2", g))
            for g in TABLE1_LEVELS]
    out += [Scenario(f"transfer_{m}_r{n}", "transfer", Floor(m, n), start_at=REFERENCE_FLOOR)
            for m, n in TRANSFER_FLOORS]
    return out


def select(names: str | None, every: Sequence[Scenario]) -> list[Scenario]:
    """The scenarios named in the comma list ``names`` (a scenario's name or its
    group; None: all), in table order; ValueError naming an unknown name and the valid ones."""
    if names is None:
        return list(every)
    wanted = [n.strip() for n in names.split(",") if n.strip()]
    valid = list(dict.fromkeys([s.group for s in every] + [s.name for s in every]))
    unknown = [n for n in wanted if n not in valid]
    if unknown or not wanted:
        raise ValueError(f"--scenarios: unknown {', '.join(unknown) or '(none given)'}; valid: {', '.join(valid)}")
    return [s for s in every if s.name in wanted or s.group in wanted]


def methods_run(names: str) -> list[str]:
    """The tuners of the comma list ``names`` plus the references, in METHODS order;
    ValueError naming an unknown method."""
    wanted = {n.strip() for n in names.split(",") if n.strip()}
    unknown = sorted(wanted - set(METHODS))
    if unknown:
        raise ValueError(f"--methods: unknown {', '.join(unknown)}; valid: {', '.join(METHODS)}")
    return [m for m in METHODS if m in wanted or m in REFERENCES]


# --- the oracle --------------------------------------------------------------
def levels(lower: float, upper: float, n: int) -> list[float]:
    """``n`` >= 1 values inside [lower, upper]: the midpoints of ``n`` equal cells."""
    if n < 1:
        raise ValueError(f"a grid needs >= 1 level, got {n}")
    return [lower + (k + 0.5) * (upper - lower) / n for k in range(n)]


def grid(map_name: str, n: int) -> list[tuple[float, float]]:
    """The sweep's (gamma, rho) points on ``map_name``'s tuning ranges, ``n`` levels each."""
    return [(g, r) for g in levels(*map_range(map_name, "gamma"), n) for r in levels(*map_range(map_name, "rho"), n)]


def choose_oracle(means: Mapping[tuple[float, float], float]) -> tuple[float, float]:
    """The point of the highest finite mean (the first in order on a tie);
    ValueError when no mean is finite (no run had throughput after warm-up)."""
    finite = {p: m for p, m in means.items() if math.isfinite(m)}
    if not finite:
        raise ValueError("no sweep point has a finite mean throughput")
    return max(finite, key=finite.__getitem__)


Point = tuple[float, float]


def refine(means: dict[Point, float], evaluate, ranges: tuple[tuple[float, float], tuple[float, float]],
           n: int, rounds: int, stop_pct: float, resolution: tuple[float, float] = (0.0, 0.0)) -> list[dict]:
    """Refine the grid's best point locally: each round halves the spacing
    of the round before (the grid's ``(upper - lower) / n`` at first, never
    below ``resolution``, gamma's and rho's: rho acts through the rounded
    queue limit, so finer rho steps only repeat runs; points are then put
    on multiples of it) and evaluates the 3 x 3 neighbourhood of the best
    point so far, clipped into ``ranges``; ``evaluate(points)`` returns the
    means of the points not yet run, added to ``means`` (in place). It stops
    after ``rounds`` rounds, after a round with no new point (the model's
    resolution reached), or after the first round whose best gains less
    than ``stop_pct`` % over the best before it once every step with a
    resolution is at it (a coarser round that gains nothing does not show
    that a finer one will not: MAP1/300's oracle gained nothing at half the
    grid's spacing and 1.2 % at a quarter, docs/tuners.md): a regret is in
    % of the oracle's throughput, so that gain is how far the round moved
    every regret. Returns one row per round: ``{"round", "step", "point", "mean",
    "gain_pct"}``, round 0 the grid's best."""
    def snap(x: float, res: float, lo: float, hi: float) -> float:
        return min(max(round(x / res) * res if res > 0 else x, lo), hi)

    best = choose_oracle(means)
    steps = [(hi - lo) / n for lo, hi in ranges]
    history = [{"round": 0, "step": steps, "point": list(best), "mean": means[best], "gain_pct": math.nan}]
    for k in range(1, rounds + 1):
        steps = [max(d / 2.0, res) for d, res in zip(steps, resolution)]
        around = [(snap(best[0] + i * steps[0], resolution[0], *ranges[0]),
                   snap(best[1] + j * steps[1], resolution[1], *ranges[1]))
                  for i in (-1, 0, 1) for j in (-1, 0, 1)]
        new = [p for p in dict.fromkeys(around) if p not in means]
        if not new:
            break
        means.update(evaluate(new))
        before = means[best]
        best = choose_oracle(means)
        gain = 100.0 * (means[best] / before - 1.0)
        history.append({"round": k, "step": steps, "point": list(best), "mean": means[best], "gain_pct": gain})
        if gain < stop_pct and all(d <= res for d, res in zip(steps, resolution) if res > 0):
            break
    return history


def start_values(sc: Scenario, oracles: Mapping[str, tuple[float, float]]) -> tuple[float | None, float]:
    """(gamma0, rho0) of ``sc`` (see :class:`Scenario`); KeyError when its ``start_at`` oracle is missing."""
    if sc.start_at is None:
        return sc.gamma0, sc.rho0
    g, r = oracles[sc.start_at.key]
    (g_lo, g_hi), (r_lo, r_hi) = map_range(sc.floor.map, "gamma"), map_range(sc.floor.map, "rho")
    return min(g_hi, max(g_lo, g)), min(r_hi, max(r_lo, r))


# --- measures (pure, on summaries: {"windows": [...], "sim": {...}}) --------
def trailing_rates(windows: Sequence[Mapping], span_s: float, t_from_s: float = 0.0) -> list[tuple[float, float]]:
    """``(t, rate)`` at each window end ``t >= t_from_s + span_s``: the throughput (per
    hour) of the windows inside ``[t - span_s, t]``, counted as ``interval_throughput``
    counts them. ``windows`` in time order, not overlapping (a run's windows)."""
    done = [0, *accumulate(w["completed"] for w in windows)]
    covered = [0.0, *accumulate(w["t_end"] - w["t_start"] for w in windows)]
    out, first = [], 0  # first: the earliest window inside the trailing span
    for i, w in enumerate(windows):
        t = w["t_end"]
        while first <= i and windows[first]["t_start"] < t - span_s - TIME_EPS_S:
            first += 1
        span = covered[i + 1] - covered[first]
        if t >= t_from_s + span_s - TIME_EPS_S and span > 0:
            out.append((t, (done[i + 1] - done[first]) * 3600.0 / span))
    return out


def time_to_reach(windows: Sequence[Mapping], target: float, t_from_s: float, span_s: float = SPAN_S) -> float | None:
    """The first window end at which the trailing ``span_s`` mean, counted from
    ``t_from_s`` on, is at least ``target`` (per hour); None if it never is."""
    return next((t for t, y in trailing_rates(windows, span_s, t_from_s) if y >= target), None)


def regret_pct(tuner: float, oracle: float) -> float:
    """How far below the oracle, in % of it (negative: above it)."""
    return 100.0 * (1.0 - tuner / oracle)


def _hours(t_s: float | None) -> float | None:
    return None if t_s is None else t_s / 3600.0


def tuner_measures(runs: Sequence[dict], fixed: Sequence[dict], oracle: Sequence[dict], end_s: float,
                   logout: bool = False) -> dict:
    """The measures of one tuner on one scenario; the three lists are its, the
    fixed policy's and the oracle's runs, paired by position (seed).

    Throughput after warm-up (from WARMUP_S) and over the last 2 h of the
    ``end_s`` run (from ``max(WARMUP_S, end_s - 2 h)``), per seed; gain over
    fixed and regret to the oracle, both windows, as (mean, CI lo, CI hi) of
    the per-seed values (NaN bounds for one seed); ``time_to_oracle_h``: per
    seed, when the trailing 1 h mean after warm-up first reaches WITHIN x the
    oracle's throughput after warm-up (hours from the start, None if never);
    with ``logout``, ``recovery_h``: per seed, hours from the logout
    (``sim.event_times_s[0]``) until the trailing 1 h mean after it reaches
    WITHIN x the oracle's throughput after the logout (None if never), and
    ``logout_s``. ValueError when the lists differ in length or are empty.
    """
    if not runs or not len(runs) == len(fixed) == len(oracle):
        raise ValueError(f"paired runs needed: {len(runs)} tuner, {len(fixed)} fixed, {len(oracle)} oracle")
    last = max(WARMUP_S, end_s - LAST_S)
    out: dict = {}
    for label, t_from in (("after_warmup", WARMUP_S), ("last_2h", last)):
        mine, ref, best = ([rate(s, t_from) for s in group] for group in (runs, fixed, oracle))
        out[label] = mine
        out[f"gain_{label}_pct"] = mean_ci([gain_pct(x, y) for x, y in zip(mine, ref)])
        out[f"regret_{label}_pct"] = mean_ci([regret_pct(x, y) for x, y in zip(mine, best)])
    out["time_to_oracle_h"] = [_hours(time_to_reach(s["windows"], WITHIN * rate(o, WARMUP_S), WARMUP_S))
                               for s, o in zip(runs, oracle)]
    if logout:
        t_out = [s["sim"]["event_times_s"][0] for s in runs]
        reached = [time_to_reach(s["windows"], WITHIN * rate(o, t), t) for s, o, t in zip(runs, oracle, t_out)]
        out["logout_s"] = t_out
        out["recovery_h"] = [None if r is None else _hours(r - t) for r, t in zip(reached, t_out)]
    return out


# --- the study ---------------------------------------------------------------
def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The ``tuners`` experiment's own options."""
    names = list(dict.fromkeys(s.group for s in scenarios()))
    ap.add_argument("--scenarios", default=None,
                    help=f"tuners: scenarios or groups to run, comma-separated (default all: {','.join(names)})")
    ap.add_argument("--methods", default=",".join(METHODS),
                    help="tuners: the tuners compared (default %(default)s; fixed and oracle always run: "
                         "the references)")
    ap.add_argument("--grid", type=int, default=4,
                    help="tuners: oracle sweep levels per parameter (default %(default)s)")
    ap.add_argument("--sweep-seeds", type=int, default=2,
                    help=f"tuners: seeds of each oracle sweep point (default %(default)s; "
                         f"seed0 + {SWEEP_SEED_OFFSET} on)")
    ap.add_argument("--refine", type=int, default=3,
                    help="tuners: rounds of local refinement round the grid's best point, each at half the "
                         "spacing before (default %(default)s; 0: the grid alone)")
    ap.add_argument("--refine-stop", type=float, default=0.5,
                    help="tuners: stop refining after a round that gains less than this %% of throughput, once "
                         "rho's step is at the queue limit's resolution: refining further then moves no regret "
                         "by more (default %(default)s)")


def _spec(a: argparse.Namespace, floor: Floor, seed: int, method: str, gamma0: float | None, rho0: float,
          oracle: Mapping[str, float] | None = None) -> RunSpec:
    return RunSpec(map=floor.map, robots=floor.robots, hours=a.hours, seed=seed, rho0=rho0, gamma0=gamma0,
                   method=method, oracle=dict(oracle or {}), events=floor.events(), sim=a.sim, esc=a.esc)


def _held(a: argparse.Namespace, floor: Floor, seed: int, point: tuple[float, float]) -> RunSpec:
    """The oracle method holding ``point`` (gamma, rho) from the start."""
    g, r = point
    return _spec(a, floor, seed, "oracle", g, r, {"gamma": g, "rho": r})


def _sweep_name(floor: Floor, point: tuple[float, float], seed: int) -> str:
    return f"sweep_{floor.key}_g{point[0]:g}_rho{point[1]:g}_s{seed}"


def _run_name(sc: Scenario, method: str, seed: int) -> str:
    # the oracle runs are the floor's, shared by its scenarios
    return f"oracle_{sc.floor.key}_s{seed}" if method == "oracle" else f"{sc.name}_{method}_s{seed}"


def check(a: argparse.Namespace) -> tuple[list[Scenario], list[str]]:
    """The chosen scenarios and methods; ValueError naming the option when the options do not fit."""
    if a.map or a.robots:
        raise ValueError("--map and --robots do not apply: each scenario has its floor")
    if a.grid < 1 or a.sweep_seeds < 1:
        raise ValueError("--grid and --sweep-seeds must be >= 1")
    if a.refine < 0 or not a.refine_stop >= 0:
        raise ValueError("--refine and --refine-stop must be >= 0")
    if a.hours * 3600.0 <= WARMUP_S:
        raise ValueError(f"--hours must be > {WARMUP_S / 3600.0:.2f}: throughput counts from {WARMUP_S:g} s "
                         "(and the time to the oracle needs a trailing hour after that)")
    if a.seeds > SWEEP_SEED_OFFSET:
        raise ValueError(f"--seeds must be <= {SWEEP_SEED_OFFSET}: the sweep seeds start at seed0 + "
                         f"{SWEEP_SEED_OFFSET}, disjoint from the evaluation seeds")
    chosen = select(a.scenarios, scenarios())
    if any(sc.floor.logout for sc in chosen):
        check_rq4_hours(a.hours)
    return chosen, methods_run(a.methods)


def sweep(a: argparse.Namespace, out: Path, floors: Iterable[Floor]) -> dict[str, dict]:
    """Run the sweeps of ``floors`` and refine each (:func:`refine`); return
    each floor's oracle as ``{key: {"gamma", "rho", "means": [[gamma, rho,
    mean /h], ...] (grid and refined points), "seeds", "refinement": refine's
    rows}}``."""
    seeds = range(a.seed0 + SWEEP_SEED_OFFSET, a.seed0 + SWEEP_SEED_OFFSET + a.sweep_seeds)
    points = {f: grid(f.map, a.grid) for f in floors}
    res = run_all({_sweep_name(f, p, s): _held(a, f, s, p) for f, ps in points.items() for p in ps for s in seeds},
                  out, a.jobs)
    oracles = {}
    for f, ps in points.items():
        def evaluate(new: Sequence[Point], f: Floor = f) -> dict[Point, float]:
            done = run_all({_sweep_name(f, p, s): _held(a, f, s, p) for p in new for s in seeds}, out, a.jobs)
            return {p: float(np.mean([rate(done[_sweep_name(f, p, s)], WARMUP_S) for s in seeds])) for p in new}

        means = {p: float(np.mean([rate(res[_sweep_name(f, p, s)], WARMUP_S) for s in seeds])) for p in ps}
        ranges = (map_range(f.map, "gamma"), map_range(f.map, "rho"))
        history = refine(means, evaluate, ranges, a.grid, a.refine, a.refine_stop,
                         (0.0, 1.0 / floor_of(f.map).nominal_queue))
        g, r = history[-1]["point"]
        last = history[-1]["gain_pct"]
        print(f"oracle of {f.key}: gamma={g:g}, rho={r:g} ({means[(g, r)]:.1f}/h after warm-up, "
              f"{len(seeds)} sweep seeds; {len(history) - 1} refinement rounds"
              + (f", the last gained {last:.2f} %" if len(history) > 1 else "") + ")", flush=True)
        oracles[f.key] = {"gamma": g, "rho": r, "means": [[*p, m] for p, m in means.items()], "seeds": list(seeds),
                          "refinement": history}
    return oracles


def _interval(ci: Sequence[float]) -> str:
    m, lo, hi = ci
    if not math.isfinite(m):
        return "-"
    return f"{m:+.2f}" if not math.isfinite(lo) else f"{m:+.2f} [{lo:+.2f}, {hi:+.2f}]"


def _reached(hours: Sequence[float | None]) -> str:
    got = [h for h in hours if h is not None]
    return f"{np.mean(got):.2f} ({len(got)}/{len(hours)})" if got else f"- (0/{len(hours)})"


def exp_tuners(a: argparse.Namespace, out: Path) -> None:
    """The comparison (module docstring): runs, results.json, results.md, one PNG per scenario.
    The options are those :func:`check` accepted (fc-experiments checks them before
    anything is written); exits (SystemExit) as run_all does when a run fails."""
    chosen, methods = check(a)
    floors = list(dict.fromkeys([s.floor for s in chosen] + [s.start_at for s in chosen if s.start_at]))
    oracles = sweep(a, out, floors)
    points = {k: (o["gamma"], o["rho"]) for k, o in oracles.items()}
    seeds = range(a.seed0, a.seed0 + a.seeds)
    specs = {}
    for sc in chosen:
        gamma0, rho0 = start_values(sc, points)
        for m in methods:
            for s in seeds:
                specs[_run_name(sc, m, s)] = (_held(a, sc.floor, s, points[sc.floor.key]) if m == "oracle"
                                              else _spec(a, sc.floor, s, m, gamma0, rho0))
    res = run_all(specs, out, a.jobs)
    end_s, last = a.hours * 3600.0, max(WARMUP_S, a.hours * 3600.0 - LAST_S)
    rows, data = [], []
    for sc in chosen:
        runs = {m: [res[_run_name(sc, m, s)] for s in seeds] for m in methods}
        start = runs["fixed"][0]["config"]  # the start values, gamma0 resolved
        entry: dict = {"scenario": sc.name, "floor": sc.floor.key,  # its oracle: results.json "oracles"
                       "gamma0": start["gamma0"], "rho0": start["rho0"], "tuners": {}}
        for m in methods:
            d = tuner_measures(runs[m], runs["fixed"], runs["oracle"], end_s, sc.floor.logout)
            for p in ("gamma", "rho"):
                d[f"{p}_last_2h"] = [applied_mean(r, p, last) for r in runs[m]]
            entry["tuners"][m] = d
            rows.append([sc.name, m, float(np.mean(d["after_warmup"])), float(np.mean(d["last_2h"])),
                         *(_interval(d[k]) for k in ("gain_after_warmup_pct", "gain_last_2h_pct",
                                                     "regret_after_warmup_pct", "regret_last_2h_pct")),
                         _reached(d["time_to_oracle_h"]), _reached(d["recovery_h"]) if sc.floor.logout else "",
                         float(np.mean(d["gamma_last_2h"])), float(np.mean(d["rho_last_2h"]))])
        data.append(entry)
        _plot(out, sc, runs, entry)
    table = md_table(["scenario", "tuner", "/h after warm-up", "/h last 2 h", "gain % after warm-up",
                      "gain % last 2 h", "regret % after warm-up", "regret % last 2 h",
                      "time to 2 % of oracle (h)", "recovery after logout (h)", "gamma (last 2 h)",
                      "rho (last 2 h)"], rows)
    table += (f"\n{a.hours:g} h runs, {_seeds_text(seeds)}; gain over fixed and regret to the "
              f"oracle in % with 95 % t-intervals; throughput after warm-up is from {WARMUP_S:g} s. Time to 2 % "
              f"of the oracle: mean hours from the start until the trailing 1 h mean first reaches "
              f"{WITHIN:g} x the oracle's (seeds that reach it / all). Recovery: hours after the logout until "
              f"the trailing 1 h mean reaches {WITHIN:g} x the oracle's after the logout. In at_optimum (if run) "
              f"every tuner starts at MAP1/300's oracle values: its regret is the loss when started at the "
              f"optimum.{_short_run_caveats(a.hours, len(seeds))}\n\n"
              f"Oracles ({a.grid} x {a.grid} grid, {a.sweep_seeds} sweep seed{'s' if a.sweep_seeds > 1 else ''} from "
              f"{a.seed0 + SWEEP_SEED_OFFSET}):\n\n"
              + "".join(f"- {k}: gamma {o['gamma']:g}, rho {o['rho']:g}{_refined_text(o['refinement'])}\n"
                        for k, o in oracles.items()))
    save_results(out, {"hours": a.hours, "seeds": list(seeds), "grid": a.grid, "oracles": oracles, "scenarios": data},
          table, "Tuners compared")


def _refined_text(history: Sequence[Mapping]) -> str:
    """How the oracle moved from the grid's best (``refine``'s rows)."""
    if len(history) < 2:
        return " (the grid's best)"
    g0, r0 = history[0]["point"]
    return (f" (grid's best gamma {g0:g}, rho {r0:g}; {len(history) - 1} refinement rounds, "
            + ", ".join(f"{h['gain_pct']:+.2f} %" for h in history[1:]) + " in throughput)")


def _seeds_text(seeds: Sequence[int]) -> str:
    return f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}-{seeds[-1]} paired"


def _short_run_caveats(hours: float, n_seeds: int) -> str:
    """What the table's columns mean when the runs or the seeds are too few for them ("" if nothing)."""
    notes = []
    if n_seeds < 2:
        notes.append("one seed, so no intervals (shown as -)")
    if hours * 3600.0 - WARMUP_S < LAST_S:
        notes.append(f"runs end less than {LAST_S / 3600.0:g} h after warm-up, so the last-2-h columns "
                     "cover the whole run after warm-up")
    if hours * 3600.0 < WARMUP_S + SPAN_S:
        notes.append("runs end before a trailing hour after warm-up, so no time to 2 % of the oracle exists")
    return "".join(f" Note: {n}." for n in notes)


def _plot(out: Path, sc: Scenario, runs: Mapping[str, Sequence[dict]], entry: dict) -> None:
    """``<out>/<scenario>.png``: trailing throughput, gamma and rho applied, one line per tuner (seed seed0)."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for m, summaries in runs.items():
        s = summaries[0]
        trail = trailing_rates(s["windows"], PLOT_SPAN_S)
        axes[0].plot([t / 3600.0 for t, _ in trail], [y for _, y in trail], label=m)
        for ax, p in zip(axes[1:], ("gamma", "rho")):
            ax.step([u["t"] / 3600.0 for u in s["esc_updates"]],
                    [u["parameters"][p]["applied_raw"] for u in s["esc_updates"]], where="post", label=m)
    if sc.floor.logout:
        for ax in axes:
            ax.axvline(entry["tuners"]["fixed"]["logout_s"][0] / 3600.0, color="tab:red", linestyle=":")
    axes[0].set(ylabel=f"throughput /h ({PLOT_SPAN_S / 60:g}-min mean)",
                title=f"{sc.name} ({sc.floor.key}), seed {runs['fixed'][0]['config']['seed']}")
    axes[1].set(ylabel="gamma applied")
    axes[2].set(ylabel="rho applied", xlabel="sim time (h)")
    axes[0].legend(fontsize=8, ncol=3)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / f"{sc.name}.png", dpi=110)
    plt.close(fig)
