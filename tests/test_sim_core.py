"""Simulation behaviour on small floors with the test-local greedy planner."""

import functools
import json
import math
import random

import pytest
from helpers.floors import SMALL
from helpers.planners import failing_planner
from helpers.sim import planner, run_checked

from fc_digout.plan import CostWeights, Plan, PlanStatus
from fc_sim_node import invariants
from fc_sim_node.events import EventKind
from fc_sim_node.floor import FloorError, build_floor, load_floor
from fc_sim_node.simulation import STATE_NAMES, SimConfig, Simulation, rq4_events
from planner_node.search import plan_digout


def small_floor():
    return build_floor(SMALL, "small.yaml")




@pytest.mark.parametrize("seed", [1, 2, 3])
def test_invariants_hold_at_every_event_in_randomized_runs(seed):
    rng = random.Random(seed)
    cfg = SimConfig(robots=rng.randint(5, 40), seed=seed, rho=rng.choice([0.5, 1, 2, 4]),
                    events=[{"t_s": 600.0, "kind": "logout", "fraction": 0.5}, {"t_s": 1200.0, "kind": "login"}])
    sim = Simulation(small_floor(), cfg, planner(rng.choice([0.0, 2.0, 50.0])))
    run_checked(sim, 1800.0)
    s = sim.summary()
    assert s["completed"] > 0
    # every request issued is served, still queued, or was cancelled by the logout
    assert s["requests_pending"] <= sum(st.requests_queued for st in sim.station_states())


def test_invariants_hold_through_repeated_logouts_of_every_station():
    events = [{"t_s": 300.0 * k, "kind": "logout" if k % 2 else "login", "fraction": 1.0 if k % 4 == 3 else 0.5}
              for k in range(1, 12)]
    sim = Simulation(small_floor(), SimConfig(robots=30, seed=9, rho=3, events=events), planner(1.0))
    run_checked(sim, 3600.0)
    s = sim.summary()
    assert s["requests_redirected"] > 0 and s["requests_cancelled"] > 0
    assert s["completed"] > 50


def test_same_seed_same_summary_and_windows():
    def run(seed):
        sim = Simulation(load_floor("MAP1"), SimConfig(robots=150, seed=seed, rho=2), planner(2.0))
        reports = sim.run_until(1200.0)
        s = sim.summary()
        s.pop("planner_ms")
        return s, [r.completed for r in reports]

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_windows_cover_time_and_add_up():
    sim = Simulation(small_floor(), SimConfig(robots=20, seed=1, rho=2, window_s=60.0), planner(2.0))
    reports = sim.run_until(600.0)
    reports += sim.run_until(600.0)
    assert [r.t_start for r in reports] == [60.0 * k for k in range(10)]
    assert sum(r.completed for r in reports) == sim.summary()["completed"]
    for r in reports:
        assert sum(r.station_completed) == r.completed
        assert sum(r.robot_state_counts) == 20 and r.robot_state_names == list(STATE_NAMES)
        assert 0.0 <= r.station_utilisation <= 1.0 and 0.0 <= r.lane_occupancy <= 1.0
        assert (r.completed == 0) == math.isnan(r.mean_retrieval_time_s)
    json.dumps(sim.summary(), allow_nan=False)


def test_littles_law_between_queue_lengths_and_waits():
    sim = Simulation(load_floor("MAP1"), SimConfig(robots=300, seed=3, rho=2), planner(2.0))
    sim.run_until(7200.0)
    s = sim.summary()
    lam = s["completed"] / s["sim_s"]
    assert s["mean_requests_outstanding"] == pytest.approx(lam * s["mean_retrieval_time_s"], rel=0.05)


def test_throughput_never_exceeds_pick_capacity():
    floor = load_floor("MAP1")
    sim = Simulation(floor, SimConfig(robots=300, seed=2, rho=6), planner(2.0))
    reports = sim.run_until(3600.0)
    # each presentation takes a gamma-distributed pick; stations pick one pod at a time
    cap_per_hour = len(floor.stations) * 3600.0 / floor.pick_time_s
    assert sim.summary()["rate_per_hour"] <= cap_per_hour
    assert all(r.station_utilisation <= 1.0 for r in reports)
    for st in sim.station_states():
        assert st.utilisation <= 1.0


