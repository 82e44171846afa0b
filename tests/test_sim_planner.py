"""The greedy test planner (tests/helpers/planners.py) plans legally and as its weights say."""

from __future__ import annotations

from helpers.planners import greedy_plan

from fc_digout.plan import FREE, Action, ActionType, CostWeights, DigoutRequest


def test_greedy_plan_digs_when_digging_is_cheap_and_slides_when_not():
    # 3x3, target 4 in the centre, top-right corner free: the way out is through pod 1 (top
    # middle), which can either be dug or slid aside into the free corner.
    occ = tuple([0, 1, FREE, 3, 4, 5, 6, 7, 8])
    req = DigoutRequest(3, 3, occ, 4)
    cheap = greedy_plan(req, CostWeights(gamma=0.0))
    dear = greedy_plan(req, CostWeights(gamma=100.0))
    assert (cheap.n_dig, cheap.n_slide) == (1, 1)  # pod 1 dug, then the target slid out
    assert (dear.n_dig, dear.n_slide) == (0, 2)  # pod 1 slid aside, then the target
    assert dear.actions[1] == Action(ActionType.SLIDE, pod=1, src=1, dst=2, robot=0, step=1)
    assert cheap.actions[-1].pod == 4 and dear.actions[-1].pod == 4
