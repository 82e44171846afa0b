"""Tuning ranges of a map, from its planner and its floor (never from throughput).

    python -m fc_harness.tuning_ranges --map MAP2 --robots 1600 --rho 3 --every 5 --samples 3000 --out docs/ranges/
    python -m fc_harness.tuning_ranges --map MAP2 --robots 1600 --rho 3 --every 5 --samples 3000 \\
        --weights seconds --out docs/ranges/

**Weights** (``--weights``, :mod:`fc_harness.weights`): ``count`` (the
default) plans with alpha = beta = 1, ``seconds`` with alpha and beta the
robot-seconds of one SLIDE and one LIFT in the simulator's kinematics
(4.19 s, 5.69 s by default), so that gamma is in seconds. Recording and
replanning use the same alpha and beta; the default ``--grid`` is
``0:20:0.25`` at count weights and ``0:60:0.1`` at seconds (ties then fall
off the integers, and the switch reaches about five times as far).

**gamma** (the planner's dig cost). The simulator runs in process at each
operating point (``--rho``, the planner's gamma at ``--record-gamma``, the A*
planner with its default budgets) and the planner callable is wrapped so that
every ``--every``-th DigoutRequest the floor produces after ``--warmup-min``
is kept, ``--samples`` of them per operating point (deterministic from the
seed). Every kept request is then replanned over the gamma grid (``--grid``,
the weights' alpha and beta, default budgets) and per gamma the tool
measures the share of plans with at least one DIG, and DIGs, SLIDEs and
LIFTs per plan.

Rule (docs/esc.md, "Tuning ranges"). Plan costs are ``alpha n_slide +
beta n_lift`` plus gamma times the number of digs, so plans switch from
digs to slides at *switch points*, the gammas where two plans tie: with
alpha = beta = 1 mostly integer gammas, one unit apart; with seconds
weights sums of 4.19 s and 5.69 s divided by the digs saved, spaced
unevenly. The switch points that each carry at least 5 % of the whole
switch (of the dig share, or of digs per plan) span ``[b_first, b_last]``;
the range adds the dither's half swing ``a W`` on either side,
``[b_first - a W, b_last + a W]`` with ``W = (b_last - b_first) / (1 - 2 a)``
(``a`` = 0.1, the ESC amplitude; the lower bound clipped at the grid's
start). So from either bound, where the projection makes the dither
one-sided, the swing reaches the outermost switch point, and inside the
range the swing ``2 a W`` spans the gaps between significant switch points
when it is at least the largest of them (``rule.largest_gap`` against
``rule.swing``; with unit gaps when ``b_last - b_first >= 4``). The tool
reports, per grid gamma, the share of plans whose digs differ between the
two extremes of the dither. Outside the range plans hardly change with
gamma, so a dither there would move nothing.

**Switch spectrum** (:func:`switch_spectrum`): per grid step
``(grid[i], grid[i + 1]]``, the share of all plan changes (a request's
``(n_dig, n_slide, n_lift)`` differing between the two grid gammas) that
happen there, and the share of requests whose plan changes there;
``max_switch_share`` is the largest share of plan changes at one step, at
gamma ``max_switch_gamma`` (the step's lower end, as for switch points).

**rho** (the queue factor: queue limit ``round(rho * nominal_queue)``),
from the floor alone: ``lower = 2 / nominal_queue`` (a queue limit of 2, one
pod at the pick and one on its way: below it every station idles during each
trip), ``upper = robots / (stations * nominal_queue)`` with the map's fleet,
rounded down to 0.1 (all stations' outstanding requests then equal the fleet:
above it a larger limit only lengthens queues, as no robot is left to serve
the extra requests).

The recordings and the replanning (in chunks) run as Ray tasks, ``--jobs``
at a time (``--jobs 1`` too), on a local Ray or the cluster of ``--address``
(:func:`fc_harness.runner.map_tasks`); the result is the same as in one
process (:func:`measure` without ``jobs``). Nothing is saved on the way: an
interrupted command (Ctrl-C: exit 130) starts again from the beginning.

Writes ``<out>/<map>_ranges.json`` (curves, rule, ranges, the switch
spectrum, the command) and ``<out>/<map>_ranges.png`` (the curves against
gamma, the range shaded, the spectrum as bars), ``<map>_seconds_ranges.*``
at seconds weights, and prints the spectrum's
summary and the ``tuning:`` line for the map YAML (at seconds weights its
gamma range is in seconds: for runs with ``weights`` seconds only).
"""