def test_rho_sets_the_queue_limit():
    sim = Simulation(small_floor(), SimConfig(robots=10, seed=1, rho=1.0), planner(2.0))
    assert sim.queue_limit == 2
    sim.set_rho(2.6)
    assert sim.rho == 2.6 and sim.queue_limit == 5
    sim.set_rho(0.1)
    assert sim.queue_limit == 1
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError):
            sim.set_rho(bad)
    sim.run_until(300.0)
    assert all(s.requests_queued <= 5 for s in sim.station_states())


def test_bad_config_is_refused():
    with pytest.raises(FloorError, match="robots"):
        Simulation(small_floor(), SimConfig(robots=100_000), planner(2.0))
    with pytest.raises(ValueError):
        Simulation(small_floor(), SimConfig(robots=5, window_s=0.0), planner(2.0))
    with pytest.raises(ValueError):
        Simulation(small_floor(), SimConfig(robots=5, events=[{"kind": "explode"}]), planner(2.0))


def test_failing_planners_never_stall_the_floor():
    sim = Simulation(small_floor(), SimConfig(robots=20, seed=1, rho=2), failing_planner())
    run_checked(sim, 1800.0)
    s = sim.summary()
    assert s["completed"] > 20
    assert set(s["planner_failures"]) >= {"NO_PLAN", "EXCEPTION", "BUDGET_EXHAUSTED"}
    assert "RuntimeError" in s["last_planner_exception"]


@pytest.mark.parametrize("answer", [None, "OK", Plan(status=99)])
def test_a_planner_answering_garbage_never_stops_the_floor(answer):
    sim = Simulation(small_floor(), SimConfig(robots=10, seed=1, rho=1), lambda request: answer)
    run_checked(sim, 300.0)
    s = sim.summary()
    assert s["planner_failures"]["EXCEPTION"] == s["planner_calls"] > 0
    assert s["last_planner_exception"].startswith(("TypeError", "ValueError"))


def test_planner_that_never_plans_retargets_and_keeps_running():
    sim = Simulation(small_floor(), SimConfig(robots=10, seed=1, rho=1), lambda r: Plan(PlanStatus.NO_PLAN))
    sim.run_until(600.0)
    s = sim.summary()
    assert s["requests_retargeted"] > 0 and s["planner_failures"]["NO_PLAN"] == s["planner_calls"] > 0
    # Only the targets on a boundary cell, which need no plan, are retrieved.
    assert s["plans_started"] == s["direct_lifts"] > 0 and s["digs"] == s["slides"] == 0


def test_logout_stops_service_at_logged_off_stations():
    cfg = SimConfig(robots=40, seed=4, rho=2, events=[{"t_s": 900.0, "kind": "logout", "fraction": 0.5}])
    sim = Simulation(small_floor(), cfg, planner(2.0))
    sim.run_until(900.0)
    before = {s.id: s.served for s in sim.station_states()}
    reports = sim.run_until(2700.0)
    after = sim.station_states()
    off = [s for s in after if not s.online]
    assert len(off) == 2
    for s in off:
        assert s.served <= before[s.id] + 1   # at most the pick under way finishes
        assert s.requests_queued == 0
    assert sum(r.completed for r in reports[-10:]) > 0


def test_set_station_online_and_rq4_draw():
    sim = Simulation(small_floor(), SimConfig(robots=20, seed=1, rho=2), planner(2.0))
    sim.set_station_online("S0", False)
    sim.run_until(600.0)
    assert not sim.station_states()[0].online
    sim.set_station_online("S0", True)
    with pytest.raises(KeyError):
        sim.set_station_online("nope", True)
    times = set()
    for seed in range(5):
        sim = Simulation(small_floor(), SimConfig(robots=5, seed=seed, events=rq4_events(0.5)), planner(2.0))
        scheduled = sim.events.scheduled(EventKind.SCENARIO)
        assert scheduled == sim.event_times_s and len(scheduled) == 1
        times.add(round(scheduled[0], 3))
    assert all(150 * 60 <= t <= 250 * 60 for t in times) and len(times) == 5


