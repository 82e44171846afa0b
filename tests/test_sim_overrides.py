"""``--sim KEY=VALUE``: any SimConfig field for the sweeps, the experiments and
the in-process runs; unknown, harness-owned and bad values are refused by name."""

import dataclasses
import json

import numpy as np
import pytest
import yaml
from helpers.floors import GOOD
from helpers.runs import saved_config

from fc_harness import experiments, study, sweeps
from fc_harness.inprocess import MODEL_VERSION, SIM_SET_BY_HARNESS, RunSpec, parse_sim_overrides, run, sim_config
from fc_sim_node.config import SimConfig
from fc_sim_node.floor import load_floor


@pytest.fixture(scope="module")
def floor():
    return load_floor("MAP1")


def test_values_are_json_and_reach_the_sim_config(floor):
    sim = parse_sim_overrides(["window_s=30", "zipf_s=0.8", "max_plan_failures=5"], floor)
    assert sim == {"window_s": 30.0, "zipf_s": 0.8, "max_plan_failures": 5}
    assert isinstance(sim["window_s"], float)
    cfg = sim_config(7, 3, 1.5, sim)
    assert (cfg.robots, cfg.seed, cfg.rho, cfg.window_s, cfg.zipf_s, cfg.max_plan_failures) == (7, 3, 1.5, 30.0, 0.8, 5)


def test_every_sim_config_field_but_the_harness_own_is_accepted(floor):
    """Read from SimConfig at run time: a field added to the model is settable at once."""
    names = []
    for f in dataclasses.fields(SimConfig):
        if f.name in SIM_SET_BY_HARNESS or f.default is dataclasses.MISSING:
            continue
        assert parse_sim_overrides([f"{f.name}={json.dumps(f.default)}"], floor) == {f.name: f.default}
        names.append(f.name)
    assert "window_s" in names and "deadlock_timeout_s" in names


def test_an_unknown_key_is_named_with_the_valid_keys(floor):
    with pytest.raises(ValueError) as err:
        parse_sim_overrides(["window=30"], floor)
    msg = str(err.value)
    assert msg.startswith("--sim window: no such SimConfig field; valid keys: ")
    assert "window_s" in msg and "zipf_s" in msg and "robots" not in msg


@pytest.mark.parametrize("key", ["robots", "seed", "rho", "events"])
def test_fields_the_harness_sets_are_refused(floor, key):
    with pytest.raises(ValueError, match=f"--sim {key}: set by the harness itself"):
        parse_sim_overrides([f"{key}=2"], floor)


@pytest.mark.parametrize("pair, message", [
    ("window_s=-5", "SimConfig.window_s must be finite and > 0"),
    ("turn_s=-1", "SimConfig.turn_s must be finite and >= 0"),
    ("window_s=true", "--sim window_s: expects a number (default 60.0), got True"),
    ("window_s=fast", "--sim window_s: expects a number"),
    ("max_plan_failures=2.5", "--sim max_plan_failures: expects an integer"),
    ("window_s", "--sim takes KEY=VALUE"),
    ("=3", "--sim takes KEY=VALUE"),
])
def test_bad_values_are_refused_naming_the_key(floor, pair, message):
    with pytest.raises(ValueError) as err:
        parse_sim_overrides([pair], floor)
    assert message in str(err.value)


def test_a_value_the_model_refuses_is_refused_when_the_run_starts_too(tmp_path):
    with pytest.raises(ValueError, match="SimConfig.window_s must be finite and > 0"):
        run(RunSpec(hours=0.1, sim={"window_s": -1.0}))
    with pytest.raises(ValueError, match="--sim seed: set by the harness"):
        run(RunSpec(hours=0.1, sim={"seed": 4}))


