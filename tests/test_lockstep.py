"""The tuner's step rules (esc_tuner_node.lockstep), without ROS: one step per
update interval, held, measured or applied, as the node and the in-process
mode both take them."""

import math

import pytest

from esc_tuner_node.esc import EscSettings, TunedParameter
from esc_tuner_node.lockstep import MAX_HELD_REPLAY, UpdateSteps
from esc_tuner_node.tuners import make_tuner, tuner_from_dict
from fc_sim_node.schedule import RunSchedule

DT = 300.0


def tuner():
    params = [TunedParameter("planner_node", "gamma", 0.0, 20.0, 8.0, 0.0007)]
    return make_tuner("esc", params, EscSettings(dt_s=DT, warmup_s=0.0, nominal_windows=1))


def windows(t0, t1, per_window=10, width=60.0):
    """Windows of ``width`` s covering [t0, t1], each with ``per_window`` retrievals."""
    n = round((t1 - t0) / width)
    return [{"t_start": t0 + i * width, "t_end": t0 + (i + 1) * width, "completed": per_window} for i in range(n)]


def test_an_interval_closes_only_once_a_window_reaches_its_end():
    steps = UpdateSteps(tuner(), DT, active=True)
    steps.offer(windows(0, 240))
    assert steps.next() is None
    steps.offer(windows(240, 300))
    step = steps.next()
    assert (step.t, step.index, step.y, step.hold_reason) == (300.0, 1, 600.0, "")
    assert step.applies and [s.name for s in step.states] == ["gamma"]
    assert steps.next() is None and steps.t_k == 300.0


def test_an_interval_its_windows_do_not_cover_holds_and_keeps_the_state():
    t = tuner()
    steps = UpdateSteps(t, DT, active=True)
    before = t.states()
    steps.offer(windows(0, 120) + windows(180, 300))  # a window lost
    step = steps.next()
    assert not step.applies and math.isnan(step.y) and step.hold_reason == "missing throughput windows"
    assert "windows cover 240 of 300 s" in step.warning
    assert [s.theta_hat for s in t.states()] == [s.theta_hat for s in before] and t.t_s == 300.0


def test_a_passive_tuner_only_measures():
    t = tuner()
    steps = UpdateSteps(t, DT, active=False)
    steps.offer(windows(0, 300))
    step = steps.next()
    assert (step.y, step.states, step.hold_reason) == (600.0, None, "") and t.t_s == 0.0


def test_an_operators_override_holds_with_the_measurement_kept():
    steps = UpdateSteps(tuner(), DT, active=True)
    steps.offer(windows(0, 300))
    step = steps.next(held_by="/planner_node gamma set to 3 by someone else")
    assert not step.applies and step.y == 600.0 and step.hold_reason.startswith("manual override: /planner_node")


def test_a_step_the_law_refuses_holds_and_is_not_saved():
    steps = UpdateSteps(tuner(), DT, active=True)
    steps.offer(windows(0, 300, per_window=-1))  # a negative throughput: the law refuses it
    step = steps.next()
    assert not step.applies and not step.save and step.hold_reason.startswith("law step refused")


def test_a_long_gap_without_windows_is_skipped_in_one_hold():
    steps = UpdateSteps(tuner(), DT, active=True)
    gap = MAX_HELD_REPLAY + 3
    steps.offer(windows(gap * DT, (gap + 1) * DT))
    skip = steps.next()
    assert (skip.t, skip.index) == (gap * DT, gap) and f"skipped {gap} updates" in skip.hold_reason
    step = steps.next()
    assert (step.t, step.index) == ((gap + 1) * DT, gap + 1) and step.applies


@pytest.mark.parametrize("gap", [1, MAX_HELD_REPLAY])
def test_a_short_gap_holds_each_interval(gap):
    steps = UpdateSteps(tuner(), DT, active=True)
    steps.offer(windows(gap * DT, (gap + 1) * DT))
    held = [steps.next() for _ in range(gap)]
    assert [s.index for s in held] == list(range(1, gap + 1)) and all(s.hold_reason for s in held)
    assert steps.next().applies


def test_a_resumed_tuner_goes_on_from_its_saved_interval():
    t = tuner()
    first = UpdateSteps(t, DT, active=True)
    first.offer(windows(0, 600))
    assert [first.next().index for _ in range(2)] == [1, 2]
    resumed = tuner_from_dict(t.to_dict(), "esc", ["gamma"])
    steps = UpdateSteps(resumed, DT, active=True)
    assert (steps.t_k, steps.index) == (600.0, 2)
    steps.offer(windows(300, 900))  # windows already used are left out, not counted again
    step = steps.next()
    assert (step.t, step.index, step.y) == (900.0, 3, 600.0)


# --- the simulator's side: the instants a run stops at ---------------------------------
def walk(schedule, stop_after=None):
    """(t, view, sync) of every instant to the end, or to ``stop_after`` instants."""
    seen = []
    while not seen or seen[-1][0] < schedule.end_s:
        t = schedule.target()
        due = schedule.reached(t)
        seen.append((t, due.view, due.sync))
        if due.sync is not None:
            schedule.synced()
        if stop_after is not None and len(seen) == stop_after:
            break
    return seen


def test_a_run_stops_at_each_clock_tick_sync_point_and_floor_view():
    seen = walk(RunSchedule(end_s=7.0, clock_period_s=2.0, sync_period_s=3.0, view_period_s=4.0))
    # a floor view is due at the first instant at or past its time (views add no instants of their own)
    assert seen == [(2.0, True, None), (3.0, False, 3.0), (4.0, True, None), (6.0, False, 6.0), (7.0, False, None)]


def test_without_sync_or_view_only_the_clock_and_the_end_count():
    seen = walk(RunSchedule(end_s=5.0, clock_period_s=2.0))
    assert seen == [(2.0, False, None), (4.0, False, None), (5.0, False, None)]


def test_a_schedule_saved_at_a_sync_point_resumes_there():
    whole = walk(RunSchedule(10.0, 1.0, 3.0, 2.0))
    first = RunSchedule(10.0, 1.0, 3.0, 2.0)
    while True:  # up to the second sync point, saved as the node saves it: before synced()
        t = first.target()
        due = first.reached(t)
        if due.sync == 6.0:
            saved = first.to_dict()
            break
        if due.sync is not None:
            first.synced()
    assert saved["next_sync"] == 6.0
    resumed = RunSchedule(10.0, 1.0, 3.0, 2.0, saved=saved)
    assert resumed.target() == 6.0 and resumed.reached(6.0).sync == 6.0  # it waits at the sync point again
    resumed.synced()
    rest = walk(resumed)
    assert rest == [s for s in whole if s[0] > 6.0]