from __future__ import annotations

import argparse
import bisect
import json
import math
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

from fc_digout.plan import CostWeights, DigoutRequest, Plan, PlanStatus
from fc_harness import runner
from fc_harness.inprocess import parse_sim_overrides, sim_config
from fc_harness.weights import WEIGHTS, WEIGHTS_HELP, plan_weights
from fc_sim_node.floor import Floor, FloorError, load_floor
from fc_sim_node.simulation import Simulation

SIGNIFICANT = 0.05
"""A switch point counts for the range when at least this part of the switch happens there."""
RULE_CURVES = ("share_with_dig", "digs_per_plan")
"""The curves whose switch points the rule takes (the union)."""
DITHER_AMPLITUDE = 0.10
"""The ESC dither amplitude, a fraction of the range (EscSettings.amplitude's default)."""
RHO_STEP = 0.1
"""rho's upper bound is rounded down to this."""
DEFAULT_GRID = {"count": "0:20:0.25", "seconds": "0:60:0.1"}
"""``--grid`` by ``--weights``: gamma in counts, or in seconds (ties off the grid, so a finer step)."""
RECORD_GAMMA_ACTIONS = 2.0
"""``--record-gamma`` by default: this many times the mean of alpha and beta (2 at count
weights, mid-transition; 9.88 s at the default kinematics' seconds)."""

Counts = tuple[int, int, int, int]
"""One plan: (digs, slides, lifts, 1 if the budget stopped the search else 0)."""


@dataclass(frozen=True)
class OperatingPoint:
    """Where requests are recorded: queue factor, the planner's gamma, seed,
    and the planner's alpha and beta (``weights``, fc_harness.weights)."""

    rho: float
    gamma: float
    seed: int
    weights: str = "count"


class RecordingPlanner:
    """The A* planner at ``gamma`` (and ``alpha``, ``beta``) that keeps every
    ``every``-th request it is asked after ``warmup_s`` sim seconds, up to
    ``samples`` of them."""

    def __init__(self, gamma: float, warmup_s: float, every: int, samples: int, alpha: float = 1.0,
                 beta: float = 1.0):
        from planner_node.search import plan_digout

        self._plan = plan_digout
        self.weights = CostWeights(alpha=alpha, beta=beta, gamma=gamma)
        self.warmup_s, self.every, self.samples = warmup_s, every, samples
        self.sim: Simulation | None = None
        self.calls = 0
        self.requests: list[DigoutRequest] = []

    def __call__(self, request: DigoutRequest) -> Plan:
        if self.sim is not None and self.sim.now >= self.warmup_s and len(self.requests) < self.samples:
            self.calls += 1
            if self.calls % self.every == 0:
                self.requests.append(request)
        return self._plan(request, self.weights)

    @property
    def done(self) -> bool:
        return len(self.requests) >= self.samples