def test_an_override_changes_the_in_process_run(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    base = RunSpec(map=str(path), robots=5, hours=0.1, rho0=1.0, tuned=("rho",))
    default = run(base)
    short = run(dataclasses.replace(base, sim={"window_s": 30.0}))
    assert len(default["windows"]) == 6 and len(short["windows"]) == 12  # 360 s in 60 s / 30 s windows
    assert short["config"]["sim"] == {"window_s": 30.0} and default["config"]["sim"] == {}


def test_sweeps_refuse_a_bad_sim_option(capsys):
    with pytest.raises(SystemExit) as exit_:
        sweeps.main(["--map", "MAP1", "--sim", "robots=10", "--out", "/nonexistent/never"])
    assert exit_.value.code == 2
    assert "--sim robots: set by the harness itself (--robots)" in capsys.readouterr().err


def test_sweeps_pass_the_overrides_to_every_run(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    row = sweeps.run_one(str(path), 5, 1.0, 2.0, 1, 0.1, 1.0, {"window_s": 30.0})
    assert row["sim"] == {"window_s": 30.0}


class _Stop(Exception):
    pass


@pytest.fixture
def captured(monkeypatch):
    """The specs an experiment would run (run_all stubbed)."""
    specs: dict[str, RunSpec] = {}

    def fake_run_all(s, out, jobs):
        specs.update(s)
        raise _Stop

    monkeypatch.setattr(experiments, "run_all", fake_run_all)
    return specs


def test_experiments_pass_sim_overrides_into_every_run_spec(tmp_path, captured):
    with pytest.raises(_Stop):
        experiments.main(["rq4", "--out", str(tmp_path), "--seeds", "2", "--sim", "window_s=30",
                          "--sim", "zipf_s=0.7"])
    assert len(captured) == 4
    assert all(s.sim == {"window_s": 30.0, "zipf_s": 0.7} for s in captured.values())
    assert all(s.gamma0 is None for s in captured.values())  # 0.4 of the map's gamma range


def test_experiments_refuse_a_bad_sim_option(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        experiments.main(["rq3", "--out", str(tmp_path / "x"), "--sim", "speed=2"])
    assert exit_.value.code == 2 and "--sim speed: no such SimConfig field" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_the_gamma_table_starts_from_normalised_levels_of_the_maps_range(tmp_path, captured):
    with pytest.raises(_Stop):
        experiments.main(["gamma", "--out", str(tmp_path), "--seeds", "1"])
    lo, hi = load_floor("MAP2").tuning_ranges["gamma"]
    gammas = sorted({s.gamma0 for s in captured.values()})
    assert gammas == pytest.approx([lo + v * (hi - lo) for v in (0.4, 0.5, 0.6, 0.7, 0.8, 0.9)])


def test_transfer_grid_is_normalised_on_map1s_range(tmp_path, captured):
    with pytest.raises(_Stop):
        experiments.main(["transfer", "--out", str(tmp_path), "--seeds", "1"])
    lo, hi = load_floor("MAP1").tuning_ranges["gamma"]
    gammas = sorted({s.gamma0 for s in captured.values()})
    assert gammas == pytest.approx([lo + v * (hi - lo) for v in (0.2, 0.4, 0.6, 0.8)])


def test_a_saved_run_is_reused_only_for_the_same_settings(tmp_path):
    spec = RunSpec(hours=0.1, seed=2)
    config = saved_config(spec)  # what run() saves
    assert study.saved_matches({"config": config}, spec)
    # a tuned run saved under other law defaults (the first-window nominal), or before they were saved
    first_window = {**config, "esc_settings": {**config["esc_settings"], "nominal_windows": 1}}
    assert not study.saved_matches({"config": first_window}, spec)
    asked = {**first_window, "esc": {"nominal_windows": 1}}  # the same run, asked for by name
    assert study.saved_matches({"config": asked}, dataclasses.replace(spec, esc={"nominal_windows": 1}))
    without = {k: v for k, v in config.items() if k != "esc_settings"}
    assert not study.saved_matches({"config": without}, spec)
    fixed = dataclasses.replace(spec, policy="fixed")  # the law's settings do not matter to it
    assert study.saved_matches({"config": {**without, "policy": "fixed"}}, fixed)
    assert not study.saved_matches({"config": {**config, "gamma0": config["gamma0"] + 1.0}}, spec)
    assert not study.saved_matches({"config": config}, dataclasses.replace(spec, hours=0.2))
    assert not study.saved_matches({"config": config}, dataclasses.replace(spec, robots=200))
    old = {"gamma": [0.0, 20.0], "rho": [0.5, 5.0]}  # a run saved before MAP1 had its own ranges
    assert not study.saved_matches({"config": {**config, "ranges": old}}, spec)
    assert not study.saved_matches({"config": config}, dataclasses.replace(spec, sim={"window_s": 30.0}))
    assert not study.saved_matches(None, spec)
    assert not study.saved_matches({"config": {**config, "model_version": MODEL_VERSION - 1}}, spec)


def test_table_one_adapts_both_parameters_from_rho_3_beside_a_gamma_only_ablation(tmp_path, captured):
    with pytest.raises(_Stop):
        experiments.main(["gamma", "--out", str(tmp_path), "--seeds", "2"])
    assert len(captured) == 6 * 2 * 3
    ablation = {name: s for name, s in captured.items() if name.endswith("_escgamma")}
    assert len(ablation) == 6 * 2 and {(s.tuned, s.policy) for s in ablation.values()} == {(("gamma",), "esc")}
    assert {s.tuned for n, s in captured.items() if n not in ablation} == {("gamma", "rho")}
    assert {s.rho0 for s in captured.values()} == {3.0} and {s.hours for s in captured.values()} == {8.0}


def _fake_summary(rate_per_hour: float, hours: float) -> dict:
    windows = [{"t_start": 60.0 * k, "t_end": 60.0 * (k + 1), "completed": rate_per_hour / 60.0}
               for k in range(round(hours * 60))]
    return {"windows": windows, "esc_updates": []}


@pytest.mark.parametrize("shape, interior", [("peak", True), ("rising", False)])
def test_the_optimum_study_finds_an_interior_optimum_only_where_there_is_one(tmp_path, monkeypatch, drawn, shape,
                                                                              interior):
    lo, hi = load_floor("MAP2").tuning_ranges["gamma"]
    seen: dict[str, RunSpec] = {}

    def curve(g: float, seed: int) -> float:
        x = (g - lo) / (2 * hi - lo)
        base = 10_000.0 * (1.0 + 0.2 * x * (1 - x)) if shape == "peak" else 10_000.0 * (1.0 + 0.1 * x)
        return base + 3.0 * seed  # a seed offset: paired comparisons cancel it

    def fake_run_all(specs, out, jobs):
        seen.update(specs)
        return {name: _fake_summary(curve(s.gamma0, s.seed), s.hours) for name, s in specs.items()}

    monkeypatch.setattr(experiments, "run_all", fake_run_all)
    experiments.main(["optimum", "--out", str(tmp_path), "--seeds", "2", "--hours", "1.5"])
    assert {s.policy for s in seen.values()} == {"fixed"}
    assert max(s.gamma0 for s in seen.values()) == pytest.approx(2 * hi)   # beyond the tuning range too
    rows = json.loads((tmp_path / "results.json").read_text())["rows"]
    assert len(rows) == 6
    assert [r["interior"] for r in rows] == [interior] * 6
    assert (tmp_path / "optimum.png").exists()
    (ax,) = drawn[-1].axes
    assert ax.get_xlabel() == "gamma (dig cost, fixed)" and ax.get_ylabel() == "throughput vs gamma 0.5 (%)"
    assert [c.get_label() for c in ax.containers] == [r["condition"] for r in rows]   # an error-bar series each
    for c in ax.containers:
        y = c.lines[0].get_ydata()
        assert y[0] == 0.0 and (np.argmax(y) not in (0, len(y) - 1)) == interior


def test_experiments_pass_esc_overrides_to_esc_runs_and_keep_fixed_runs_shareable(tmp_path, captured):
    with pytest.raises(_Stop):
        experiments.main(["rq3", "--out", str(tmp_path), "--seeds", "1", "--robots", "300",
                          "--esc", "adaptive_dither=true", "--esc", "dither_tau_s=1800"])
    esc = {n: s for n, s in captured.items() if s.policy == "esc"}
    fixed = {n: s for n, s in captured.items() if s.policy == "fixed"}
    assert len(esc) == len(fixed) == 3
    assert all(s.esc == {"adaptive_dither": True, "dither_tau_s": 1800} for s in esc.values())
    assert all(s.esc == {} for s in fixed.values())


@pytest.mark.parametrize(("pair", "why"), [
    ("adaptive_dithr=true", "--esc adaptive_dithr: no such EscSettings field"),
    ("adaptive_dither=1", "--esc adaptive_dither: expects a value like false, got 1"),
    ("gain=fast", "--esc gain: expects a value like 0.0003, got 'fast'"),
    ("gain=-1", "--esc: settings.gain must be > 0, got -1"),
])
def test_experiments_refuse_a_bad_esc_option(tmp_path, capsys, pair, why):
    with pytest.raises(SystemExit) as exit_:
        experiments.main(["rq3", "--out", str(tmp_path / "x"), "--esc", pair])
    assert exit_.value.code == 2 and why in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
