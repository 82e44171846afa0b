"""Tuning ranges: a map's ``tuning:`` section, how it reaches the tuner (built-in
parameters, the in-process run, fc-run's tuner parameters), and the range tool."""

import copy
import json

import pytest
import yaml
from helpers.floors import GOOD, SMALL5

from esc_tuner_node.tuned import builtin_parameters, builtin_ranges, default_initial
from fc_harness import run as fc_run
from fc_harness import tuning_ranges as tr
from fc_harness.inprocess import RunSpec, run
from fc_harness.weights import plan_weights
from fc_sim_node.floor import FloorError, build_floor, load_floor
from fc_tunables import TUNABLES

GAMMA_RANGE, RHO_RANGE = TUNABLES["gamma"].tuning, TUNABLES["rho"].tuning
TUNING = {"gamma": [1.0, 6.0], "rho": [0.5, 3.0]}


def doc(tuning=None):
    d = copy.deepcopy(GOOD)
    if tuning is not None:
        d["tuning"] = tuning
    return d


@pytest.fixture
def tiny_map(tmp_path):
    """GOOD's floor with a tuning section, as a map file."""
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(doc(TUNING)))
    return str(path)


# --- the map's tuning section ------------------------------------------------------
def test_a_maps_tuning_section_is_exposed_on_the_floor():
    floor = build_floor(doc(TUNING), "tiny.yaml")
    assert floor.tuning_ranges == {"gamma": (1.0, 6.0), "rho": (0.5, 3.0)}
    assert build_floor(doc({"gamma": [0, 4]}), "tiny.yaml").tuning_ranges == {"gamma": (0.0, 4.0)}
    assert build_floor(doc(), "tiny.yaml").tuning_ranges == {}


@pytest.mark.parametrize("tuning, message", [
    ({"beta": [0, 1]}, "tiny.yaml: tuning.beta: unknown key"),
    ([1, 2], "tiny.yaml: tuning: must be a mapping"),
    ({"gamma": 3.0}, "tiny.yaml: tuning.gamma: must be [lower, upper]"),
    ({"gamma": [1, 2, 3]}, "tiny.yaml: tuning.gamma: must be [lower, upper]"),
    ({"gamma": [4, 4]}, "tiny.yaml: tuning.gamma: needs lower < upper, got [4, 4]"),
    ({"rho": [3, 1]}, "tiny.yaml: tuning.rho: needs lower < upper"),
    ({"gamma": [-1, 4]}, "tiny.yaml: tuning.gamma[0]: -1 outside [0, 20]"),
    ({"gamma": [0, 25]}, "tiny.yaml: tuning.gamma[1]: 25 outside [0, 20]"),
    ({"rho": [0, 4]}, "tiny.yaml: tuning.rho[0]: 0 outside [0.1, 10]"),
    ({"rho": ["low", 4]}, "tiny.yaml: tuning.rho[0]: must be a number"),
    ({"gamma": [True, 4]}, "tiny.yaml: tuning.gamma[0]: must be a number"),
])
def test_bad_tuning_sections_are_refused_naming_file_and_field(tuning, message):
    with pytest.raises(FloorError) as err:
        build_floor(doc(tuning), "tiny.yaml")
    assert message in str(err.value)


def test_a_map_files_bad_tuning_names_the_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc({"gamma": [2, 1]})))
    with pytest.raises(FloorError, match=r"bad\.yaml: tuning\.gamma: needs lower < upper"):
        load_floor(str(path))


@pytest.mark.parametrize("name", ["MAP1", "MAP2", "MAP1_N1", "MAP2x4"])
def test_shipped_maps_carry_ranges_narrower_than_the_global_gamma_range(name):
    ranges = load_floor(name).tuning_ranges
    assert set(ranges) == {"gamma", "rho"}
    lo, hi = ranges["gamma"]
    assert GAMMA_RANGE[0] <= lo < hi < GAMMA_RANGE[1]
    assert default_initial("gamma", ranges) == pytest.approx(lo + 0.4 * (hi - lo))


# --- the tuner's built-in parameters -------------------------------------------------
def test_builtin_parameters_take_the_ranges_and_normalise_the_default_gamma0():
    gamma, rho = builtin_parameters(["gamma", "rho"], ranges=TUNING)
    assert (gamma.lower, gamma.upper, gamma.initial) == (1.0, 6.0, 3.0)  # 0.4 of [1, 6]
    assert (rho.lower, rho.upper, rho.initial) == (0.5, 3.0, 2.0)
    gamma, rho = builtin_parameters(["gamma", "rho"])  # no ranges: the global defaults, theta_0 as before
    assert (gamma.lower, gamma.upper, gamma.initial) == (*GAMMA_RANGE, 8.0)
    assert (rho.lower, rho.upper) == RHO_RANGE
    (gamma,) = builtin_parameters(["gamma"], {"gamma": 5.5, "rho": 9.0}, TUNING)
    assert gamma.initial == 5.5