def record(floor: Floor, robots: int, point: OperatingPoint, *, warmup_s: float = 600.0, every: int = 5,
           samples: int = 500, max_s: float = 8 * 3600.0, sim: dict | None = None) -> tuple[list[DigoutRequest], dict]:
    """The DigoutRequests the floor produces at ``point`` (every target, those
    already on a boundary cell included): every ``every``-th after
    ``warmup_s``, until ``samples`` are kept or ``max_s`` sim seconds have passed.
    The planner plans with ``point.weights``' alpha and beta in this run's kinematics.
    Returns them and a record of the recording (sim time, requests seen)."""
    # Every target, also those on a boundary cell that the simulator lifts without asking by default.
    config = sim_config(robots, point.seed, point.rho, {**(sim or {}), "direct_lifts": False})
    planner = RecordingPlanner(point.gamma, warmup_s, every, samples, **plan_weights(point.weights, floor, config))
    simulation = Simulation(floor, config, planner)
    planner.sim = simulation
    t_s = 0.0
    while not planner.done and t_s < max_s:
        t_s = min(max_s, t_s + 60.0)
        simulation.run_until(t_s)
    info = {**asdict(point), "robots": robots, "sim_s": t_s, "requests_seen": planner.calls,
            "requests_kept": len(planner.requests)}
    return planner.requests, info


def _replan_one(request: DigoutRequest, grid: Sequence[float], alpha: float = 1.0, beta: float = 1.0) -> list[Counts]:
    from planner_node.search import plan_digout

    out = []
    for gamma in grid:
        plan = plan_digout(request, CostWeights(alpha=alpha, beta=beta, gamma=gamma))
        if plan.status not in (PlanStatus.OK, PlanStatus.BUDGET_EXHAUSTED):
            raise RuntimeError(f"the planner answered {plan.status.name} ({plan.reason}) to a recorded request")
        out.append((plan.n_dig, plan.n_slide, plan.n_lift, int(plan.status == PlanStatus.BUDGET_EXHAUSTED)))
    return out


def _replan_chunk(requests: Sequence[DigoutRequest], grid: tuple[float, ...], alpha: float = 1.0,
                  beta: float = 1.0) -> list[list[Counts]]:
    return [_replan_one(r, grid, alpha, beta) for r in requests]


def replan(requests: Sequence[DigoutRequest], grid: Sequence[float], jobs: int | None = None, *,
           alpha: float = 1.0, beta: float = 1.0) -> list[list[Counts]]:
    """Per request, per grid gamma: the counts of its plan (A* at ``alpha``,
    ``beta``, default budgets). In this process when ``jobs`` is None, else
    as Ray tasks (:func:`fc_harness.runner.map_tasks`, chunks of requests,
    ``jobs`` at a time); the result is the same."""
    if jobs is None:
        return _replan_chunk(requests, tuple(grid), alpha, beta)
    size = max(1, math.ceil(len(requests) / (8 * jobs)))
    chunks = [(requests[i:i + size], tuple(grid), alpha, beta) for i in range(0, len(requests), size)]
    return [counts for chunk in runner.map_tasks(_replan_chunk, chunks, jobs) for counts in chunk]


def curves(plans: Sequence[Sequence[Counts]], grid: Sequence[float]) -> dict[str, list[float]]:
    """Per grid gamma: share of plans with a dig, digs/slides/lifts per plan,
    share of plans the budget stopped."""
    n = len(plans)
    if n == 0:
        raise ValueError("no requests to measure")
    out: dict[str, list[float]] = {k: [] for k in ("share_with_dig", "digs_per_plan", "slides_per_plan",
                                                   "lifts_per_plan", "budget_exhausted_share")}
    for i in range(len(grid)):
        col = [p[i] for p in plans]
        out["share_with_dig"].append(sum(c[0] > 0 for c in col) / n)
        out["digs_per_plan"].append(sum(c[0] for c in col) / n)
        out["slides_per_plan"].append(sum(c[1] for c in col) / n)
        out["lifts_per_plan"].append(sum(c[2] for c in col) / n)
        out["budget_exhausted_share"].append(sum(c[3] for c in col) / n)
    return out


