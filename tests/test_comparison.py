"""fc_harness.comparison: the measures on synthetic summaries, and one tiny run of ``experiments tuners``
(a local Ray with 2 CPUs, started by the runner, as in test_runner)."""

import json
import math

import pytest

from esc_tuner_node.throughput import interval_throughput
from fc_harness import comparison as cmp
from fc_harness import experiments, study

W = 60.0  # window length of the synthetic runs (s)


def windows(counts, t0=0.0):
    """Window rows of ``W`` s, ``counts[i]`` retrievals in the i-th (inprocess.window_row's time fields)."""
    return [{"t_start": t0 + i * W, "t_end": t0 + (i + 1) * W, "completed": c, "rate_per_hour": c * 3600.0 / W}
            for i, c in enumerate(counts)]


def summary(counts, logout_s=None):
    return {"windows": windows(counts), "sim": {"event_times_s": [] if logout_s is None else [logout_s]}}


def test_levels_are_the_cell_midpoints_inside_the_range():
    assert cmp.levels(0.0, 1.0, 4) == [0.125, 0.375, 0.625, 0.875]
    assert cmp.levels(0.5, 4.6, 1) == [2.55]
    with pytest.raises(ValueError, match="a grid needs >= 1 level"):
        cmp.levels(0.0, 1.0, 0)


def test_the_grid_spans_both_tuning_ranges_of_the_map():
    # MAP1: gamma [0.5, 5.5], rho [0.5, 4.6]
    points = [(1.75, 1.525), (1.75, 3.575), (4.25, 1.525), (4.25, 3.575)]
    assert [pytest.approx(p) for p in cmp.grid("MAP1", 2)] == points


def test_the_oracle_is_the_best_finite_mean_and_the_first_on_a_tie():
    assert cmp.choose_oracle({(1.0, 1.0): 10.0, (2.0, 1.0): 12.0, (3.0, 1.0): math.nan}) == (2.0, 1.0)
    assert cmp.choose_oracle({(1.0, 2.0): 5.0, (1.0, 1.0): 5.0}) == (1.0, 2.0)
    with pytest.raises(ValueError, match="no sweep point"):
        cmp.choose_oracle({(1.0, 1.0): math.nan})


def test_trailing_rates_are_the_interval_throughput_of_the_last_span():
    ws = windows([10] * 30 + [20] * 30 + [5, 0, 7] * 10)
    trail = cmp.trailing_rates(ws, 1800.0, t_from_s=600.0)
    assert trail[0][0] == 2400.0 and trail[-1][0] == ws[-1]["t_end"]  # first at t_from + span
    assert len(trail) == len(ws) - 2400.0 / W + 1
    for t, y in trail:
        assert y == pytest.approx(interval_throughput(ws, t - 1800.0, t).rate_per_hour)
    assert dict(trail)[3600.0] == 1200.0  # windows 30-59: 20 per minute


def test_time_to_reach_is_the_first_trailing_mean_at_the_target_or_none():
    ws = windows([10] * 60 + [20] * 60)  # 600/h, then 1200/h from 1 h
    assert cmp.time_to_reach(ws, 900.0, 0.0, span_s=600.0) == 3600.0 + 300.0  # half the span at 1200/h
    assert cmp.time_to_reach(ws, 600.0, 0.0, span_s=600.0) == 600.0
    assert cmp.time_to_reach(ws, 1200.0, 4000.0, span_s=600.0) == 4620.0  # none before t_from + span
    assert cmp.time_to_reach(ws, 1201.0, 0.0, span_s=600.0) is None


def test_regret_is_the_shortfall_in_percent_of_the_oracle():
    assert cmp.regret_pct(90.0, 100.0) == pytest.approx(10.0)
    assert cmp.regret_pct(110.0, 100.0) == pytest.approx(-10.0)