def test_an_initial_value_outside_the_range_is_an_error_naming_the_range():
    with pytest.raises(ValueError, match=r"initial gamma 8 is outside its tuning range \[1, 6\]"):
        builtin_parameters(["gamma"], {"gamma": 8.0}, TUNING)
    with pytest.raises(ValueError, match=r"initial rho 4 is outside its tuning range \[0.5, 3\]"):
        builtin_parameters(["rho"], {"rho": 4.0}, TUNING)
    with pytest.raises(ValueError, match="no tunable parameter 'beta'"):
        builtin_ranges({"beta": (0, 1)})


# --- the in-process run ---------------------------------------------------------------
def test_in_process_runs_use_the_maps_ranges_and_record_them(tiny_map):
    summary = run(RunSpec(map=tiny_map, robots=5, hours=0.1, rho0=1.0))
    config = summary["config"]
    assert config["ranges"] == {"gamma": [1.0, 6.0], "rho": [0.5, 3.0]}
    assert config["gamma0"] == 3.0  # 0.4 of the map's gamma range
    applied = [u["parameters"]["gamma"]["applied_raw"] for u in summary["esc_updates"]]
    assert applied and all(1.0 <= g <= 6.0 for g in applied)


def test_run_spec_ranges_override_the_map_and_bad_initial_values_name_the_map(tiny_map):
    spec = RunSpec(map=tiny_map, robots=5, hours=0.1, rho0=1.0, ranges={"gamma": [0.0, 2.0]})
    gamma, rho = spec.resolved().parameters()
    assert (gamma.lower, gamma.upper, gamma.initial) == (0.0, 2.0, 0.8)
    assert (rho.lower, rho.upper) == (0.5, 3.0)
    with pytest.raises(ValueError, match=r"tiny\.yaml: initial gamma 8 is outside its tuning range \[1, 6\]"):
        RunSpec(map=tiny_map, gamma0=8.0).parameters()
    assert RunSpec().resolved().gamma0 == default_initial("gamma", load_floor("MAP1").tuning_ranges)


# --- fc-run: the tuner's start-up parameters ----------------------------------------
def test_fc_run_passes_the_maps_ranges_to_the_tuner(tiny_map, tmp_path):
    graph, config = fc_run.build_graph(fc_run.parse_args(["--map", tiny_map, "--rho", "1"]), tmp_path)
    esc = config["esc"]
    assert (esc["gamma.lower"], esc["gamma.upper"], esc["rho.lower"], esc["rho.upper"]) == (1.0, 6.0, 0.5, 3.0)
    assert esc["gamma.initial"] == 3.0 and config["gamma0"] == 3.0
    nodes = {n.name: n for n in graph.nodes}
    assert nodes["planner_node"].params == {"alpha": 1.0, "beta": 1.0, "gamma": 3.0}  # --weights count
    assert nodes["esc_tuner_node"].params["gamma.upper"] == 6.0
    assert fc_run._ranges(config) == {"gamma": [1.0, 6.0], "rho": [0.5, 3.0]}
    # -p on the command line: read-only parameters set at start-up
    command = nodes["esc_tuner_node"].command()
    assert "gamma.lower:=1.0" in command and "rho.upper:=3.0" in command


def test_fc_run_esc_overrides_win_and_a_bad_initial_value_stops_before_starting(tiny_map, tmp_path, capsys):
    _, config = fc_run.build_graph(fc_run.parse_args(["--map", tiny_map, "--rho", "1", "--tuned", "gamma",
                                                      "--esc", "gamma.upper=9"]), tmp_path)
    assert config["esc"]["gamma.upper"] == 9.0 and isinstance(config["esc"]["gamma.upper"], float)
    assert "rho.lower" not in config["esc"]
    with pytest.raises(ValueError, match=r"initial gamma 12 is outside its tuning range \[1, 6\]"):
        fc_run.build_graph(fc_run.parse_args(["--map", tiny_map, "--gamma", "12"]), tmp_path)
    out = tmp_path / "never"
    assert fc_run.main(["--map", tiny_map, "--gamma", "12", "--out", str(out)]) == 2
    assert "outside its tuning range" in capsys.readouterr().err and not out.exists()