def switch_points(grid: Sequence[float], values: Sequence[float]) -> list[tuple[float, float]]:
    """``(gamma, part)`` for every grid gamma after which the curve falls, ``part``
    being the share of the whole switch (``values[0] - values[-1]``) that happens
    there. The switch lies in ``(grid[i], grid[i + 1]]``; it is at ``grid[i]``
    when that is the tie point (at a tie the planner keeps the dig plan), as for
    the integer gammas where plans tie at alpha = beta = 1; otherwise (seconds
    weights) the tie lies within that step. Nothing assumes a grid spacing.
    Raises ValueError when the curve does not fall over the grid."""
    if len(grid) != len(values) or len(grid) < 2:
        raise ValueError("need a curve of at least two grid points")
    drop = values[0] - values[-1]
    if not drop > 0:
        raise ValueError(f"no switch on the grid: the curve goes from {values[0]:.4g} to {values[-1]:.4g}")
    return [(float(grid[i]), (values[i] - values[i + 1]) / drop)
            for i in range(len(grid) - 1) if values[i] > values[i + 1]]


def _grid_step(grid: Sequence[float]) -> float:
    return min(b - a for a, b in zip(grid, grid[1:]))


def gamma_range(grid: Sequence[float], measured: dict[str, list[float]], amplitude: float = DITHER_AMPLITUDE,
                significant: float = SIGNIFICANT) -> dict[str, Any]:
    """The rule (module docstring): the significant switch points of the dig
    share and of digs per plan, from the first ``b_first`` to the last
    ``b_last``, plus the dither's half swing ``a W`` on either side:
    ``[b_first - a W, b_last + a W]``, ``W = (b_last - b_first) / (1 - 2 a)``,
    the lower bound clipped at the grid's start (then
    ``upper = b_last + a (upper - lower)``). Returns the range and how it was
    found, with the dither's peak-to-peak ``swing`` (``2 a W``) and the
    ``largest_gap`` between consecutive significant switch points: inside the
    range the swing spans every gap when ``swing >= largest_gap`` (in gamma's
    unit, whatever the weights and the grid's spacing)."""
    step = _grid_step(grid)
    points = {k: switch_points(grid, measured[k]) for k in RULE_CURVES}
    chosen = sorted({g for pts in points.values() for g, part in pts if part >= significant})
    if not chosen:
        raise ValueError(f"no switch point carries {significant:.0%} of the switch")
    b_first, b_last = chosen[0], chosen[-1]
    width = max(b_last - b_first, step) / (1.0 - 2.0 * amplitude)
    lower, upper = b_first - amplitude * width, b_last + amplitude * width
    if lower < grid[0]:
        lower = grid[0]
        upper = (b_last - amplitude * lower) / (1.0 - amplitude)
    upper = min(upper, grid[-1])
    largest_gap = max((b - a for a, b in zip(chosen, chosen[1:])), default=0.0)
    return {"lower": round(lower, 6), "upper": round(upper, 6), "switch_first": b_first, "switch_last": b_last,
            "significant_switch_points": chosen, "switch_points": {k: [list(p) for p in v] for k, v in points.items()},
            "swing": round(2.0 * amplitude * (upper - lower), 6), "largest_gap": round(largest_gap, 6)}


def switch_spectrum(plans: Sequence[Sequence[Counts]], grid: Sequence[float],
                    significant: float = SIGNIFICANT) -> dict[str, Any]:
    """Where over the grid the plans change. A request's plan *changes* at
    step ``i`` (``(grid[i], grid[i + 1]]``) when its ``(n_dig, n_slide,
    n_lift)`` at ``grid[i + 1]`` differs from that at ``grid[i]`` (whether the
    budget stopped the search does not count). Per step, ``gamma`` its lower
    end (as :func:`switch_points`: the tie point at count weights),
    ``changes`` how many requests change there, ``change_share`` their share
    of all changes on the grid, ``request_share`` their share of all
    requests. ``max_switch_share`` is the largest ``change_share``, at
    ``max_switch_gamma`` (the first such step; None when nothing changes);
    ``switch_points`` the steps with a change, ``significant_switch_points``
    those with ``change_share >= significant``."""
    n = len(plans)
    if n == 0:
        raise ValueError("no requests to measure")
    if any(len(p) != len(grid) for p in plans):
        raise ValueError("every request needs one plan per grid gamma")
    steps = len(grid) - 1
    changes = [0] * steps
    changing = 0
    for p in plans:
        moved = [p[i][:3] != p[i + 1][:3] for i in range(steps)]
        changing += any(moved)
        for i in range(steps):
            changes[i] += moved[i]
    total = sum(changes)
    change_share = [c / total if total else 0.0 for c in changes]
    top = max(range(steps), key=lambda i: (changes[i], -i)) if total else None
    return {
        "gamma": [float(g) for g in grid[:-1]], "gamma_next": [float(g) for g in grid[1:]], "changes": changes,
        "change_share": change_share, "request_share": [c / n for c in changes],
        "plan_changes": total, "requests": n, "requests_changing_share": changing / n,
        "switch_points": sum(c > 0 for c in changes),
        "significant": significant, "significant_switch_points": sum(s >= significant for s in change_share),
        "max_switch_share": change_share[top] if top is not None else 0.0,
        "max_switch_gamma": float(grid[top]) if top is not None else None,
        "max_switch_requests_share": changes[top] / n if top is not None else 0.0,
    }


