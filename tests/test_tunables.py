"""The registry of tunable parameters (fc_tunables): every reader takes each
parameter's owner, range and theta_0 from its one row, and a third parameter
(alpha) is tuned through that row and its owner's setter alone."""

import dataclasses

import pytest
import yaml
from helpers.floors import GOOD

from esc_tuner_node.params import PARAMS as ESC_PARAMS
from esc_tuner_node.params import tuned_specs
from esc_tuner_node.tuned import DEFAULT_TUNED, builtin_parameters, builtin_ranges
from fc_harness import inprocess
from fc_harness import run as fc_run
from fc_harness.inprocess import RunSpec
from fc_sim_node.floor import FloorError, build_floor
from fc_sim_node.params import PARAMS as SIM_PARAMS
from fc_sim_node.simulation import SimConfig, Simulation
from fc_tunables import TUNABLES, Tunable
from planner_node.node import PARAMS as PLANNER_PARAMS

OWNER_PARAMS = {"planner_node": PLANNER_PARAMS, "fc_sim_node": SIM_PARAMS}


@pytest.mark.parametrize("name", sorted(TUNABLES))
def test_each_owner_declares_its_tunable_from_the_row(name):
    t = TUNABLES[name]
    (spec,) = [s for s in OWNER_PARAMS[t.owner] if s.name == name]
    assert (spec.default, spec.lower, spec.upper, spec.description, spec.read_only) == \
        (t.default, *t.accepted, t.description, False)


@pytest.mark.parametrize("name", sorted(TUNABLES))
def test_the_tuners_defaults_for_a_tunable_come_from_the_row(name):
    t = TUNABLES[name]
    specs = {s.name: s.default for s in tuned_specs(name, 2)}
    assert (specs[f"{name}.node"], specs[f"{name}.lower"], specs[f"{name}.upper"]) == (t.owner, *t.tuning)
    assert (specs[f"{name}.initial"], specs[f"{name}.omega"], specs[f"{name}.integer"]) == \
        (t.default, t.omega, t.integer)
    (tuned,) = [s for s in ESC_PARAMS if s.name == "tuned"]
    assert tuned.default == list(DEFAULT_TUNED)


def test_two_parameter_frequencies_are_distinct():
    omegas = [t.omega for t in TUNABLES.values()]
    assert len(set(omegas)) == len(omegas)


def test_a_row_that_contradicts_itself_is_refused():
    gamma = TUNABLES["gamma"]
    with pytest.raises(ValueError, match=r"tuning range \[0, 30\] must be non-empty and inside \[0, 20\]"):
        dataclasses.replace(gamma, tuning=(0.0, 30.0))
    with pytest.raises(ValueError, match="give initial or initial_fraction"):
        dataclasses.replace(gamma, initial=3.0)
    with pytest.raises(ValueError, match=r"theta_0 12 is outside \[0.5, 5\]"):
        Tunable("x", "n", "", (0.0, 20.0), (0.5, 5.0), 0.001, initial=12.0)


def test_ranges_beyond_what_the_owner_accepts_are_refused_everywhere():
    with pytest.raises(ValueError, match=r"range of gamma \[0, 40\] goes beyond what planner_node accepts"):
        builtin_ranges({"gamma": (0.0, 40.0)})
    doc = {**GOOD, "tuning": {"alpha": [0, 12]}}
    with pytest.raises(FloorError, match=r"tuning.alpha\[1\]: 12 outside \[0, 10\]"):
        build_floor(doc, "tiny.yaml")


def test_the_simulator_sets_only_the_tunables_it_owns():
    sim = Simulation(build_floor(GOOD, "tiny.yaml"), SimConfig(robots=2, seed=1), lambda request: None)
    sim.set_parameter("rho", 3.0)
    assert sim.rho == sim.parameter("rho") == 3.0
    with pytest.raises(KeyError, match="owns no tunable parameter 'gamma'"):
        sim.set_parameter("gamma", 3.0)
    owned = {n for n, t in TUNABLES.items() if t.owner == "fc_sim_node"}
    for name in owned:  # every simulator-owned row has a getter and a setter
        sim.set_parameter(name, TUNABLES[name].default)
        assert sim.parameter(name) == TUNABLES[name].default


def test_alpha_is_tuned_in_process_through_the_planners_weights(tmp_path, monkeypatch):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    asked = []
    plan = inprocess.plan_digout

    def recording(request, weights, **kw):
        asked.append(weights.alpha)
        return plan(request, weights, **kw)

    monkeypatch.setattr(inprocess, "plan_digout", recording)
    summary = inprocess.run(RunSpec(map=str(path), robots=6, hours=1.0, tuned=("alpha", "gamma"),
                                    esc={"warmup_s": 0.0}))
    applied = [u["parameters"]["alpha"]["applied_raw"] for u in summary["esc_updates"]]
    assert summary["config"]["ranges"]["alpha"] == list(TUNABLES["alpha"].tuning)
    assert len(set(applied)) > 1, "the dither moves alpha"
    assert asked[0] == 1.0  # the start: count weights
    assert set(asked) - {1.0}, "the planner plans with the alphas the tuner applies"
    assert set(asked) <= set(applied) | {1.0}


def test_fc_run_starts_a_tuned_alpha_at_the_planners_weight(tmp_path):
    args = fc_run.parse_args(["--tuned", "alpha,gamma", "--weights", "seconds"])
    graph, config = fc_run.build_graph(args, tmp_path)
    planner = {n.name: n for n in graph.nodes}["planner_node"].params
    assert config["esc"]["alpha.initial"] == planner["alpha"] > 1.0
    (alpha,) = builtin_parameters(["alpha"], {"alpha": planner["alpha"]})
    assert alpha.node == "planner_node"