def test_fc_run_without_map_ranges_keeps_the_global_ones(tmp_path):
    path = tmp_path / "plain.yaml"
    path.write_text(yaml.safe_dump(doc()))
    _, config = fc_run.build_graph(fc_run.parse_args(["--map", str(path)]), tmp_path)
    assert (config["esc"]["gamma.lower"], config["esc"]["gamma.upper"], config["gamma0"]) == (*GAMMA_RANGE, 8.0)
    # a map that does not load: the simulator node refuses it at start-up, naming the field
    _, config = fc_run.build_graph(fc_run.parse_args(["--map", "NO_SUCH_MAP"]), tmp_path)
    assert config["esc"]["gamma.upper"] == GAMMA_RANGE[1]


# --- the rule --------------------------------------------------------------------------
GRID = [0.25 * k for k in range(41)]  # 0..10


def step_curve(drops: dict[float, float], start: float = 0.2) -> list[float]:
    """A falling curve: ``drops[b]`` falls just above grid gamma b."""
    out, v = [], start
    for g in GRID:
        out.append(v)
        v -= drops.get(g, 0.0)
    return out


def test_the_rule_spans_the_significant_switch_points_plus_the_half_swing():
    share = step_curve({1.0: 0.02, 2.0: 0.02, 3.0: 0.1, 4.0: 0.005, 5.0: 0.04, 7.0: 0.005})
    r = tr.gamma_range(GRID, {"share_with_dig": share, "digs_per_plan": share})
    assert r["significant_switch_points"] == [1.0, 2.0, 3.0, 5.0]  # 4 and 7 carry 2.6 % each
    assert (r["lower"], r["upper"]) == (0.5, 5.5)  # W = 4 / 0.8, half swing 0.5
    # a switch near 0: the lower bound is clipped and the upper one keeps the half swing
    share = step_curve({0.0: 0.1, 2.0: 0.1})
    r = tr.gamma_range(GRID, {"share_with_dig": share, "digs_per_plan": share})
    assert r["lower"] == 0.0 and r["upper"] == pytest.approx(2.0 / 0.9)  # upper - a W = 2
    # off-integer switch points: the bounds are not rounded to the grid
    share = step_curve({2.0: 0.1, 7.0: 0.1})
    r = tr.gamma_range(GRID, {"share_with_dig": share, "digs_per_plan": share})
    assert (r["lower"], r["upper"]) == (1.375, 7.625)
    with pytest.raises(ValueError, match="no switch"):
        tr.gamma_range(GRID, {"share_with_dig": [0.1] * len(GRID), "digs_per_plan": [0.1] * len(GRID)})


def test_the_rule_takes_switch_points_off_a_unit_grid_and_reports_the_gaps_against_the_swing():
    # seconds weights: a 0.1 grid, switches where a slide (4.19 s), a lift (5.69 s), both (9.88 s), two lifts tie
    grid = tr.parse_grid("0:20:0.1")
    drops = {41: 0.02, 56: 0.05, 98: 0.1, 113: 0.03, 150: 0.004}  # grid index -> fall just above it
    share, v = [], 0.3
    for i in range(len(grid)):
        share.append(v)
        v -= drops.get(i, 0.0)
    r = tr.gamma_range(grid, {"share_with_dig": share, "digs_per_plan": share})
    assert r["significant_switch_points"] == [4.1, 5.6, 9.8, 11.3]  # 15.0 carries 2.2 %
    width = (11.3 - 4.1) / 0.8  # 9 s
    assert (r["lower"], r["upper"]) == (pytest.approx(4.1 - 0.1 * width), pytest.approx(11.3 + 0.1 * width))
    assert r["swing"] == pytest.approx(2 * 0.1 * width) and r["largest_gap"] == pytest.approx(4.2)
    # at unit gaps from 1 to 5 the swing (1) spans them just
    share = step_curve({1.0: 0.02, 2.0: 0.02, 3.0: 0.1, 5.0: 0.04})
    r = tr.gamma_range(GRID, {"share_with_dig": share, "digs_per_plan": share})
    assert (r["swing"], r["largest_gap"]) == (1.0, 2.0)


def plan(n_dig, n_slide, n_lift, stopped=0):
    return (n_dig, n_slide, n_lift, stopped)