def spectrum_line(doc: dict[str, Any]) -> str:
    """The one-line summary of a document's switch spectrum."""
    s, w = doc["spectrum"], doc["weights"]
    unit = " s" if w["name"] == "seconds" else ""
    where = f" at gamma {s['max_switch_gamma']:g}{unit}" if s["max_switch_gamma"] is not None else ""
    return (f"switch spectrum ({w['name']} weights, alpha {w['alpha']:.3g}, beta {w['beta']:.3g}): "
            f"{s['plan_changes']} plan changes of {s['requests']} requests at {s['switch_points']} switch points "
            f"({s['significant_switch_points']} with >= {100 * s['significant']:g} % of them); "
            f"max_switch_share {100 * s['max_switch_share']:.1f} %{where} "
            f"({100 * s['max_switch_requests_share']:.1f} % of requests change there)")


def dither_changes(plans: Sequence[Sequence[Counts]], grid: Sequence[float], lower: float, upper: float,
                   amplitude: float = DITHER_AMPLITUDE) -> list[tuple[float, float]]:
    """For the bounds and each grid gamma between them: the share of plans whose
    number of digs differs between the two extremes of the ESC dither round
    it (half swing ``amplitude * (upper - lower)``, clipped to the range as the
    projection does). The plan at a gamma between grid points is the plan at
    the next grid point up: exact when the switch points lie on the grid (at
    a tie the planner keeps the dig plan, so a switch at ``b`` shows from just
    above ``b``), within one grid step otherwise."""
    half = amplitude * (upper - lower)

    def at(gamma: float) -> int:  # the grid point whose plan holds at gamma
        return min(bisect.bisect_left(grid, gamma - 1e-9), len(grid) - 1)

    thetas = [lower, *(g for g in grid if lower + 1e-9 < g < upper - 1e-9), upper]
    out = []
    for theta in thetas:
        lo, hi = at(max(lower, theta - half)), at(min(upper, theta + half))
        out.append((float(theta), sum(p[lo][0] != p[hi][0] for p in plans) / len(plans)))
    return out


def rho_range(floor: Floor, robots: int | None = None) -> tuple[float, float]:
    """rho's range from the floor (module docstring): queue limit 2 up to the
    fleet (``robots``, default the map's) spread over all stations' queues."""
    robots = floor.default_robots if robots is None else robots
    lower = 2.0 / floor.nominal_queue
    upper = math.floor(robots / (len(floor.stations) * floor.nominal_queue) / RHO_STEP + 1e-9) * RHO_STEP
    upper = round(upper, 6)
    if not upper > lower:
        raise ValueError(f"{floor.source}: {robots} robots over {len(floor.stations)} stations give no rho "
                         f"range above {lower:g} (upper {upper:g})")
    return lower, upper