def test_tuner_measures_pair_gain_regret_and_time_to_the_oracle_by_seed():
    n = 240  # 4 h of 60-s windows
    oracle = [summary([20] * n), summary([22] * n)]
    fixed = [summary([10] * n), summary([11] * n)]
    # seed 1 climbs to the oracle at 2 h, seed 2 stays at 90 % of it
    tuner = [summary([10] * 120 + [20] * 120), summary([int(22 * 0.9)] * n)]
    d = cmp.tuner_measures(tuner, fixed, oracle, end_s=n * W)
    assert d["last_2h"] == [1200.0, 1140.0]
    gains = [100.0 * (1200.0 / 600.0 - 1.0), 100.0 * (19.0 / 11.0 - 1.0)]
    assert d["gain_last_2h_pct"][0] == pytest.approx(sum(gains) / 2)
    assert d["gain_last_2h_pct"][1] < d["gain_last_2h_pct"][0] < d["gain_last_2h_pct"][2]
    assert d["regret_last_2h_pct"][0] == pytest.approx((0.0 + 100.0 * (1.0 - 19.0 / 22.0)) / 2)
    warm = (110 * 10 + 120 * 20) / 230 * 60.0  # from 600 s: 110 windows at 10, 120 at 20
    assert d["after_warmup"][0] == pytest.approx(warm)
    # 0.98 x 1200/h: the trailing hour after 2 h once 58 of its 60 windows are at 20
    assert d["time_to_oracle_h"] == [pytest.approx(2.0 + 58 / 60), None]
    assert "recovery_h" not in d
    same = cmp.tuner_measures(oracle, fixed, oracle, end_s=n * W)
    assert same["regret_after_warmup_pct"] == (0.0, 0.0, 0.0)
    assert same["time_to_oracle_h"] == [pytest.approx((600.0 + 3600.0) / 3600.0)] * 2
    with pytest.raises(ValueError, match="paired runs needed"):
        cmp.tuner_measures(tuner, fixed[:1], oracle, end_s=n * W)


def test_recovery_is_counted_from_the_logout_against_the_oracle_after_it():
    n, t_out = 360, 7200.0  # 6 h; half the floor logs off at 2 h
    oracle = [summary([20] * 120 + [10] * 240, logout_s=t_out)]
    slow = [summary([20] * 120 + [5] * 60 + [10] * 180, logout_s=t_out)]  # 1 h at half the oracle's rate
    never = [summary([20] * 120 + [9] * 240, logout_s=t_out)]
    d = cmp.tuner_measures(slow, oracle, oracle, end_s=n * W, logout=True)
    assert d["logout_s"] == [t_out]
    # the trailing hour reaches 0.98 x 600/h once 58 of its 60 windows are at 10, after the hour at 5
    assert d["recovery_h"] == [pytest.approx(1.0 + 58 / 60)]
    assert cmp.tuner_measures(never, oracle, oracle, end_s=n * W, logout=True)["recovery_h"] == [None]
    assert cmp.tuner_measures(oracle, oracle, oracle, end_s=n * W, logout=True)["recovery_h"] == [1.0]


def test_scenarios_are_selected_by_name_or_group_and_references_always_run():
    every = cmp.scenarios()
    assert len(every) == 3 + 1 + 1 + 6 + 5
    assert [s.name for s in cmp.select("rq3,rq4", every)] == ["rq3_rho1", "rq3_rho2", "rq3_rho3", "rq4"]
    assert [s.name for s in cmp.select("table1_g0.5", every)] == ["table1_g0.5"]
    with pytest.raises(ValueError, match="unknown rq9; valid: rq3, at_optimum, rq4, table1, transfer"):
        cmp.select("rq9", every)
    assert cmp.methods_run("bo,esc") == ["esc", "bo", "fixed", "oracle"]
    with pytest.raises(ValueError, match="unknown gp"):
        cmp.methods_run("gp")
    # every table1 level on one floor (one sweep), the logout its own
    assert {s.floor.key for s in every if s.group in ("table1", "rq4")} == {"MAP2_r1600", "MAP2_r1600_logout"}


def test_runs_too_short_for_the_logout_are_refused(tmp_path, capsys):
    # the logout is drawn in 150-250 min: a 4 h run may end before it (then rq4 is a plain run)
    # (and rho after it and the recovery need an hour after it)
    for argv in (["tuners", "--hours", "5", "--scenarios", "rq3,rq4"], ["rq4", "--hours", "5"]):
        out = tmp_path / argv[0]
        with pytest.raises(SystemExit) as exit_:
            experiments.main([*argv, "--out", str(out)])
        assert exit_.value.code == 2 and "rq4: --hours must be >= 5.17" in capsys.readouterr().err
        assert not out.exists()  # refused before anything is written
    study.check_rq4_hours(5.17)


