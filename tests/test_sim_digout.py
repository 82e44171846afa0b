"""The plan checker: legal plans are replayed with a crew, every illegal plan is refused with its reason."""

import pytest

from fc_digout.plan import FREE, Action, ActionType, Plan, PlanStatus
from fc_sim_node.digout import IllegalPlan, Move, check_plan

LIFT, SLIDE, LOWER, DIG = ActionType.LIFT, ActionType.SLIDE, ActionType.LOWER, ActionType.DIG
T = 10
# 3 x 3 block, row 0 south. The target sits in the centre, boxed in by four pods:
#   6 . 14 .  8 .
#   3 12  4 T  5 13
#   0 .  1 11  2 .
OCC = (FREE, 11, FREE, 12, T, 13, FREE, 14, FREE)
EDGE = tuple(k != 4 for k in range(9))
NORTH_ONLY = tuple(k >= 6 for k in range(9))


def plan(*actions):
    """Actions as (type, pod, src, dst), one step each."""
    return Plan(PlanStatus.OK, actions=[Action(t, p, s, d, step=i) for i, (t, p, s, d) in enumerate(actions)])


def check(p, boundary=EDGE):
    return check_plan(OCC, 3, boundary, T, p)


def test_slide_aside_plan_reuses_the_crew_robot():
    checked = check(plan((LIFT, 11, 1, 1), (SLIDE, 11, 1, 0), (LOWER, 11, 0, 0), (LIFT, T, 4, 4), (SLIDE, T, 4, 1)))
    assert checked.crew_cells == [1] and checked.target_crew == 0
    assert (checked.n_dig, checked.n_slide) == (0, 2)
    assert [m for step in checked.steps for m in step][-1] == Move(SLIDE, T, 4, 1, 0)


def test_dig_takes_its_robot_away_and_the_target_gets_a_new_one():
    checked = check(plan((LIFT, 11, 1, 1), (DIG, 11, 1, -1), (LIFT, T, 4, 4), (SLIDE, T, 4, 1)))
    assert checked.crew_cells == [1, 4] and checked.target_crew == 1
    assert (checked.n_dig, checked.n_slide) == (1, 1)


def test_pods_left_lifted_are_lowered_in_a_final_step():
    checked = check(plan((LIFT, 11, 1, 1), (SLIDE, 11, 1, 0), (LIFT, T, 4, 4), (SLIDE, T, 4, 1)))
    assert checked.steps[-1] == [Move(LOWER, 11, 0, 0, 0)]
    assert checked.target_crew == 1


def test_actions_of_one_step_run_together_in_step_order():
    p = Plan(PlanStatus.OK, actions=[
        Action(LIFT, T, 4, 4, step=1), Action(LIFT, 11, 1, 1, step=0), Action(LIFT, 13, 5, 5, step=0),
        Action(SLIDE, 11, 1, 0, step=0), Action(SLIDE, T, 4, 1, step=2)])
    checked = check(p)
    assert [[(m.action, m.pod) for m in step] for step in checked.steps] == [
        [(LIFT, 11), (LIFT, 13), (SLIDE, 11)], [(LIFT, T)], [(SLIDE, T)], [(LOWER, 11), (LOWER, 13)]]


@pytest.mark.parametrize("actions, boundary, reason", [
    ([(LIFT, 11, 9, 9)], EDGE, "LIFT of pod 11 from cell 9: off the block"),
    ([(LIFT, 11, -1, -1)], EDGE, "LIFT of pod 11 from cell -1: off the block"),
    ([(LIFT, 11, 0, 0)], EDGE, "LIFT of pod 11 from cell 0: the pod is not there"),
    ([(LIFT, 11, 1, 1), (LIFT, 11, 1, 1)], EDGE, "LIFT of pod 11: already lifted"),
    ([(SLIDE, 11, 1, 0)], EDGE, "SLIDE of pod 11: not lifted"),
    ([(LOWER, 11, 1, 1)], EDGE, "LOWER of pod 11: not lifted"),
    ([(DIG, 11, 1, -1)], EDGE, "DIG of pod 11: not lifted"),
    ([(LIFT, 11, 1, 1), (SLIDE, 11, 2, 0)], EDGE, "SLIDE of pod 11 from cell 2: the pod is not there"),
    ([(LIFT, 11, 1, 1), (SLIDE, 11, -8, 0)], EDGE, "SLIDE of pod 11 from cell -8: the pod is not there"),
    ([(LIFT, 13, 5, 5), (SLIDE, 13, 5, 9)], EDGE, "SLIDE of pod 13 to cell 9: off the block"),
    ([(LIFT, 11, 1, 1), (SLIDE, 11, 1, 4)], EDGE, "SLIDE of pod 11 to cell 4: not free"),
    ([(LIFT, 11, 1, 1), (SLIDE, 11, 1, 6)], EDGE, "SLIDE of pod 11 from cell 1 to 6: not adjacent"),
    ([(LIFT, 11, 1, 1), (SLIDE, 11, 1, 0), (SLIDE, 11, 0, 0)], EDGE, "to cell 0: not free"),
    ([(LIFT, 11, 1, 1), (DIG, 11, 1, -1)], NORTH_ONLY, "DIG of pod 11 from cell 1: not a boundary cell"),
    ([(LIFT, 11, 1, 1), (SLIDE, 11, 1, 0), (LIFT, T, 4, 4), (SLIDE, T, 4, 1), (DIG, T, 1, -1)], EDGE,
     "DIG of the target pod 10"),
    ([(LIFT, 11, 1, 1), (7, 11, 1, 0)], EDGE, "action type 7 of pod 11: unknown"),
    ([(LIFT, 11, 1, 1), (SLIDE, 11, 1, 0), (LOWER, 11, 0, 0)], EDGE, "ends without the target pod 10 lifted"),
    ([(LIFT, 11, 1, 1), (SLIDE, 11, 1, 0), (LIFT, T, 4, 4), (SLIDE, T, 4, 1), (LOWER, T, 1, 1)], EDGE,
     "ends without the target pod 10 lifted"),
    ([(LIFT, T, 4, 4)], EDGE, "ends with the target pod 10 on inner cell 4"),
    ([], EDGE, "ends without the target pod 10 lifted"),
    # FREE (-1) is no pod: lifting "it" off an empty cell must not pass as a pod at that cell
    ([(LIFT, FREE, 0, 0), (SLIDE, FREE, 0, 2)], EDGE, "LIFT of pod -1: not a pod id"),
    ([(LIFT, 11, 1, 1), (SLIDE, 11, 1.0, 0)], EDGE, "malformed action"),
])
def test_illegal_plans_are_refused_naming_the_action(actions, boundary, reason):
    with pytest.raises(IllegalPlan, match=reason):
        check(plan(*actions), boundary)


def test_actions_that_are_not_actions_are_refused():
    with pytest.raises(IllegalPlan, match="malformed action"):
        check(Plan(PlanStatus.OK, actions=[(LIFT, T, 4, 4)]))


def test_the_block_given_is_not_changed():
    occ = list(OCC)
    check_plan(occ, 3, EDGE, T, plan((LIFT, 11, 1, 1), (DIG, 11, 1, -1), (LIFT, T, 4, 4), (SLIDE, T, 4, 1)))
    assert tuple(occ) == OCC