def parse_grid(text: str) -> list[float]:
    """``START:STOP:STEP`` (STOP included) or a comma-separated list, ascending."""
    if ":" in text:
        start, stop, step = (float(x) for x in text.split(":"))
        if not (step > 0 and stop > start):
            raise ValueError(f"grid {text!r}: need START < STOP and STEP > 0")
        n = int(math.floor((stop - start) / step + 1e-9))
        grid = [round(start + k * step, 9) for k in range(n + 1)]
    else:
        grid = [float(x) for x in text.split(",")]
    if len(grid) < 2 or any(b <= a for a, b in zip(grid, grid[1:])) or grid[0] < 0:
        raise ValueError(f"grid {text!r}: need at least two ascending gammas >= 0")
    return grid


def measure(floor: Floor, robots: int, points: Sequence[OperatingPoint], grid: Sequence[float], *,
            warmup_s: float = 600.0, every: int = 5, samples: int = 500, max_s: float = 8 * 3600.0,
            sim: dict | None = None, jobs: int | None = None, weights: str = "count") -> dict[str, Any]:
    """Record at every operating point, pool, replan over ``grid`` at
    ``weights``' alpha and beta (the points must record at the same
    ``weights``), apply the rule, take the switch spectrum.
    Returns the JSON document the command writes. With ``jobs``, each recording
    and each chunk of replanning is a Ray task (:func:`replan`; ``wall_s.record``
    then includes Ray's start), else all runs here."""
    if any(p.weights != weights for p in points):
        raise ValueError(f"the operating points must record at the weights replanned with ({weights})")
    alpha_beta = plan_weights(weights, floor, sim_config(robots, 1, 2.0, sim or {}))
    t0 = time.monotonic()
    at = partial(record, warmup_s=warmup_s, every=every, samples=samples, max_s=max_s, sim=sim)
    work = [(floor, robots, point) for point in points]
    done = [at(*w) for w in work] if jobs is None else runner.map_tasks(at, work, jobs)
    requests, recorded = [r for kept, _ in done for r in kept], [info for _, info in done]
    t_record = time.monotonic() - t0
    plans = replan(requests, grid, jobs, **alpha_beta)
    measured = curves(plans, grid)
    spectrum = switch_spectrum(plans, grid)
    rule = gamma_range(grid, measured)
    lower, upper = rule["lower"], rule["upper"]
    changes = dither_changes(plans, grid, lower, upper)
    interior = [c for _, c in changes[1:-1]]
    rho = rho_range(floor, robots)
    return {
        "map": floor.name, "source": floor.source, "robots": robots, "weights": {"name": weights, **alpha_beta},
        "warmup_s": warmup_s, "every": every, "samples_per_point": samples, "sim": sim or {},
        "points": recorded, "requests": len(requests), "grid": list(grid), "curves": measured,
        "rule": {"significant": SIGNIFICANT, "amplitude": DITHER_AMPLITUDE, "curves": list(RULE_CURVES), **rule},
        "dither": {"amplitude": DITHER_AMPLITUDE, "half_swing": DITHER_AMPLITUDE * (upper - lower),
                   "changed_share": changes, "min_changed_share_inside": min(interior) if interior else 0.0},
        "rho_rule": {"nominal_queue": floor.nominal_queue, "stations": len(floor.stations), "robots": robots,
                     "queue_limits": [round(rho[0] * floor.nominal_queue), round(rho[1] * floor.nominal_queue)],
                     "queue_limit_steps_per_dither_swing":
                         2 * DITHER_AMPLITUDE * (rho[1] - rho[0]) * floor.nominal_queue},
        "spectrum": spectrum,
        "tuning": {"gamma": [lower, upper], "rho": list(rho)},
        "wall_s": {"record": t_record, "total": time.monotonic() - t0},
    }


