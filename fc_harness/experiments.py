"""The paper's experiments (RQ1-RQ4 and its tables), run in process.

    python -m fc_harness.experiments rq1      --out runs/rq1        # PSD of throughput under gamma dither
    python -m fc_harness.experiments rq2      --out runs/rq2        # cross-correlation lag
    python -m fc_harness.experiments rq3      --out runs/rq3        # fixed vs ESC from rho0 = 1, 2, 3
    python -m fc_harness.experiments gamma    --out runs/gamma      # MAP2 table vs initial dig cost
    python -m fc_harness.experiments transfer --out runs/transfer   # transfer regret
    python -m fc_harness.experiments rq4      --out runs/rq4        # 50% station logout
    python -m fc_harness.experiments optimum  --out runs/optimum    # fixed-gamma curves: is there an optimum?
    python -m fc_harness.experiments tuners   --out runs/tuners     # every tuner on every scenario (comparison.py)

Each run is the in-process mode (:mod:`fc_harness.inprocess`: the same cores
as the graph, in lockstep, results identical to ``fc-run``), run as a Ray
task (:mod:`fc_harness.runner`: a local Ray with ``--jobs`` CPUs, or the
cluster at ``--address``). Every run's summary is saved as
``<out>/runs/<name>.json`` as soon as it ends; a run whose file exists is
not run again, so an interrupted experiment resumes; a failed run is
reported with its seed and does not stop the others.
Each experiment writes ``results.json``, ``results.md`` (the table) and PNG
plots. ``--hours``, ``--seeds``, ``--robots`` and ``--jobs`` scale it; the
defaults are the paper's protocol (8 h, 5 seeds), which takes hours here.
Comparisons use throughput after warm-up, or over the last 2 h (RQ3), as the
paper does; improvement is ``100 (ESC / fixed - 1)`` per seed, paired.

Tuning ranges are each map's (its ``tuning:`` section, docs/esc.md "Tuning
ranges"). Initial dig costs are normalised on the map's gamma range, as in
the paper: the default is 0.4 of it (8 on the old global [0, 20]); the
gamma table's levels 0.4-0.9 and the transfer grid's 0.2-0.8 likewise.
``--sim KEY=VALUE`` (repeatable) sets any other ``SimConfig`` field in every
run, ``--esc KEY=VALUE`` any ``EscSettings`` field (the law's settings) in
every ESC run, e.g. ``rq3 --robots 300 --esc adaptive_dither=true``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from fc_harness import comparison, runner
from fc_harness.inprocess import RunSpec, parse_esc_overrides, parse_sim_overrides
from fc_harness.study import (
    applied_mean,
    check_rq4_hours,
    floor_of,
    gain_pct,
    gamma_at,
    map_gamma_range,
    map_range,
    md_table,
    mean_ci,
    pyplot,
    rate,
    run_all,
    save_results,
)
from fc_harness.summary import write_summary
from fc_sim_node.floor import FloorError


# --- experiments -------------------------------------------------------------
def exp_rq1_rq2(a: argparse.Namespace, out: Path, which: str) -> None:
    """One ESC run dithering gamma alone (omega = 0.002 rad/s), then the PSD and the xcorr."""
    from esc_tuner_node import analysis

    spec = RunSpec(map=a.map or "MAP1", robots=a.robots[0] if a.robots else 300, hours=a.hours, seed=a.seed0,
                   tuned=(a.param,), gamma0=a.gamma0, rho0=a.rho0, sim=a.sim, esc=a.esc)
    summary = run_all({f"{which}_esc_{a.param}": spec}, out, 1)[f"{which}_esc_{a.param}"]
    write_summary(summary, out / "summary.json")
    code = analysis.main([which, str(out), "--param", a.param, "--out", str(out / f"{which}.png")])
    if code:
        raise SystemExit(code)


def exp_rq3(a: argparse.Namespace, out: Path) -> None:
    robots = a.robots or [200, 300, 400, 500, 600]
    specs = {}
    for n in robots:
        for rho0 in (1.0, 2.0, 3.0):
            for seed in range(a.seed0, a.seed0 + a.seeds):
                base = RunSpec(map=a.map or "MAP1", robots=n, hours=a.hours, seed=seed, rho0=rho0, sim=a.sim, esc=a.esc)
                specs[f"rq3_r{n}_rho{rho0:g}_s{seed}_esc"] = base
                # A fixed run is the same whatever the law's settings: its spec leaves --esc out,
                # so the fixed runs of an rq3 study can be copied into one with --esc and reused.
                specs[f"rq3_r{n}_rho{rho0:g}_s{seed}_fixed"] = replace(base, policy="fixed", esc={})
    res = run_all(specs, out, a.jobs)
    t_from = a.hours * 3600.0 - 7200.0
    rows, data = [], []
    for n in robots:
        for rho0 in (1.0, 2.0, 3.0):
            gains, rhos, fixed_rates, esc_rates = [], [], [], []
            for seed in range(a.seed0, a.seed0 + a.seeds):
                f = res[f"rq3_r{n}_rho{rho0:g}_s{seed}_fixed"]
                e = res[f"rq3_r{n}_rho{rho0:g}_s{seed}_esc"]
                fixed_rates.append(rate(f, t_from))
                esc_rates.append(rate(e, t_from))
                gains.append(gain_pct(esc_rates[-1], fixed_rates[-1]))
                rhos.append(applied_mean(e, "rho", t_from))
            m, lo, hi = mean_ci(gains)
            rows.append([n, rho0, float(np.mean(fixed_rates)), float(np.mean(esc_rates)), m, lo, hi,
                         float(np.mean(rhos))])
            data.append({"robots": n, "rho0": rho0, "gain_pct": gains, "rho_last2h": rhos,
                         "fixed": fixed_rates, "esc": esc_rates})
    table = md_table(["robots", "rho0", "fixed /h (last 2 h)", "ESC /h (last 2 h)", "gain %", "CI lo", "CI hi",
                      "ESC rho (last 2 h)"], rows)
    save_results(out, {"rows": data}, table, "RQ3: fixed vs ESC, last 2 h")
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for rho0 in (1.0, 2.0, 3.0):
        sel = [r for r in rows if r[1] == rho0]
        ax1.plot([r[0] for r in sel], [r[4] for r in sel], "o-", label=f"rho0={rho0:g}")
        ax2.plot([r[0] for r in sel], [r[7] for r in sel], "o-", label=f"rho0={rho0:g}")
    ax1.axhline(0, color="0.5", linewidth=0.8)
    ax1.set(xlabel="robots", ylabel="ESC gain over fixed (%)", title="Throughput, last 2 h")
    ax2.set(xlabel="robots", ylabel="rho", title="ESC rho, mean of last 2 h")
    for ax in (ax1, ax2):
        ax.legend()
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "rq3.png", dpi=110)


def exp_gamma(a: argparse.Namespace, out: Path) -> None:
    """The paper's Table I: MAP2, fixed vs ESC with both parameters adapted
    (rho0 = 3, the paper's MAP2 operating point), as a function of the
    initial normalised dig cost; gains over the last 2 h (the paper's RQ3
    measure) and over the run after warm-up, paired by seed, with 95 %
    intervals. Beside it the gamma-only ablation (ESC tuning gamma alone, rho
    held at rho0), so the share of the gain that comes from gamma shows.
    Throughput is normalised by the fixed policy at the first level."""
    map_name = a.map or "MAP2"
    levels = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9)  # normalised on the map's gamma range
    robots = a.robots[0] if a.robots else 1600
    seeds = range(a.seed0, a.seed0 + a.seeds)
    specs = {}
    for g in levels:
        for seed in seeds:
            base = RunSpec(map=map_name, robots=robots, hours=a.hours, seed=seed, gamma0=gamma_at(map_name, g),
                           rho0=3.0, tuned=("gamma", "rho"), sim=a.sim, esc=a.esc)
            for policy in ("fixed", "esc"):
                specs[f"table1_g{g:g}_s{seed}_{policy}"] = replace(base, policy=policy)
            specs[f"table1_g{g:g}_s{seed}_escgamma"] = replace(base, tuned=("gamma",))
    res = run_all(specs, out, a.jobs)
    last2h, warm = max(600.0, a.hours * 3600.0 - 7200.0), 600.0
    ref = np.mean([rate(res[f"table1_g{levels[0]:g}_s{s}_fixed"], last2h) for s in seeds])
    rows, data = [], []
    for g in levels:
        def pair(t_from: float, g=g) -> tuple[list[float], list[float]]:
            return ([rate(res[f"table1_g{g:g}_s{s}_fixed"], t_from) for s in seeds],
                    [rate(res[f"table1_g{g:g}_s{s}_esc"], t_from) for s in seeds])
        f2, e2 = pair(last2h)
        fw, ew = pair(warm)
        o2 = [rate(res[f"table1_g{g:g}_s{s}_escgamma"], last2h) for s in seeds]
        g2 = mean_ci([gain_pct(x, y) for x, y in zip(e2, f2)])
        gw = mean_ci([gain_pct(x, y) for x, y in zip(ew, fw)])
        go = mean_ci([gain_pct(x, y) for x, y in zip(o2, f2)])
        gam = [applied_mean(res[f"table1_g{g:g}_s{s}_esc"], "gamma", last2h) for s in seeds]
        rho = [applied_mean(res[f"table1_g{g:g}_s{s}_esc"], "rho", last2h) for s in seeds]
        gam_only = [applied_mean(res[f"table1_g{g:g}_s{s}_escgamma"], "gamma", last2h) for s in seeds]
        rows.append([g, gamma_at(map_name, g), float(np.mean(f2) / ref), float(np.mean(e2) / ref), *g2, *gw,
                     float(np.mean(gam)), float(np.mean(rho)), *go, float(np.mean(gam_only))])
        data.append({"level": g, "gamma0": gamma_at(map_name, g), "fixed_last2h": f2, "esc_last2h": e2,
                     "fixed_after_warmup": fw, "esc_after_warmup": ew, "gain_last2h": g2, "gain_after_warmup": gw,
                     "esc_gamma_last2h": gam, "esc_rho_last2h": rho, "esc_gamma_only_last2h": o2,
                     "gain_gamma_only_last2h": go, "esc_gamma_only_gamma_last2h": gam_only})
    table = md_table(["initial dig cost (normalised)", "gamma0", "fixed (last 2 h)", "ESC (last 2 h)",
                      "gain % last 2 h", "CI lo", "CI hi", "gain % after warm-up", "CI lo", "CI hi",
                      "ESC gamma (last 2 h)", "ESC rho (last 2 h)", "gamma-only gain % last 2 h", "CI lo",
                      "CI hi", "gamma-only ESC gamma (last 2 h)"], rows)
    lo, hi = map_gamma_range(map_name)
    table += (f"\nDig cost = {lo:g} + level x {hi - lo:g} (the map's gamma range [{lo:g}, {hi:g}]); ESC adapts "
              f"both parameters, the gamma-only ablation gamma alone (rho held at 3); {len(seeds)} paired seeds; "
              f"normalised by the fixed policy at {levels[0]:g} ({ref:.0f}/h over the last 2 h).\n")
    save_results(out, {"rows": data, "reference_rate_per_hour": float(ref), "gamma_range": [lo, hi]}, table,
          f"Dig-cost table: {map_name}, {robots} robots")


def exp_optimum(a: argparse.Namespace, out: Path) -> None:
    """Is there something to tune on-line? Fixed-gamma throughput across the
    map's gamma range and beyond it on MAP2 at several rho, fleet sizes and
    after a 50 % logout: where the best gamma is, whether it is interior
    (better than both ends of the sweep, paired seeds, 95 %), the best gamma
    inside the tuning range, and whether they move with conditions."""
    from fc_sim_node.simulation import ScenarioEvent

    map_name = a.map or "MAP2"
    lo, hi = map_gamma_range(map_name)
    # 7 points across the tuning range, and two beyond it (the planner's
    # plans still change up to about 2x its upper end, docs/ranges/).
    in_range = [lo + k * (hi - lo) / 6 for k in range(6)] + [hi]
    levels = in_range + [1.5 * hi, 2.0 * hi]
    n0 = a.robots[0] if a.robots else 1600
    logout_s = 2700.0
    conditions: dict[str, dict] = {
        "rho 2": dict(rho0=2.0), "rho 3": dict(rho0=3.0), "rho 4": dict(rho0=4.0),
        f"{round(n0 * 0.75)} robots, rho 3": dict(rho0=3.0, robots=round(n0 * 0.75)),
        f"{round(n0 * 1.25)} robots, rho 3": dict(rho0=3.0, robots=round(n0 * 1.25)),
        "after a 50 % logout, rho 3": dict(rho0=3.0, events=[ScenarioEvent("logout", 0.5, logout_s)]),
    }
    seeds = range(a.seed0, a.seed0 + a.seeds)
    rho_lo, rho_hi = map_range(map_name, "rho")
    specs = {}
    for c, over in enumerate(conditions.values()):
        # Fixed policy: gamma is not tuned, so levels beyond its range are
        # allowed; the passive tuner records rho, its range widened to a
        # condition's rho beyond the map's (rho 4 on MAP2's [0.5, 3.9]).
        rho0 = over["rho0"]
        widen: dict[str, Any] = {} if rho_lo <= rho0 <= rho_hi else \
            {"ranges": {"rho": [min(rho_lo, rho0), max(rho_hi, rho0)]}}
        for g in levels:
            for s in seeds:
                spec = RunSpec(map=map_name, robots=n0, hours=a.hours, seed=s, gamma0=g, policy="fixed",
                               tuned=("rho",), sim=a.sim, esc=a.esc)
                specs[f"opt_c{c}_g{g:g}_s{s}"] = replace(spec, **over, **widen)
    res = run_all(specs, out, a.jobs)
    rows: list[list[Any]] = []
    data: list[dict[str, Any]] = []
    for c, label in enumerate(conditions):
        t_from = logout_s + 1800.0 if "logout" in label else 600.0
        per = {g: [rate(res[f"opt_c{c}_g{g:g}_s{s}"], t_from) for s in seeds] for g in levels}
        means = {g: float(np.mean(v)) for g, v in per.items()}
        best = max(levels, key=lambda g: means[g])
        ends = [mean_ci([gain_pct(b, e) for b, e in zip(per[best], per[end])]) for end in (levels[0], levels[-1])]
        interior = best not in (levels[0], levels[-1]) and all(ci_lo > 0 for _, ci_lo, _ in ends)
        best_in = max(in_range, key=lambda g: means[g])
        rows.append([label, best, means[best], ends[0][0], ends[1][0], "yes" if interior else "no", best_in,
                     gain_pct(means[best_in], means[hi])])
        data.append({"condition": label, "gammas": levels, "rates": {f"{g:g}": v for g, v in per.items()},
                     "best_gamma": best, "gain_over_low_end_pct": ends[0], "gain_over_high_end_pct": ends[1],
                     "interior": interior, "best_in_range": best_in})
    table = md_table(["condition", "best gamma", "throughput /h", f"best vs gamma {levels[0]:g} %",
                      f"best vs gamma {levels[-1]:g} %", "interior optimum (95 %)", "best in range",
                      f"best in range vs its top {hi:g} %"], rows)
    table += (f"\nFixed gamma at 7 points of {map_name}'s range [{lo:g}, {hi:g}] and at {levels[-2]:g}, "
              f"{levels[-1]:g}; {a.hours:g} h, {len(seeds)} seeds; throughput after warm-up (after the logout "
              f"+ 30 min for the logout case). Interior: the best gamma beats both ends, paired seeds, 95 %.\n")
    save_results(out, {"rows": data, "gamma_range": [lo, hi]}, table, f"Fixed-gamma throughput on {map_name}")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for d in data:
        vals = [d["rates"][f"{g:g}"] for g in levels]
        m = np.array([np.mean(v) for v in vals])
        e = np.array([np.std(v, ddof=1) / math.sqrt(len(v)) if len(v) > 1 else 0.0 for v in vals])
        ax.errorbar(levels, 100.0 * (m / m[0] - 1.0), yerr=100.0 * e / m[0], marker="o", capsize=3,
                    label=d["condition"])
    ax.axhline(0, color="0.5", linewidth=0.8)
    ax.axvspan(lo, hi, color="tab:green", alpha=0.08, label="tuning range")
    ax.set(xlabel="gamma (dig cost, fixed)", ylabel=f"throughput vs gamma {levels[0]:g} (%)",
           title=f"{map_name}: throughput across the gamma range (mean ± s.e., {len(seeds)} seeds)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "optimum.png", dpi=110)
    plt.close(fig)


def exp_transfer(a: argparse.Namespace, out: Path) -> None:
    """Fixed parameters tuned on MAP1/300 (best of a rho x gamma grid) vs ESC elsewhere.

    The grid's gammas are 0.2, 0.4, 0.6, 0.8 of MAP1's gamma range (4, 8, 12,
    16 on the old [0, 20]). The best raw values are transferred; a gamma
    outside a test map's range is clipped into it (said in the table)."""
    seeds = range(a.seed0, a.seed0 + a.seeds)
    grid = [(rho, g) for rho in (1.0, 2.0, 3.0, 4.0) for g in (0.2, 0.4, 0.6, 0.8)]
    train = {f"train_rho{r:g}_gn{g:g}_s{s}": RunSpec(robots=300, hours=a.hours, seed=s, rho0=r,
                                                     gamma0=gamma_at("MAP1", g), policy="fixed", sim=a.sim, esc=a.esc)
             for r, g in grid for s in seeds}
    res = run_all(train, out, a.jobs)
    score = {(r, g): np.mean([rate(res[f"train_rho{r:g}_gn{g:g}_s{s}"], 600.0) for s in seeds]) for r, g in grid}
    best_rho, best_level = max(score, key=lambda k: score[k])
    best_gamma = gamma_at("MAP1", best_level)
    print(f"tuned on MAP1/300: rho={best_rho:g}, gamma={best_gamma:g}", flush=True)
    scenarios = {
        "Same map, diff. num. robots": [("MAP1", 200), ("MAP1", 400)],
        "Diff. map, same num. robots": [("MAP1_N1", 300)],
        "Diff. map, diff. num. robots": [("MAP1_N1", 200), ("MAP1_N1", 400)],
    }
    test, clipped = {}, []
    for cases in scenarios.values():
        for m, n in cases:
            lo, hi = map_gamma_range(m)
            gamma0 = min(hi, max(lo, best_gamma))
            if gamma0 != best_gamma and m not in clipped:
                clipped.append(m)
                print(f"{m}: gamma {best_gamma:g} outside its range [{lo:g}, {hi:g}]: clipped to {gamma0:g}",
                      flush=True)
            for s in seeds:
                base = RunSpec(map=m, robots=n, hours=a.hours, seed=s + 100, rho0=best_rho, gamma0=gamma0,
                               sim=a.sim, esc=a.esc)
                for policy in ("fixed", "esc"):
                    test[f"test_{m}_r{n}_s{s + 100}_{policy}"] = replace(base, policy=policy)
    res = run_all(test, out, a.jobs)
    rows, all_gains = [], []
    for label, cases in scenarios.items():
        gains = [gain_pct(rate(res[f"test_{m}_r{n}_s{s + 100}_esc"], 600.0),
                          rate(res[f"test_{m}_r{n}_s{s + 100}_fixed"], 600.0)) for m, n in cases for s in seeds]
        all_gains += gains
        m_, lo, hi = mean_ci(gains)
        rows.append([label, m_, lo, hi, len(gains)])
    m_, lo, hi = mean_ci(all_gains)
    rows.append(["All", m_, lo, hi, len(all_gains)])
    table = md_table(["transfer scenario", "mean gain %", "CI lo", "CI hi", "seeds"], rows)
    table += f"\nFixed policy: rho={best_rho:g}, gamma={best_gamma:g} ({best_level:g} of MAP1's gamma range; " \
             f"best on MAP1/300). Worst seed {min(all_gains):+.1f}%, best {max(all_gains):+.1f}%.\n"
    if clipped:
        table += f"gamma clipped into the range of {', '.join(clipped)}.\n"
    save_results(out, {"rows": rows, "gains": all_gains, "fixed": [best_rho, best_gamma]}, table, "Transfer regret")


def exp_rq4(a: argparse.Namespace, out: Path) -> None:
    from fc_sim_node.simulation import rq4_events

    robots = a.robots[0] if a.robots else 1600
    specs = {}
    for seed in range(a.seed0, a.seed0 + a.seeds):
        base = RunSpec(map=a.map or "MAP2", robots=robots, hours=a.hours, seed=seed, rho0=3.0,
                       events=rq4_events(0.5), sim=a.sim, esc=a.esc)
        for policy in ("fixed", "esc"):
            specs[f"rq4_s{seed}_{policy}"] = replace(base, policy=policy)
    res = run_all(specs, out, a.jobs)
    rows, per_seed = [], []
    for seed in range(a.seed0, a.seed0 + a.seeds):
        f, e = res[f"rq4_s{seed}_fixed"], res[f"rq4_s{seed}_esc"]
        t_out = f["sim"].get("event_times_s", [math.nan])[0]
        d = {"seed": seed, "logout_s": t_out,
             "pre": gain_pct(rate(e, 600.0, t_out), rate(f, 600.0, t_out)),
             "post": gain_pct(rate(e, t_out), rate(f, t_out)),
             "full": gain_pct(rate(e, 600.0), rate(f, 600.0)),
             "rho_pre": applied_mean(e, "rho", 600.0, t_out), "rho_post": applied_mean(e, "rho", t_out + 3600.0)}
        per_seed.append(d)
        rows.append([seed, t_out / 60.0, d["pre"], d["post"], d["full"], d["rho_pre"], d["rho_post"]])
    mean = [float(np.mean([d[k] for d in per_seed])) for k in ("pre", "post", "full", "rho_pre", "rho_post")]
    rows.append(["Mean", math.nan, *mean])
    table = md_table(["seed", "logout (min)", "Δ% pre", "Δ% post", "Δ% full", "ρ pre", "ρ post"], rows)
    save_results(out, {"per_seed": per_seed, "mean": mean}, table, f"RQ4: 50% station logout, {a.map or 'MAP2'}")
    plt = pyplot()
    s = a.seed0
    fig, axes = plt.subplots(2, 2, figsize=(11, 5), sharex=True, sharey="row")
    for col, policy in enumerate(("fixed", "esc")):
        summ = res[f"rq4_s{s}_{policy}"]
        t = np.array([w["t_end"] for w in summ["windows"]]) / 3600.0
        y = np.convolve([w["rate_per_hour"] for w in summ["windows"]], np.ones(30) / 30, mode="valid")
        axes[0, col].plot(t[29:], y)
        axes[0, col].set_title(f"{policy} policy (seed {s})")
        axes[1, col].step([u["t"] / 3600.0 for u in summ["esc_updates"]],
                          [u["parameters"]["rho"]["applied_raw"] for u in summ["esc_updates"]], where="post")
        for ax in axes[:, col]:
            ax.axvline(per_seed[0]["logout_s"] / 3600.0, color="tab:red", linestyle=":")
            ax.grid(alpha=0.3)
        axes[1, col].set_xlabel("sim time (h)")
    axes[0, 0].set_ylabel("throughput /h (30-min mean)")
    axes[1, 0].set_ylabel("rho")
    fig.tight_layout()
    fig.savefig(out / "rq4.png", dpi=110)


def main(argv=None) -> int:

    ap = argparse.ArgumentParser(prog="fc-experiments", description=__doc__.split("\n\n")[0],
                                 epilog="tuners at its defaults is 696 runs of 8 h plus the oracles' "
                                        "refinement, 10 core-hours or more (docs/tuners.md gives smaller sets)")
    ap.add_argument("experiment", choices=("rq1", "rq2", "rq3", "gamma", "transfer", "rq4", "optimum", "tuners"))
    ap.add_argument("--out", type=Path, required=True, help="directory of the runs and results (resumed if present)")
    ap.add_argument("--hours", type=float, default=8.0, help="sim hours per run (default %(default)s)")
    ap.add_argument("--seeds", type=int, default=5, help="seeds per case (default %(default)s)")
    ap.add_argument("--seed0", type=int, default=1, help="first seed (default %(default)s)")
    ap.add_argument("--robots", type=lambda s: [int(x) for x in s.split(",")], default=None,
                    help="fleet sizes, comma-separated (default: the experiment's)")
    ap.add_argument("--map", default=None, help="override the experiment's map")
    ap.add_argument("--param", default="gamma", help="rq1/rq2: the dithered parameter (default %(default)s)")
    ap.add_argument("--rho0", type=float, default=2.0, help="rq1/rq2: initial rho (default %(default)s)")
    ap.add_argument("--gamma0", type=float, default=None,
                    help="rq1/rq2: initial gamma, inside the map's range (default: 0.4 of the map's gamma range)")
    comparison.add_arguments(ap)
    runner.add_arguments(ap, jobs=2)
    ap.add_argument("--sim", action="append", default=[], metavar="KEY=VALUE",
                    help="SimConfig field for every run, JSON value (repeatable), e.g. --sim unladen_in_lanes=false")
    ap.add_argument("--esc", action="append", default=[], metavar="KEY=VALUE",
                    help="EscSettings field for every run, JSON value (repeatable), e.g. --esc adaptive_dither=true")
    a = ap.parse_args(argv)
    if a.hours <= 0 or a.seeds < 1:
        ap.error("--hours must be > 0 and --seeds >= 1")
    runner.use_arguments(ap, a)
    try:
        if a.experiment == "rq4":
            check_rq4_hours(a.hours)
        if a.experiment == "tuners":
            comparison.check(a)
        a.sim = parse_sim_overrides(a.sim, floor_of(a.map or "MAP1"))
        a.esc = parse_esc_overrides(a.esc)
    except (FloorError, ValueError) as err:
        ap.error(str(err))
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "experiment.json").write_text(json.dumps({k: str(v) for k, v in vars(a).items()}, indent=1) + "\n")
    if a.experiment in ("rq1", "rq2"):
        exp_rq1_rq2(a, a.out, a.experiment)
    else:
        {"rq3": exp_rq3, "gamma": exp_gamma, "transfer": exp_transfer, "rq4": exp_rq4,
         "optimum": exp_optimum, "tuners": comparison.exp_tuners}[a.experiment](a, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