def test_the_switch_spectrum_counts_plan_changes_per_grid_step():
    grid = [0.0, 0.5, 2.0, 10.0, 10.1]  # uneven: nothing assumes a spacing
    a, b, c = plan(1, 0, 1), plan(0, 2, 2), plan(0, 4, 3)
    plans = [
        [a, a, b, b, b],  # changes in (0.5, 2]
        [a, b, b, c, c],  # in (0, 0.5] and (2, 10]
        [a, a, a, plan(1, 0, 1, 1), a],  # only the budget flag moves: no change
        [a, a, plan(1, 0, 2), plan(1, 0, 2), plan(1, 0, 2)],  # digs the same, one more lift: a change in (0.5, 2]
        [b] * 5,  # never changes
    ]
    s = tr.switch_spectrum(plans, grid)
    assert s["gamma"] == [0.0, 0.5, 2.0, 10.0] and s["gamma_next"] == [0.5, 2.0, 10.0, 10.1]
    assert s["changes"] == [1, 2, 1, 0] and s["plan_changes"] == 4 and s["requests"] == 5
    assert s["change_share"] == [0.25, 0.5, 0.25, 0.0]  # of the 4 changes
    assert s["request_share"] == [0.2, 0.4, 0.2, 0.0]  # of the 5 requests
    assert s["requests_changing_share"] == 0.6
    assert (s["max_switch_share"], s["max_switch_gamma"], s["max_switch_requests_share"]) == (0.5, 0.5, 0.4)
    assert (s["switch_points"], s["significant_switch_points"]) == (3, 3)
    # a tie for the largest share: the first step; nothing changes: no gamma
    s = tr.switch_spectrum([[a, b, b, c, c]], grid)
    assert (s["max_switch_share"], s["max_switch_gamma"]) == (0.5, 0.0)
    s = tr.switch_spectrum([[a] * 5], grid)
    assert (s["plan_changes"], s["max_switch_share"], s["max_switch_gamma"]) == (0, 0.0, None)
    with pytest.raises(ValueError, match="one plan per grid gamma"):
        tr.switch_spectrum([[a] * 4], grid)
    with pytest.raises(ValueError, match="no requests"):
        tr.switch_spectrum([], grid)


def test_the_dither_changes_plans_inside_the_range_but_not_inside_a_narrow_one():
    # one request per switch point 1..5: a dig up to gamma b, a slide above it
    plans = [[(1 if g <= b else 0, 0 if g <= b else 2, 1, 0) for g in GRID] for b in (1.0, 2.0, 3.0, 4.0, 5.0)]
    changes = tr.dither_changes(plans, GRID, 0.5, 5.5)
    assert changes[0] == (0.5, 0.0)  # at the lower bound the swing just touches the switch at 1
    assert all(c > 0 for _, c in changes[1:])
    narrow = tr.dither_changes(plans, GRID, 2.0, 4.0)  # half swing 0.2: between switch points nothing moves
    assert dict(narrow)[2.5] == 0.0 and dict(narrow)[3.0] > 0


def test_rho_range_from_the_floor():
    floor = load_floor("MAP1")  # 16 stations, nominal queue 4, 300 robots
    assert tr.rho_range(floor) == (0.5, 4.6)
    assert tr.rho_range(floor, robots=640) == (0.5, 10.0)
    with pytest.raises(ValueError, match="no rho range"):
        tr.rho_range(floor, robots=30)


# --- the tool on a tiny floor with 5 x 5 blocks -------------------------------------


def test_the_range_tool_brackets_the_transition_of_the_plans_the_floor_asks_for(tmp_path):
    floor = build_floor(SMALL5, "small5.yaml")
    grid = tr.parse_grid("0:8:0.5")
    point = tr.OperatingPoint(rho=2.0, gamma=2.0, seed=3)
    requests, info = tr.record(floor, 12, point, warmup_s=120.0, every=2, samples=80)
    assert len(requests) == info["requests_kept"] == 80 and info["requests_seen"] == 160
    again, _ = tr.record(floor, 12, point, warmup_s=120.0, every=2, samples=80)
    assert again == requests  # deterministic from the seed
    on_edge = [r for r in requests if r.boundary_mask()[r.occupancy.index(r.target_pod)]]
    assert 0 < len(on_edge) < len(requests)  # also the targets the simulator lifts without asking
    plans = tr.replan(requests, grid)
    measured = tr.curves(plans, grid)
    share = measured["share_with_dig"]
    assert share[0] > share[-1]
    assert all(b <= a + 1e-12 for a, b in zip(share, share[1:])), "the dig share never rises with gamma"
    r = tr.gamma_range(grid, measured)
    lower, upper, half = r["lower"], r["upper"], 0.1 * (r["upper"] - r["lower"])
    assert 0.0 <= lower < upper < grid[-1]
    for b in r["significant_switch_points"]:
        assert lower <= b < upper
    # the bounds are rounded to 6 decimals
    assert lower + half >= r["switch_first"] - 1e-6 and upper - half <= r["switch_last"] + 1e-6
    for curve in tr.RULE_CURVES:  # what switches outside the range is each under 5 % of the switch
        assert all(part < tr.SIGNIFICANT for g, part in tr.switch_points(grid, measured[curve])
                   if not lower <= g < upper)


