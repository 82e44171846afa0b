"""The tuners behind esc_tuner_node's ``method`` (esc_tuner_node.tuners), on an
analytic concave plant, in process, and (one test) as the node."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml
from helpers.floors import GOOD

from esc_tuner_node import bo
from esc_tuner_node.esc import EscSettings, TunedParameter
from esc_tuner_node.tuners import METHODS, make_tuner, tuner_from_dict
from fc_harness.inprocess import RunSpec, run
from fc_tunables import TUNABLES

OPTIMUM = (0.7, 0.3)
ORACLE = {"a": 14.0, "b": 0.5 + 0.3 * 4.5}  # the optimum in raw units
LEARNING = ("esc", "spsa", "bo", "bandit")


def _params(integer=False, b0=2.0):
    return [TunedParameter("n", "a", 0.0, 20.0, 8.0, TUNABLES["gamma"].omega, integer=integer),
            TunedParameter("n", "b", 0.5, 5.0, b0, TUNABLES["rho"].omega)]


def tuner_process(method, **kwargs):
    return make_tuner(method, _params(**kwargs), EscSettings(nominal_windows=1), seed=1, oracle=ORACLE)


def _plant(x, rng, optimum=OPTIMUM):
    """Throughput per hour: peak 1000 at ``optimum``, 1000 (1 - d^2) near it (d the distance in the
    normalised parameters), always positive; noise sd 5."""
    return 1000.0 * math.exp(-sum((xi - o) ** 2 for xi, o in zip(x, optimum))) + rng.normal(0.0, 5.0)


def _drive(tuner, n, rng, optimum=OPTIMUM):
    """``n`` updates on the nominal 300-s schedule; the states after each."""
    trace = []
    for _ in range(n):
        y = _plant([s.applied for s in tuner.states()], rng, optimum)
        trace.append(tuner.update(tuner.t_s + 300.0, y))
    return trace


def _distance(tuner):
    return math.dist([s.theta_hat for s in tuner.states()], OPTIMUM)


@pytest.mark.parametrize("method", LEARNING)
def test_each_learning_method_moves_toward_the_optimum(method):
    tuner = tuner_process(method)
    before = _distance(tuner)
    _drive(tuner, 120, np.random.default_rng(0))
    assert before == pytest.approx(0.302, abs=1e-3)
    assert _distance(tuner) < 0.7 * before


@pytest.mark.parametrize("method", ("fixed", "oracle"))
def test_fixed_and_oracle_stay_put(method):
    tuner = tuner_process(method)
    first = tuner.applied()
    trace = _drive(tuner, 20, np.random.default_rng(0))
    assert all([s.applied_raw for s in states] == first for states in trace)
    assert first == ([8.0, 2.0] if method == "fixed" else [ORACLE["a"], pytest.approx(ORACLE["b"])])


@pytest.mark.parametrize("method", METHODS)
def test_bounds_are_respected_and_integers_rounded(method):
    # The optimum lies outside the box, past the corner theta_0 starts near.
    tuner = tuner_process(method, integer=True, b0=4.9)
    for states in _drive(tuner, 60, np.random.default_rng(0), optimum=(1.5, 1.5)):
        for s in states:
            assert 0.0 <= s.applied <= 1.0 and s.lower <= s.applied_raw <= s.upper
        assert states[0].applied_raw == round(states[0].applied_raw)


def _without_time(d):
    return {**d, "state": {k: v for k, v in d["state"].items() if k != "t_k_s"}}


@pytest.mark.parametrize("method", METHODS)
def test_a_missing_window_holds_and_bad_throughput_is_refused(method):
    tuner = tuner_process(method)
    _drive(tuner, 15, np.random.default_rng(0))
    before = tuner.to_dict()
    theta = [s.theta_hat for s in tuner.states()]
    tuner.hold(tuner.t_s + 300.0)
    assert _without_time(tuner.to_dict()) == _without_time(before)
    assert [s.theta_hat for s in tuner.states()] == theta
    held = tuner.to_dict()
    for bad in (math.nan, math.inf, -1.0):
        with pytest.raises(ValueError):
            tuner.update(tuner.t_s + 300.0, bad)
    assert tuner.to_dict() == held


@pytest.mark.parametrize("method", METHODS)
def test_resume_from_the_state_is_exact(method):
    rng = np.random.default_rng(0)
    tuner = tuner_process(method, integer=True)
    _drive(tuner, 17, rng)  # odd: spsa resumes between the two halves of a pair
    resumed = tuner_from_dict(json.loads(json.dumps(tuner.to_dict())), method, ["a", "b"])
    ys = [900.0 + 10.0 * math.sin(k) for k in range(12)]
    for y in ys:
        t = tuner.t_s + 300.0
        assert resumed.update(t, y) == tuner.update(t, y)


def test_a_state_of_another_method_is_refused():
    state = tuner_process("spsa").to_dict()
    with pytest.raises(ValueError, match="written by method 'spsa', not 'bo'"):
        tuner_from_dict(state, "bo")
    with pytest.raises(ValueError, match="written by method 'esc', not 'spsa'"):
        tuner_from_dict(tuner_process("esc").to_dict(), "spsa")


def test_spsa_perturbation_pairs_alternate():
    tuner = tuner_process("spsa")
    trace = _drive(tuner, 1 + 12, np.random.default_rng(0))[1:]  # the intervals from 600 s: after warm-up
    for plus, minus in zip(trace[0::2], trace[1::2]):
        for p, m in zip(plus, minus):
            assert p.theta_hat == m.theta_hat  # theta moves only once a pair is measured
            assert p.dither == pytest.approx(-m.dither) and abs(p.dither) == pytest.approx(p.amplitude)
    assert trace[1][0].theta_hat != trace[2][0].theta_hat


def test_bo_keeps_a_window_of_the_latest_observations():
    tuner = tuner_process("bo")
    applied = [[s.applied for s in states] for states in _drive(tuner, 2 + bo.WINDOW + 6, np.random.default_rng(0))]
    kept = tuner.observations
    assert len(kept) == bo.WINDOW
    assert [x for x, _ in kept] == applied[-bo.WINDOW - 1:-1]  # each told for the point applied over its period


def test_the_factory_refuses_an_unknown_method_and_oracle_without_values():
    with pytest.raises(ValueError, match="unknown tuning method 'nosuch'; choose from esc, spsa, bo, bandit, fixed, "
                                         "oracle"):
        make_tuner("nosuch", _params())
    with pytest.raises(ValueError, match="missing b"):
        make_tuner("oracle", _params(), oracle={"a": 10.0})
    with pytest.raises(ValueError, match="outside"):
        make_tuner("oracle", _params(), oracle={"a": 30.0, "b": 2.0})


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("map") / "tiny.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    return RunSpec(map=str(path), robots=5, hours=0.1, rho0=1.0, tuned=("rho",),
                   esc={"dt_s": 60.0, "warmup_s": 0.0}, oracle={"rho": 3.0})


def _run(spec):
    summary = run(spec)
    del summary["config"]["wall_s"], summary["sim"]["planner_ms"]  # wall-clock timings
    return summary


@pytest.mark.parametrize("method", METHODS)
def test_an_in_process_run_works_for_every_method(tiny, method):
    summary = _run(dataclasses.replace(tiny, method=method))
    updates = summary["esc_updates"]
    assert len(updates) == 6 and all(u["parameters"]["rho"]["set_ok"] for u in updates)
    rhos = [u["parameters"]["rho"]["applied_raw"] for u in updates]
    assert all(0.5 <= r <= 5.0 for r in rhos)
    if method == "oracle":
        assert set(rhos) == {3.0}
    if method == "esc":
        assert summary == _run(tiny)  # the default


@pytest.mark.ros
def test_the_node_runs_spsa_and_refuses_an_unknown_method(rclpy_context, start_tuner, tmp_path):
    from helpers.tuner_node import Floor

    floor = Floor(rclpy_context)
    try:
        start_tuner(tmp_path / "spsa.json", extra={"method": "spsa"})
        # No warm-up (test_esc_node's command line): the first value set is already theta_0 + c_0 Delta_0.
        floor.spin_until(lambda: abs(floor.gamma() - 8.0) == pytest.approx(2.0)
                         and floor.pub.get_subscription_count() >= 1)
        seen = {floor.gamma()}
        for i in range(1, 5):
            state = floor.step(60.0 * i, 80)
            assert state.parameters[0].set_ok, state.parameters[0].reason
            assert floor.gamma() == pytest.approx(state.parameters[0].applied_raw)
            seen.add(floor.gamma())
        assert len(seen) >= 3  # theta +- c_k Delta: 8 -+ about 2, theta moving
        assert json.loads((tmp_path / "spsa.json").read_text())["method"] == "spsa"
    finally:
        floor.executor.shutdown()
        floor.node.destroy_node()
    bad = start_tuner(tmp_path / "bad.json", extra={"method": "nosuch"})
    out, _ = bad.communicate(timeout=30)
    assert bad.returncode == 2
    assert out.strip().splitlines() == [
        "esc_tuner_node: unknown method 'nosuch'; choose from esc, spsa, bo, bandit, fixed, oracle"]


@pytest.mark.parametrize("method", ["esc", "spsa"])
def test_recenter_moves_the_estimate_to_an_operators_value_and_round_trips(method):
    tuner = tuner_process(method)
    rng = np.random.default_rng(3)
    _drive(tuner, 20, rng)
    states = tuner.recenter("a", 5.0)
    assert states[0].theta_hat == pytest.approx(5.0 / 20.0)
    assert tuner.recenter("b", 99.0)[1].theta_hat == 1.0, "projected onto the range"
    again = tuner_from_dict(json.loads(json.dumps(tuner.to_dict())), method, ["a", "b"])
    assert [s.theta_hat for s in again.states()] == [s.theta_hat for s in tuner.states()]
    with pytest.raises(ValueError, match="'c' is not tuned"):
        tuner.recenter("c", 1.0)
    with pytest.raises(ValueError, match="not finite|finite"):
        tuner.recenter("a", math.nan)


@pytest.mark.parametrize("method", ["bo", "bandit", "fixed", "oracle"])
def test_recenter_is_refused_by_a_tuner_without_a_centre(method):
    tuner = tuner_process(method)
    assert not tuner.recenters
    with pytest.raises(ValueError, match="no estimate to recenter"):
        tuner.recenter("a", 5.0)