def test_transfer_starts_at_the_reference_oracle_clipped_into_the_test_map():
    sc = next(s for s in cmp.scenarios() if s.name == "transfer_MAP1_N1_r300")
    assert cmp.start_values(sc, {"MAP1_r300": (0.25, 4.0)}) == (0.5, 4.0)  # MAP1_N1 gamma [0.5, 5.5]
    rq3 = next(s for s in cmp.scenarios() if s.name == "rq3_rho1")
    assert cmp.start_values(rq3, {}) == (None, 1.0)
    with pytest.raises(KeyError):
        cmp.start_values(sc, {})


def test_refinement_climbs_to_the_peak_between_grid_points_and_stops_when_it_gains_little():
    peak = (2.3, 1.7)

    def surface(p):   # a smooth hill: 1 % lower per unit of squared distance from the peak
        return 1000.0 * (1.0 - 0.01 * ((p[0] - peak[0]) ** 2 + (p[1] - peak[1]) ** 2))

    ranges = ((0.5, 5.5), (0.5, 4.6))
    means = {p: surface(p) for p in [(g, r) for g in cmp.levels(*ranges[0], 4) for r in cmp.levels(*ranges[1], 4)]}
    grid = dict(means)
    asked = []

    def evaluate(points):
        asked.append(list(points))
        return {p: surface(p) for p in points}

    history = cmp.refine(means, evaluate, ranges, 4, rounds=10, stop_pct=0.05)
    grid_best, best = tuple(history[0]["point"]), tuple(history[-1]["point"])
    assert surface(best) > surface(grid_best)
    assert abs(best[0] - peak[0]) < 0.2 and abs(best[1] - peak[1]) < 0.2
    assert history[-1]["gain_pct"] < 0.05 and all(h["gain_pct"] >= 0.05 for h in history[1:-1])
    assert len(history) - 1 == len(asked) < 10
    flat = [p for a in asked for p in a]
    assert len(flat) == len(set(flat)) and not set(flat) & set(grid)   # never a point twice
    assert history[1]["step"] == [pytest.approx(5.0 / 8), pytest.approx(4.1 / 8)]
    assert all(ranges[0][0] <= p[0] <= ranges[0][1] and ranges[1][0] <= p[1] <= ranges[1][1] for p in means)
    # with no rounds the oracle is the grid's best
    assert [h["point"] for h in cmp.refine(dict(grid), evaluate, ranges, 4, 0, 0.5)] == [list(grid_best)]


def test_refinement_does_not_stop_on_a_round_coarser_than_the_models_resolution():
    """MAP1/300's case (docs/tuners.md): the best rho, 2.25, lies between the grid's 2.04 and round 1's
    neighbours 1.5 and 2.5; round 1 gains nothing, round 2, at a quarter of the spacing, finds it."""
    ranges = ((0.5, 5.5), (0.5, 4.6))

    def surface(p):
        return 1050.0 if abs(p[1] - 2.25) < 0.1 else 1000.0 - abs(p[1] - 2.0375)

    grid = {p: surface(p) for p in [(g, r) for g in cmp.levels(*ranges[0], 4) for r in cmp.levels(*ranges[1], 4)]}
    history = cmp.refine(dict(grid), lambda pts: {p: surface(p) for p in pts}, ranges, 4, rounds=3, stop_pct=0.5,
                         resolution=(0.0, 0.25))
    assert history[1]["gain_pct"] == 0.0 and history[2]["point"][1] == 2.25 and history[2]["gain_pct"] > 4
    # without a resolution to reach, the first round that gains nothing ends it, as before
    plain = cmp.refine(dict(grid), lambda pts: {p: surface(p) for p in pts}, ranges, 4, rounds=3, stop_pct=0.5)
    assert len(plain) == 2 and plain[-1]["gain_pct"] == 0.0


def test_refinement_stays_in_the_ranges_and_at_the_models_resolution():
    ranges = ((0.5, 5.5), (0.5, 3.9))

    def corner(p):   # best beyond the ranges' top corner
        return 1000.0 + p[0] + 10.0 * p[1]

    means = {p: corner(p) for p in [(g, r) for g in cmp.levels(*ranges[0], 2) for r in cmp.levels(*ranges[1], 2)]}
    history = cmp.refine(means, lambda pts: {p: corner(p) for p in pts}, ranges, 2, rounds=20, stop_pct=0.0,
                         resolution=(0.125, 0.25))
    assert history[-1]["point"] == [5.5, 3.9]   # clipped at the top corner
    assert all(0.5 <= g <= 5.5 and 0.5 <= r <= 3.9 for g, r in means)
    refined_rho = {r for _, r in means} - {r for _, r in [(g, r) for g in cmp.levels(*ranges[0], 2)
                                                          for r in cmp.levels(*ranges[1], 2)]}
    assert all(abs(r / 0.25 - round(r / 0.25)) < 1e-9 or r in (0.5, 3.9) for r in refined_rho)
    assert min(h["step"][1] for h in history) == 0.25 and len(history) < 21   # it stops: no new point