def plot(doc: dict[str, Any], path: Path) -> None:
    """The curves against gamma, the chosen range shaded, and the switch
    spectrum as bars (one per grid step with a plan change)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid, c, w = doc["grid"], doc["curves"], doc["weights"]
    lower, upper = doc["tuning"]["gamma"]
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(15, 3.8))
    a1.plot(grid, [100 * v for v in c["share_with_dig"]], "o-", ms=3, label="plans with a dig")
    a1.plot(grid, [100 * v for v in c["budget_exhausted_share"]], ":", color="0.5", label="budget-stopped plans")
    a1.set_ylabel("% of plans")
    a2.plot(grid, c["digs_per_plan"], "o-", ms=3, label="digs / plan")
    a2.plot(grid, c["slides_per_plan"], "s-", ms=3, label="slides / plan")
    a2.plot(grid, c["lifts_per_plan"], "^-", ms=3, label="lifts / plan")
    a2.set_ylabel("actions per plan")
    spectrum = doc["spectrum"]
    bars = [(g, h - g, v) for g, h, v in zip(spectrum["gamma"], spectrum["gamma_next"], spectrum["change_share"]) if v]
    least = (grid[-1] - grid[0]) / 150.0  # a fine grid's steps would draw thinner than a pixel
    a3.bar([g for g, _, _ in bars], [100 * v for _, _, v in bars], width=[max(w, least) for _, w, _ in bars],
           align="edge", color="tab:purple", label="plan changes in (gamma, next grid gamma]")
    a3.set_ylabel("% of plan changes")
    a3.set_xlim(a1.get_xlim())
    if spectrum["plan_changes"]:  # the same bars against the requests: changes / requests
        scale = spectrum["plan_changes"] / spectrum["requests"]
        right = a3.secondary_yaxis("right", functions=(lambda v: v * scale, lambda v: v / scale))
        right.set_ylabel("% of requests")
    if spectrum["max_switch_gamma"] is not None:
        a3.set_title(f"max_switch_share {100 * spectrum['max_switch_share']:.1f} % at gamma "
                     f"{spectrum['max_switch_gamma']:g}; {spectrum['switch_points']} switch points", fontsize=9)
    unit = (f"s; alpha {w['alpha']:.3g} s, beta {w['beta']:.3g} s" if w["name"] == "seconds"
            else f"alpha = {w['alpha']:g}, beta = {w['beta']:g}")
    points = ", ".join(f"rho {p['rho']:g}" for p in doc["points"])
    for ax in (a1, a2, a3):
        ax.axvspan(lower, upper, color="tab:green", alpha=0.15, label=f"range [{lower:g}, {upper:g}]")
        for i, b in enumerate(doc["rule"]["significant_switch_points"]):
            ax.axvline(b, color="tab:green", linewidth=0.8, linestyle="--",
                       label="switch points >= 5 % of the switch" if i == 0 else None)
        ax.set_xlabel(f"gamma (dig cost; {unit})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    a1.set_title(f"{doc['map']}, {doc['robots']} robots, {points}: {doc['requests']} requests", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fc_harness.tuning_ranges", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--map", default="MAP1", help="MAP1, MAP2, MAP1_N1 or a map YAML path")
    ap.add_argument("--robots", type=int, default=None, help="fleet (default: the map's)")
    ap.add_argument("--rho", default="2", help="operating points' rho, comma-separated (pooled)")
    ap.add_argument("--weights", choices=WEIGHTS, default=WEIGHTS[0],
                    help=WEIGHTS_HELP + "; recording and replanning use them")
    ap.add_argument("--record-gamma", type=float, default=None,
                    help=f"the planner's gamma while recording (default: {RECORD_GAMMA_ACTIONS:g} x the mean of "
                         "alpha and beta: 2 at count weights, 9.88 s at seconds)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--warmup-min", type=float, default=10.0, help="sim minutes before recording starts")
    ap.add_argument("--every", type=int, default=5, help="keep every k-th request")
    ap.add_argument("--samples", type=int, default=500, help="requests kept per operating point")
    ap.add_argument("--max-hours", type=float, default=8.0, help="sim hours at most per operating point")
    ap.add_argument("--grid", default=None,
                    help="gammas: START:STOP:STEP or a list (default: "
                         + ", ".join(f"{g} at {w} weights" for w, g in DEFAULT_GRID.items()) + ")")
    ap.add_argument("--sim", action="append", default=[], metavar="KEY=VALUE",
                    help="SimConfig field for the recording runs (repeatable), e.g. --sim window_s=30")
    runner.add_arguments(ap, jobs=2)
    ap.add_argument("--out", type=Path, default=Path("docs/ranges"))
    a = ap.parse_args(argv)
    runner.use_arguments(ap, a)
    try:
        floor = load_floor(a.map)
        sim = parse_sim_overrides(a.sim, floor)
        grid = parse_grid(DEFAULT_GRID[a.weights] if a.grid is None else a.grid)
        rhos = [float(x) for x in a.rho.split(",")]
        if a.every < 1 or a.samples < 1 or a.max_hours <= 0 or a.warmup_min < 0:
            raise ValueError("--every and --samples must be >= 1, --max-hours > 0, --warmup-min >= 0")
        if a.record_gamma is not None and not (math.isfinite(a.record_gamma) and a.record_gamma >= 0):
            raise ValueError(f"--record-gamma must be finite and >= 0, got {a.record_gamma:g}")
    except (FloorError, ValueError) as err:
        ap.error(str(err))
    robots = floor.default_robots if a.robots is None else a.robots
    if a.record_gamma is None:
        w = plan_weights(a.weights, floor, sim_config(robots, a.seed, rhos[0], sim))
        a.record_gamma = round(RECORD_GAMMA_ACTIONS * (w["alpha"] + w["beta"]) / 2.0, 6)
    points = [OperatingPoint(rho=r, gamma=a.record_gamma, seed=a.seed, weights=a.weights) for r in rhos]
    try:
        doc = measure(floor, robots, points, grid, warmup_s=a.warmup_min * 60.0, every=a.every, samples=a.samples,
                      max_s=a.max_hours * 3600.0, sim=sim, jobs=a.jobs, weights=a.weights)
    except ValueError as err:
        print(f"tuning_ranges: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("tuning_ranges: interrupted; nothing written", file=sys.stderr)
        return 130
    doc["command"] = "python -m fc_harness.tuning_ranges " + shlex.join(argv if argv is not None else sys.argv[1:])
    a.out.mkdir(parents=True, exist_ok=True)
    stem = Path(a.map).stem if a.map.endswith((".yaml", ".yml")) else a.map
    stem += "" if a.weights == "count" else f"_{a.weights}"  # beside the count ranges, not over them
    json_path, png_path = a.out / f"{stem}_ranges.json", a.out / f"{stem}_ranges.png"
    json_path.write_text(json.dumps(doc, indent=1) + "\n")
    plot(doc, png_path)
    for p in doc["points"]:
        if p["requests_kept"] < a.samples:
            print(f"warning: rho {p['rho']:g}: only {p['requests_kept']} requests in {p['sim_s'] / 3600:g} sim h",
                  file=sys.stderr)
    t = doc["tuning"]
    print(f"{doc['map']}: {doc['requests']} requests; share with a dig {100 * doc['curves']['share_with_dig'][0]:.1f}% "
          f"at gamma {grid[0]:g}, {100 * doc['curves']['share_with_dig'][-1]:.1f}% at {grid[-1]:g}; "
          f"inside the range the dither changes the digs of >= {100 * doc['dither']['min_changed_share_inside']:.1f}% "
          f"of plans; "
          f"{doc['wall_s']['total']:.0f} s")
    print(spectrum_line(doc))
    note = "  # gamma in seconds: for runs with weights seconds" if a.weights == "seconds" else ""
    print(f"tuning: {{gamma: [{t['gamma'][0]:g}, {t['gamma'][1]:g}], rho: [{t['rho'][0]:g}, {t['rho'][1]:g}]}}{note}")
    print("wrote", json_path, png_path)
    return 0

if __name__ == "__main__":
    sys.exit(main())
