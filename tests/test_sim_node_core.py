"""The simulator node's decisions without ROS: the hold at a sync point
(fc_sim_node.sync), live mode's pacing (fc_sim_node.pacing), the start-up
waits, the aged start and the summary (fc_sim_node.lifecycle)."""

from __future__ import annotations

import dataclasses
import functools
import types

import pytest
from helpers.floors import SMALL
from helpers.planners import greedy_plan

from fc_digout.plan import CostWeights
from fc_sim_node import checkpoint, lifecycle
from fc_sim_node.floor import build_floor
from fc_sim_node.pacing import Pacer
from fc_sim_node.simulation import SimConfig, Simulation
from fc_sim_node.sync import CLOCK_HOLD_S, Facts, SyncHold, SyncTimeout, tuner_name

TUNER = "/esc_tuner_node (/esc/state)"


def _hold(**kw):
    args = {"t_sync": 300.0, "need": 2, "timeout_s": 60.0, "warn_period_s": 10.0, "now_s": 100.0, **kw}
    return SyncHold(**args)


def test_a_hold_is_released_once_the_state_the_subscribers_and_hold_are_all_there():
    hold = _hold()
    assert hold.released(Facts(300.0, 2, False))
    assert hold.released(Facts(300.0 - 1e-7, 3, False)), "a stamp within rounding of the sync point"
    assert not hold.released(Facts(0.0, 2, False))
    assert not hold.released(Facts(300.0, 1, False))
    assert not hold.released(Facts(300.0, 2, True))


def test_a_hold_names_the_first_thing_missing():
    hold = _hold()
    assert hold.why(Facts(0.0, 0, True), TUNER) == f"tuner {TUNER} sent no state for sync point t=300 s"
    assert hold.why(Facts(300.0, 1, True), TUNER) == "/throughput has 1 of its 2 subscribers at sync point t=300 s"
    assert hold.why(Facts(300.0, 2, True), TUNER) == ("parameter hold is true (fc-run waits for a respawned "
                                                      "recorder) at sync point t=300 s")


def test_a_hold_looks_every_clock_hold_warns_every_warn_period_and_times_out():
    hold, missing, asked = _hold(), Facts(0.0, 2, False), []

    def tuner():
        asked.append(1)
        return TUNER

    assert hold.next_look_s == 100.0 + CLOCK_HOLD_S
    warnings = {}
    t = hold.next_look_s
    while t < 160.0:
        warnings[t] = hold.look(t, missing, 10.0, tuner)
        assert hold.next_look_s == pytest.approx(min(t + CLOCK_HOLD_S, 160.0))
        t = hold.next_look_s
    given = {round(t, 6): w for t, w in warnings.items() if w}
    assert list(given) == [110.0, 120.0, 130.0, 140.0, 150.0], "every warn_period_s, not every look"
    assert given[110.0] == f"tuner {TUNER} sent no state for sync point t=300 s, after 10 s"
    assert len(asked) == 5, "the tuner's name is looked up only for a message"
    with pytest.raises(SyncTimeout) as err:
        hold.look(160.0, missing, 10.0, tuner)
    assert err.value.why == f"tuner {TUNER} sent no state for sync point t=300 s"
    assert str(err.value) == f"{err.value.why} within 60 s (sync_timeout_s); stopping the run"


def test_a_short_timeout_is_looked_at_when_it_ends():
    hold = _hold(timeout_s=0.2)
    assert hold.next_look_s == pytest.approx(100.2)
    with pytest.raises(SyncTimeout, match=r"1 of its 2 subscribers .* within 0.2 s"):
        hold.look(100.2, Facts(300.0, 1, False), 10.0, lambda: TUNER)


def test_a_warn_period_changed_during_the_hold_applies_from_the_next_warning():
    hold, missing = _hold(), Facts(300.0, 2, True)
    assert hold.look(110.0, missing, 30.0, lambda: TUNER).endswith("after 10 s")
    assert hold.look(130.0, missing, 30.0, lambda: TUNER) is None
    assert hold.look(140.0, missing, 30.0, lambda: TUNER).endswith("after 40 s")


def test_the_tuner_is_named_by_the_nodes_that_publish_its_state():
    assert tuner_name(["/b/tuner", "/esc_tuner_node", "/b/tuner"]) == "/b/tuner, /esc_tuner_node (/esc/state)"
    assert tuner_name([]) == "/esc/state (no node publishes it now)"


def test_pacing_is_anchored_at_the_first_instant_and_again_after_a_rate_change():
    pacer = Pacer()
    assert pacer.due(10.0, 0.0, 5.0, 0.0) is None, "a fast run is not paced"
    assert pacer.due(10.0, 2.0, 5.0, 4.0) == 8.0   # anchored at wall 5, sim 4: 6 sim s at 2x
    assert pacer.due(20.0, 2.0, 99.0, 10.0) == 13.0, "the anchor stays"
    pacer.reanchor()
    assert pacer.due(20.0, 10.0, 50.0, 10.0) == 51.0