# --- one tiny study ----------------------------------------------------------
def test_a_tiny_study_writes_its_table_and_plots_and_a_rerun_runs_nothing(tmp_path, local_ray, capsys, drawn):
    argv = ["tuners", "--out", str(tmp_path), "--scenarios", "rq3_rho2", "--methods", "esc,fixed", "--hours",
            "0.25", "--seeds", "2", "--grid", "2", "--sweep-seeds", "1", "--refine", "0", "--jobs", "1"]
    assert experiments.main(argv) == 0
    out = capsys.readouterr().out
    assert "4 runs, 0 already done, 4 to run" in out and "6 runs, 0 already done, 6 to run" in out
    for name in ("results.md", "results.json", "rq3_rho2.png"):
        assert (tmp_path / name).stat().st_size > 0
    (fig,) = [f for f in drawn if f.axes and f.axes[0].get_title().startswith("rq3_rho2 ")]
    assert [ax.get_ylabel() for ax in fig.axes] == ["throughput /h (30-min mean)", "gamma applied", "rho applied"]
    for ax in fig.axes:  # one series per tuner on each panel, the oracle's among them
        assert sorted(ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")) == \
            ["esc", "fixed", "oracle"]
    (fixed_rho,) = [ln for ln in fig.axes[2].get_lines() if ln.get_label() == "fixed"]
    assert len(set(fixed_rho.get_ydata())) == 1, "the fixed policy holds rho"
    runs = {p.stem: json.loads(p.read_text()) for p in (tmp_path / "runs").iterdir()}
    assert sorted(runs) == sorted([f"rq3_rho2_{m}_s{s}" for m in ("esc", "fixed") for s in (1, 2)]
                                  + ["oracle_MAP1_r300_s1", "oracle_MAP1_r300_s2"]
                                  + [cmp._sweep_name(cmp.REFERENCE_FLOOR, p, 1001) for p in cmp.grid("MAP1", 2)])
    res = json.loads((tmp_path / "results.json").read_text())
    oracle = res["oracles"]["MAP1_r300"]
    assert (oracle["gamma"], oracle["rho"]) in cmp.grid("MAP1", 2)
    sweep = {tuple(p): study.rate(runs[cmp._sweep_name(cmp.REFERENCE_FLOOR, p, 1001)], 600.0)
             for p in cmp.grid("MAP1", 2)}
    assert (oracle["gamma"], oracle["rho"]) == max(sweep, key=sweep.get)
    held = runs["oracle_MAP1_r300_s2"]["esc_updates"][-1]["parameters"]
    assert (held["gamma"]["applied_raw"], held["rho"]["applied_raw"]) == pytest.approx((oracle["gamma"],
                                                                                        oracle["rho"]))
    tuners = res["scenarios"][0]["tuners"]
    assert list(tuners) == ["esc", "fixed", "oracle"]
    assert tuners["fixed"]["gain_after_warmup_pct"] == [0.0, 0.0, 0.0]
    assert tuners["esc"]["after_warmup"] == [study.rate(runs[f"rq3_rho2_esc_s{s}"], 600.0) for s in (1, 2)]
    table = (tmp_path / "results.md").read_text()
    assert all(f"| rq3_rho2 | {m} |" in table for m in ("esc", "fixed", "oracle"))
    assert "seeds 1-2 paired" in table and "1 sweep seed from" in table
    assert "the last-2-h columns cover the whole run after warm-up" in table  # 0.25 h runs
    assert "no time to 2 % of the oracle exists" in table and "no intervals" not in table
    assert cmp._short_run_caveats(8.0, 5) == ""
    assert "one seed, so no intervals" in cmp._short_run_caveats(8.0, 1)

    mtimes = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "runs").iterdir()}
    assert experiments.main(argv) == 0
    out = capsys.readouterr().out
    assert "4 runs, 4 already done, 0 to run" in out and "6 runs, 6 already done, 0 to run" in out
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "runs").iterdir()} == mtimes
