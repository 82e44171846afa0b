"""Plan-cost weights in operational units (issue 22): the seconds of one SLIDE
and one LIFT from the kinematics, and the ``weights`` option of RunSpec,
fc-run and the range tool."""

import copy
import dataclasses
import math

import pytest
import yaml
from helpers.floors import GOOD, SMALL5
from helpers.runs import saved_config

from fc_harness import inprocess, study
from fc_harness import run as fc_run
from fc_harness.inprocess import RunSpec, run
from fc_harness.weights import WEIGHTS, plan_weights
from fc_sim_node.config import SimConfig
from fc_sim_node.floor import build_floor, load_floor
from fc_sim_node.kinematics import Kinematics, operational_weights
from fc_sim_node.simulation import Simulation


# --- the weights from the kinematics ---------------------------------------------------
def test_operational_weights_are_the_seconds_of_one_slide_and_one_lift():
    # the defaults: 1.2 m cells, 1.5 m/s, 1 m/s^2, 2 s turn, 1.5 s lift. One cell (1.2 m) is shorter than
    # v^2 / a = 2.25 m, so the robot never cruises: 2 sqrt(d / a) standstill to standstill.
    walk = 2.0 * math.sqrt(1.2 / 1.0)
    alpha, beta = operational_weights(Kinematics(1.2, 1.5, 1.0, 2.0, 1.5, 1.5))
    assert alpha == pytest.approx(walk + 2.0) and alpha == pytest.approx(4.1909, abs=1e-4)  # walk + turn
    assert beta == pytest.approx(walk + 2.0 + 1.5) and beta == pytest.approx(5.6909, abs=1e-4)  # + lift
    # a long cell (3 m >= v^2 / a = 0.5 m): cruise d / v plus v / a; other turn and lift times
    alpha, beta = operational_weights(Kinematics(3.0, 1.0, 2.0, 1.0, 2.0, 9.0))
    assert (alpha, beta) == pytest.approx((3.0 + 0.5 + 1.0, 3.0 + 0.5 + 1.0 + 2.0))  # lower_s plays no part


def test_plan_weights_follow_the_floor_and_the_run_config():
    floor = build_floor(GOOD, "tiny.yaml")
    assert plan_weights("count", floor) == plan_weights("count", None) == {"alpha": 1.0, "beta": 1.0}
    seconds = plan_weights("seconds", floor)
    assert seconds == pytest.approx({"alpha": 4.190890, "beta": 5.690890}, abs=1e-6)
    # the same kinematics as the simulator builds for the run
    config = SimConfig(robots=3, speed_m_s=2.0, turn_s=1.0, lift_s=3.0)
    sim = Simulation(floor, config, lambda request: None)
    faster = plan_weights("seconds", floor, config)
    assert tuple(faster.values()) == operational_weights(sim.kinematics)
    assert faster["alpha"] == pytest.approx(2.0 * math.sqrt(1.2) + 1.0)  # 1.2 m < v^2 / a = 4 m
    assert faster["beta"] == pytest.approx(faster["alpha"] + 3.0)
    wider = plan_weights("seconds", build_floor({**GOOD, "cell_m": 2.4}, "wide.yaml"))
    assert wider["alpha"] == pytest.approx(2.4 / 1.5 + 1.5 + 2.0)  # 2.4 m >= 2.25 m: cruises
    with pytest.raises(ValueError, match="weights must be one of count, seconds, got 'minutes'"):
        plan_weights("minutes", floor)
    with pytest.raises(ValueError, match="needs the floor"):
        plan_weights("seconds", None)
    assert WEIGHTS[0] == "count"  # the default everywhere


# --- RunSpec.weights -----------------------------------------------------------------------
@pytest.fixture
def small5(tmp_path):
    path = tmp_path / "small5.yaml"
    path.write_text(yaml.safe_dump(SMALL5))
    return str(path)


def _weights_asked(monkeypatch, spec: RunSpec) -> tuple[set, dict]:
    """The weights every plan of an in-process run of ``spec`` was asked with, and its summary."""
    seen = set()
    plan = inprocess.plan_digout

    def recording(request, weights, **options):
        seen.add((weights.alpha, weights.beta))
        return plan(request, weights, **options)

    monkeypatch.setattr(inprocess, "plan_digout", recording)
    return seen, run(spec)


