"""The simulator's model options: unladen robots in the lanes, shuffle helpers,
cell conflicts inside a block, and their validation."""

import pytest
from helpers.floors import DENSE, SMALL
from helpers.sim import EDGE, planner, run_checked

from fc_digout.plan import ActionType
from fc_sim_node import invariants
from fc_sim_node.digout import Move, step_times
from fc_sim_node.fleet import RobotState
from fc_sim_node.floor import build_floor
from fc_sim_node.kinematics import Kinematics
from fc_sim_node.resource import LaneSegment
from fc_sim_node.simulation import SimConfig, Simulation

LIFT, SLIDE, LOWER = ActionType.LIFT, ActionType.SLIDE, ActionType.LOWER
KIN = Kinematics(1.2, 1.5, 1.0, 2.0, 1.5, 1.5)
# Shuffled put-aways happen once no block has a free edge cell: on the edge put-away's floors.


def watch_unladen_in_lanes(sim, t_end):
    """Run to ``t_end`` checking invariants; count event times at which an
    unladen robot (crew or helper on its way) holds a lane segment."""
    seen = 0
    fleet = sim.fleet
    while sim.next_event_time() <= t_end:
        sim.run_until(sim.next_event_time())
        invariants.check(sim)
        seen += any(fleet.state[r] == RobotState.FETCH and type(fleet.hold[r]) is LaneSegment
                    for r in range(fleet.n))
    return seen


@pytest.mark.parametrize("lanes", [True, False])
def test_unladen_robots_use_the_lanes_only_with_the_option(lanes):
    sim = Simulation(build_floor(SMALL, "small.yaml"), SimConfig(robots=20, seed=4, rho=2.0, unladen_in_lanes=lanes),
                     planner(0.0))
    seen = watch_unladen_in_lanes(sim, 1800.0)
    assert sim.summary()["completed"] > 50
    assert (seen > 0) == lanes


@pytest.mark.parametrize("helpers", [True, False])
def test_shuffled_putaways_take_a_helper_robot_only_with_the_option(helpers):
    sim = Simulation(build_floor(DENSE, "dense.yaml"), SimConfig(robots=30, seed=2, rho=3.0, shuffle_helpers=helpers,
                                                                  **EDGE),
                     planner(2.0))
    helped_at_some_time = False
    while sim.next_event_time() <= 3000.0:
        sim.run_until(sim.next_event_time())
        invariants.check(sim)
        helped_at_some_time |= any(type(g).__name__ == "StoreGoal" and g.helper >= 0 for g in sim.fleet.goal)
    s = sim.summary()
    assert s["shuffled_putaways"] > 10
    assert helped_at_some_time == helpers
    if helpers:
        assert s["shuffles_no_idle_helper"] < s["shuffled_putaways"]
    else:
        assert s["shuffles_no_idle_helper"] == 0


def test_a_fleet_with_no_idle_robot_shuffles_without_a_helper():
    sim = Simulation(build_floor(DENSE, "dense.yaml"), SimConfig(robots=40, seed=5, rho=12.0, **EDGE), planner(0.0))
    run_checked(sim, 2400.0)
    s = sim.summary()
    assert s["shuffles_no_idle_helper"] > 0 and s["completed"] > 0


def test_moves_of_one_step_on_a_common_cell_run_one_after_the_other():
    # 3 x 3 block: robot 0 slides a pod 1 -> 0 while robot 1 lifts the pod on 4 and robot 2 the pod on 2.
    slide = Move(SLIDE, 11, 1, 0, 0)
    lift_far = Move(LIFT, 12, 4, 4, 1)
    clash = Move(LIFT, 13, 0, 0, 2)          # needs cell 0, which the slide is entering
    ready = step_times([slide, lift_far, clash], [0.0, 0.0, 0.0], [1, 4, 0], 10.0, KIN, 3)
    assert ready[0] == pytest.approx(10.0 + KIN.slide_s)
    assert ready[1] == pytest.approx(10.0 + KIN.lift_s)            # disjoint cells: at once
    assert ready[2] == pytest.approx(ready[0] + KIN.lift_s)        # waits for the slide


def test_a_crew_robot_ready_later_starts_its_moves_when_it_is_ready():
    crew_cell = [1]
    ready = step_times([Move(LIFT, 11, 1, 1, 0), Move(SLIDE, 11, 1, 0, 0), Move(LOWER, 11, 0, 0, 0)],
                       [25.0], crew_cell, 10.0, KIN, 3)
    assert ready[0] == pytest.approx(25.0 + KIN.lift_s + KIN.slide_s + KIN.lower_s)
    assert crew_cell == [0]


@pytest.mark.parametrize("field, value", [("unladen_in_lanes", 1), ("shuffle_helpers", "yes"),
                                          ("max_plan_failures", 0), ("max_plan_failures", 2.5)])
def test_bad_option_values_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        Simulation(build_floor(SMALL, "small.yaml"), SimConfig(robots=5, **{field: value}), planner(2.0))