def test_the_range_tool_writes_json_and_a_plot(tmp_path, local_ray, drawn):
    path = tmp_path / "small5.yaml"
    path.write_text(yaml.safe_dump(SMALL5))
    out = tmp_path / "ranges"
    assert tr.main(["--map", str(path), "--rho", "2,3", "--seed", "3", "--warmup-min", "2", "--every", "2",
                    "--samples", "20", "--grid", "0:8:1", "--out", str(out)]) == 0
    result = json.loads((out / "small5_ranges.json").read_text())
    # the recordings and the replanning ran as Ray tasks: the same as in this process
    here = tr.measure(load_floor(str(path)), 12, [tr.OperatingPoint(rho=r, gamma=2.0, seed=3) for r in (2.0, 3.0)],
                      [float(g) for g in range(9)], warmup_s=120.0, every=2, samples=20)
    assert result["curves"] == here["curves"] and result["points"] == here["points"]
    requests, _ = tr.record(load_floor(str(path)), 12, tr.OperatingPoint(rho=2.0, gamma=2.0, seed=3),
                            warmup_s=120.0, every=2, samples=20)
    assert tr.replan(requests, range(9), jobs=2) == tr.replan(requests, range(9))  # plan by plan, in order
    assert result["requests"] == 40 and result["grid"] == [float(g) for g in range(9)]
    assert result["tuning"]["rho"] == [1.0, 3.0]  # 2 / nominal 2; 12 robots / (2 stations x 2)
    assert result["tuning"]["gamma"][0] < result["tuning"]["gamma"][1]
    assert "--samples 20" in result["command"]
    assert (out / "small5_ranges.png").stat().st_size > 0
    shares, actions, spectrum = drawn[-1].axes[:3]
    digs = next(ln for ln in actions.get_lines() if ln.get_label() == "digs / plan")
    assert list(digs.get_xdata()) == result["grid"] and list(digs.get_ydata()) == result["curves"]["digs_per_plan"]
    bars = [p.get_height() for p in spectrum.patches if p.get_label() != f"range [{result['tuning']['gamma'][0]:g}, "
                                                                            f"{result['tuning']['gamma'][1]:g}]"]
    assert sum(bars) == pytest.approx(100.0)   # every plan change in one bar or another
    assert shares.get_ylabel() == "% of plans" and spectrum.get_ylabel() == "% of plan changes"
    assert result["weights"] == {"name": "count", "alpha": 1.0, "beta": 1.0}
    assert result["spectrum"] == here["spectrum"] and result["spectrum"]["plan_changes"] > 0


def test_the_range_tool_records_and_replans_at_seconds_weights(monkeypatch):
    floor = build_floor(SMALL5, "small5.yaml")
    expected = plan_weights("seconds", floor)
    asked = []
    planner = tr.RecordingPlanner

    class Recording(planner):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            asked.append(self.weights)

    monkeypatch.setattr(tr, "RecordingPlanner", Recording)
    grid = tr.parse_grid("0:30:0.5")
    point = tr.OperatingPoint(rho=2.0, gamma=9.88, seed=3, weights="seconds")
    doc = tr.measure(floor, 12, [point], grid, warmup_s=120.0, every=2, samples=30, weights="seconds")
    assert [(w.alpha, w.beta, w.gamma) for w in asked] == [(expected["alpha"], expected["beta"], 9.88)]
    assert doc["weights"] == {"name": "seconds", **expected} and doc["points"][0]["weights"] == "seconds"
    requests, _ = tr.record(floor, 12, point, warmup_s=120.0, every=2, samples=30)
    assert doc["spectrum"] == tr.switch_spectrum(tr.replan(requests, grid, **expected), grid)
    assert doc["spectrum"]["plan_changes"] > 0 and "switch spectrum (seconds weights" in tr.spectrum_line(doc)
    with pytest.raises(ValueError, match="must record at the weights replanned with"):
        tr.measure(floor, 12, [point], grid, samples=5)


def test_the_range_tool_refuses_other_weights(capsys):
    with pytest.raises(SystemExit) as stop:
        tr.main(["--weights", "minutes"])
    assert stop.value.code == 2 and "invalid choice: 'minutes' (choose from 'count', 'seconds')" in \
        capsys.readouterr().err
    assert tr.DEFAULT_GRID == {"count": "0:20:0.25", "seconds": "0:60:0.1"}