def test_run_spec_weights_seconds_plans_with_the_kinematics_seconds(monkeypatch, small5):
    spec = RunSpec(map=small5, robots=12, hours=0.1, rho0=2.0, policy="fixed", weights="seconds")
    seen, summary = _weights_asked(monkeypatch, spec)
    expected = plan_weights("seconds", load_floor(small5))
    assert seen == {(expected["alpha"], expected["beta"])}
    assert summary["config"]["weights"] == "seconds" and summary["config"]["plan_weights"] == expected
    # a --sim change of the kinematics changes the weights
    seen, _ = _weights_asked(monkeypatch, dataclasses.replace(spec, sim={"turn_s": 3.0}))
    (turned,) = seen
    assert turned == pytest.approx((expected["alpha"] + 1.0, expected["beta"] + 1.0))
    seen, summary = _weights_asked(monkeypatch, dataclasses.replace(spec, weights="count"))
    assert seen == {(1.0, 1.0)} and summary["config"]["plan_weights"] == {"alpha": 1.0, "beta": 1.0}
    with pytest.raises(ValueError, match=r"RunSpec.weights: must be one of count, seconds, got 'minutes'"):
        run(dataclasses.replace(spec, weights="minutes"))


def test_runs_saved_before_weights_existed_are_count_runs():
    spec = RunSpec(hours=0.1, seed=2)
    assert spec.weights == "count"
    config = saved_config(spec)  # what run() saves
    older = {k: v for k, v in config.items() if k != "weights"}  # saved before the field
    assert study.saved_matches({"config": older}, spec)
    assert study.saved_matches({"config": config}, spec)
    assert not study.saved_matches({"config": older}, dataclasses.replace(spec, weights="seconds"))


# --- fc-run --weights ------------------------------------------------------------------------
def test_fc_run_accepts_count_and_seconds_and_refuses_other_weights(capsys):
    assert fc_run.parse_args([]).weights == "count"
    assert fc_run.parse_args(["--weights", "seconds"]).weights == "seconds"
    with pytest.raises(SystemExit) as stop:
        fc_run.parse_args(["--weights", "minutes"])
    assert stop.value.code == 2
    assert "argument --weights: invalid choice: 'minutes' (choose from 'count', 'seconds')" in capsys.readouterr().err


def test_fc_run_sets_the_planners_alpha_and_beta_at_start(tmp_path, capsys):
    graph, config = fc_run.build_graph(fc_run.parse_args(["--weights", "seconds", "--gamma", "5"]), tmp_path)
    planner = next(n for n in graph.nodes if n.name == "planner_node")
    expected = plan_weights("seconds", load_floor("MAP1"))
    assert planner.params == {**expected, "gamma": 5.0}
    command = planner.command()
    assert f"alpha:={expected['alpha']!r}" in command and f"beta:={expected['beta']!r}" in command
    assert config["weights"] == "seconds" and config["plan_weights"] == expected
    # the map's gamma range is in counts: said, not refused
    assert "gamma's initial value 5 and range [0.5, 5.5] are the map's" in capsys.readouterr().err
    graph, config = fc_run.build_graph(fc_run.parse_args([]), tmp_path)
    planner = next(n for n in graph.nodes if n.name == "planner_node")
    assert planner.params["alpha"] == planner.params["beta"] == 1.0 and config["weights"] == "count"
    assert capsys.readouterr().err == ""


def test_fc_run_refuses_seconds_the_planner_would_refuse(tmp_path):
    doc = copy.deepcopy(GOOD)
    doc["cell_m"] = 10.0  # one SLIDE: 10 / 1.5 + 1.5 + 2 = 10.2 s, over the planner's alpha range [0, 10]
    path = tmp_path / "huge.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match=r"planner_node \(--weights seconds\): alpha must be in \[0.0, 10.0\]"):
        fc_run.build_graph(fc_run.parse_args(["--map", str(path), "--weights", "seconds"]), tmp_path)
    with pytest.raises(ValueError, match="--weights seconds: .*NO_SUCH_MAP"):
        fc_run.build_graph(fc_run.parse_args(["--map", "NO_SUCH_MAP", "--weights", "seconds"]), tmp_path)