def test_waits_go_in_turn_each_within_its_timeout():
    now, ready, done = [0.0], {"a": False, "b": False}, []
    waits = lifecycle.Waits(5.0, lambda: now[0])
    waits.add(lambda: ready["a"], RuntimeError("a missing"), then=lambda: done.append("a"))
    waits.add(lambda: ready["b"], RuntimeError("b missing"))
    assert not waits.poll()
    now[0] = 4.0
    ready["a"] = True
    assert not waits.poll() and done == ["a"]
    now[0] = 8.0   # 4 s after b's wait began, 8 after the first poll
    assert not waits.poll()
    now[0] = 9.5
    with pytest.raises(RuntimeError, match="b missing"):
        waits.poll()
    ready["b"] = True
    assert waits.poll()


def test_incomplete_says_where_and_by_what_a_run_stopped():
    assert lifecycle.incomplete(120.0, 3600.0, False, "SIGINT") == (
        "stopped by SIGINT at t=120 s, before the end of the run (duration_s 3600): the run is incomplete")
    assert lifecycle.incomplete(120.0, 3600.0, False, "").startswith("stopped at t=120 s")
    assert lifecycle.incomplete(3600.0, 3600.0, True, "SIGINT") is None
    assert lifecycle.incomplete(120.0, 0.0, False, "SIGINT") is None, "a run until stopped is never incomplete"


def test_a_resumed_node_takes_what_the_tuner_applied_on_it_at_that_sync_point():
    def param(node, name, value, ok=True):
        return types.SimpleNamespace(node=node, name=name, applied_raw=value, set_ok=ok)

    state = [param("/fc_sim_node", "rho", 3.5), param("/planner_node", "gamma", 4.0),
             param("fc_sim_node", "x", 1.0), param("/fc_sim_node", "y", 2.0, ok=False)]
    assert lifecycle.applied_on("fc_sim_node", 300.0 - 1e-7, state, 300.0) == {"rho": 3.5, "x": 1.0}
    assert lifecycle.applied_on("fc_sim_node", 0.0, state, 300.0) == {}, "a state of another sync point"


PLANNER = functools.partial(greedy_plan, weights=CostWeights(gamma=2.0))


@pytest.fixture
def small():
    return build_floor(SMALL, "small.yaml")


def _sim(floor, **fields):
    return Simulation(floor, SimConfig(**{"robots": 10, "seed": 3, "rho": 2.0, "aging_s": 0.0, **fields}), PLANNER)


def test_the_summary_adds_what_the_node_knows(tmp_path, small):
    sim = _sim(small)
    sim.run_until(120.0)
    s = lifecycle.summary(sim, "r1", 2, 1.5, None, {})
    assert {k: s[k] for k in ("run_id", "planner_timeouts", "run_wall_s")} == {"run_id": "r1", "planner_timeouts": 2,
                                                                              "run_wall_s": 1.5}
    assert "incomplete" not in s and "other_runs_ignored" not in s and s["completed"] == sim.summary()["completed"]
    s = lifecycle.summary(sim, "r1", 0, 1.5, "stopped", {"other": 3})
    assert s["incomplete"] == "stopped" and s["other_runs_ignored"] == {"other": 3}


def test_an_aged_floor_starts_at_the_runs_rho_and_refuses_another_config(tmp_path, small):
    path, settings = tmp_path / "aged.ckpt", {"map": "small"}
    checkpoint.save(path, _sim(small), settings, {})
    config = dataclasses.replace(_sim(small).cfg, rho=3.0)
    sim, aged_rho = lifecycle.from_aged_floor(path, small, config, PLANNER, settings)
    assert (aged_rho, sim.rho) == (2.0, 3.0)
    with pytest.raises(lifecycle.CannotStart, match=r"aged with seed=3, this run has 4"):
        lifecycle.from_aged_floor(path, small, dataclasses.replace(config, seed=4), PLANNER, settings)
    with pytest.raises(lifecycle.CannotStart, match=r"^cannot start from the aged floor: .*map="):
        lifecycle.from_aged_floor(path, small, config, PLANNER, {"map": "other"})


def test_a_checkpoint_resumes_with_the_nodes_state_and_refuses_a_damaged_window(tmp_path, small):
    path, run = tmp_path / "run.ckpt", {"duration_s": 600.0}
    sim = _sim(small)
    sim.run_until(60.0)
    lifecycle.save(path, sim, run, {"next_clock": 61.0, "next_sync": 300.0, "next_view": None}, 4, ["AAE="])
    resumed = lifecycle.resume(path, small, PLANNER, run)
    assert (resumed.loop, resumed.planner_timeouts, resumed.sent) == (
        {"next_clock": 61.0, "next_sync": 300.0, "next_view": None}, 4, ["AAE="])
    assert resumed.sim.now == sim.now
    with pytest.raises(lifecycle.CannotStart, match=rf"^cannot resume from {path}: .*duration_s"):
        lifecycle.resume(path, small, PLANNER, {"duration_s": 1200.0})
    checkpoint.save(path, sim, run, {"loop": {}, "planner_timeouts": 0, "sent": [1, 2]})
    with pytest.raises(lifecycle.CannotStart, match="saved windows are not a list of strings"):
        lifecycle.resume(path, small, PLANNER, run)