def test_floor_snapshot_counts():
    sim = Simulation(small_floor(), SimConfig(robots=12, seed=1), planner(2.0))
    sim.run_until(300.0)
    snap = sim.floor_snapshot()
    floor = sim.floor
    carried = sum(1 for _, _, laden in snap["robots"] if laden)
    assert len(snap["pods"]) + carried == floor.n_pods
    assert len(snap["robots"]) == 12 and len(snap["stations"]) == 4 and len(snap["blocks"]) == 12


def test_gamma_moves_digs_and_slides_with_the_astar_planner():
    def per_retrieval(gamma):
        astar = functools.partial(plan_digout, weights=CostWeights(gamma=gamma), max_expansions=20_000,
                                  time_budget_s=30.0)
        sim = Simulation(load_floor("MAP1"), SimConfig(robots=300, seed=1, rho=2), astar)
        sim.run_until(1800.0)
        s = sim.summary()
        return s["digs_per_retrieval"], s["slides_per_retrieval"]

    low, high = per_retrieval(0.0), per_retrieval(50.0)
    assert low[0] > high[0] and low[1] < high[1]


def test_congested_tiny_floor_makes_progress():
    sim = Simulation(small_floor(), SimConfig(robots=60, seed=5, rho=6, deadlock_timeout_s=30.0), planner(0.0))
    run_checked(sim, 3600.0)
    s = sim.summary()
    assert s["completed"] > 100 and s["deadlock_recoveries"] > 0


@pytest.mark.slow
def test_map2_full_shift_with_astar_runs_to_the_end():
    astar = functools.partial(plan_digout, weights=CostWeights(gamma=4.0), max_expansions=20_000,
                              time_budget_s=60.0)
    sim = Simulation(load_floor("MAP2"), SimConfig(robots=1600, seed=1, rho=3, events=rq4_events(0.5)), astar)
    reports = sim.run_until(8 * 3600.0)
    assert len(reports) == 480 and all(r.completed > 0 for r in reports[10:])
    invariants.check(sim)
    s = sim.summary()
    lam = s["completed"] / s["sim_s"]
    assert s["mean_requests_outstanding"] == pytest.approx(lam * s["mean_retrieval_time_s"], rel=0.05)
    json.dumps(s, allow_nan=False)


def test_targets_on_a_boundary_cell_are_lifted_without_the_planner():
    """The simulator asks the planner only for buried targets; the others get
    the plan the planner would give (test_planner_optimality checks that)."""
    asked = []

    def recording(request):
        asked.append(request)
        return planner(2.0)(request)

    sim = Simulation(small_floor(), SimConfig(robots=20, seed=2, rho=2, aging_s=0.0), recording)  # asked: the run only
    sim.run_until(1800.0)
    s = sim.summary()
    assert s["direct_lifts"] > 0 and s["planner_calls"] == len(asked) > 0
    assert all(not r.boundary_mask()[r.occupancy.index(r.target_pod)] for r in asked)
    # Switched off, the planner is asked for every target; with the A* planner the run is the same.
    astar = functools.partial(plan_digout, weights=CostWeights(gamma=2.0))
    on, off = (Simulation(small_floor(), SimConfig(robots=20, seed=2, rho=2, direct_lifts=lifts), astar)
               for lifts in (True, False))
    assert on.run_until(1800.0) == off.run_until(1800.0)
    assert off.summary()["planner_calls"] == on.summary()["planner_calls"] + on.summary()["direct_lifts"]
    assert off.summary()["direct_lifts"] == 0 < on.summary()["direct_lifts"]
