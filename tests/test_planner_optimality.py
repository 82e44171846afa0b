"""The A* digout planner against an exhaustive search of the atomic model.

The reference (tests/helpers/reference_planner.py) shares no code with
planner_node.search: a plain Dijkstra over (occupied cells, target cell,
lifted cell) with the four atomic actions, each applied literally.
"""

import heapq
import itertools
import math
import random

import pytest
from helpers.reference_planner import (
    atomic_moves,
    check_steps,
    dense_request,
    edge_cells,
    random_case,
    reference_cost,
    replay,
)

from fc_digout.plan import (
    FREE,
    Action,
    ActionType,
    CostWeights,
    DigoutRequest,
    PlanStatus,
    direct_lift,
)
from planner_node.block import block_of
from planner_node.search import (
    MAX_EXPANSIONS,
    _obstacle_costs,
    _relevant_cells,
    _schedule,
    heuristic,
    plan_digout,
)


def check_against_reference(seed):
    rng = random.Random(seed)
    request, w = random_case(rng)
    plan = plan_digout(request, w)
    boundary = {c for c, b in enumerate(request.boundary_mask()) if b}
    expected = reference_cost(request.rows, request.cols, list(request.occupancy), request.target_pod,
                              w, boundary)
    assert plan.status == PlanStatus.OK, plan.reason
    assert plan.cost == pytest.approx(expected, rel=1e-6, abs=1e-6), (seed, request, w)
    assert plan.cost == pytest.approx(w.alpha * plan.n_slide + w.beta * plan.n_lift + w.gamma * plan.n_dig)
    assert heuristic(request, w) <= expected + 1e-9
    replay(request, plan)
    check_steps(plan)


@pytest.mark.parametrize("chunk", range(10))
def test_astar_cost_equals_exhaustive_search(chunk):
    for seed in range(chunk * 200, chunk * 200 + 200):
        check_against_reference(seed)


@pytest.mark.slow
def test_astar_cost_equals_exhaustive_search_many():
    for seed in range(2000, 12000):
        check_against_reference(seed)


def job_successors(occupied, target, rows, cols, boundary, w):
    """States one job away (lift, slides, lower or dig), with the job's
    cheapest cost, from the reference's atomic moves."""
    start = (occupied, target, None)
    best = {}
    for lift_cost, lifted in atomic_moves(start, rows, cols, boundary, w):
        dist = {lifted: lift_cost}
        heap = [(lift_cost, 0, lifted)]
        tie = itertools.count(1)
        while heap:
            d, _, state = heapq.heappop(heap)
            for cost, nxt in atomic_moves(state, rows, cols, boundary, w):
                if nxt[2] is None:
                    key = (nxt[0], nxt[1])
                    best[key] = min(best.get(key, math.inf), d + cost)
                elif d + cost < dist.get(nxt, math.inf):
                    dist[nxt] = d + cost
                    heapq.heappush(heap, (d + cost, next(tie), nxt))
    return best


def test_heuristic_consistent_across_jobs():
    rng = random.Random(7)
    checked = 0
    while checked < 300:
        request, w = random_case(rng, max_side=4)
        rows, cols = request.rows, request.cols
        occupied = frozenset(i for i, p in enumerate(request.occupancy) if p != FREE)
        target = request.occupancy.index(request.target_pod)
        h = heuristic(request, w)
        boundary = {c for c, b in enumerate(request.boundary_mask()) if b}
        for (occ, t), cost in job_successors(occupied, target, rows, cols, boundary, w).items():
            occupancy = [FREE] * (rows * cols)
            for cell in occ:
                occupancy[cell] = request.target_pod if cell == t else 1000 + cell
            nxt = DigoutRequest(rows, cols, tuple(occupancy), request.target_pod, request.boundary)
            assert h <= cost + heuristic(nxt, w) + 1e-9, (request, w, occ, t)
        checked += 1


def test_heuristic_consistent_across_jobs_on_5x5_blocks():
    """The same check on larger, denser blocks (interior obstacles at depth 1
    and 2, where the heuristic charges beta + alpha)."""
    rng = random.Random(17)
    for _ in range(30):
        n, density = 25, rng.uniform(0.7, 0.95)
        occupancy = [c if rng.random() < density else FREE for c in range(n)]
        target = rng.choice([6, 7, 8, 11, 12, 13, 16, 17, 18])
        occupancy[target] = target
        def choice():
            return rng.choice([0.0, 0.5, 1.0, 2.0, 20.0, rng.uniform(0, 10)])

        w = CostWeights(choice(), choice(), choice())
        request = DigoutRequest(5, 5, tuple(occupancy), target)
        h = heuristic(request, w)
        occupied = frozenset(c for c, p in enumerate(occupancy) if p != FREE)
        for (occ, t), cost in job_successors(occupied, target, 5, 5, edge_cells(5, 5), w).items():
            nxt = [FREE] * n
            for cell in occ:
                nxt[cell] = target if cell == t else 1000 + cell
            h_next = heuristic(DigoutRequest(5, 5, tuple(nxt), target), w)
            assert h <= cost + h_next + 1e-9, (request, w, occ, t)


def test_heuristic_charges_interior_obstacles_a_slide():
    # 5x5 full, target in the centre: the cheapest walk crosses one interior
    # pod (lift + a slide: beta + alpha) and one boundary pod (lift + the
    # cheaper of a slide and a dig in place), then the target's lift and slides.
    request = DigoutRequest(5, 5, tuple(range(25)), 12)
    assert heuristic(request, CostWeights(1, 1, 0.5)) == 1 + 2 + 2 + 1.5
    assert heuristic(request, CostWeights(1, 1, 4)) == 1 + 2 + 2 + 2
    assert heuristic(request, CostWeights(1, 1, 0.5)) <= plan_digout(request, CostWeights(1, 1, 0.5)).cost


def test_default_budgets_stop_on_expansions_not_time():
    """A search too hard for the defaults stops on the (deterministic)
    expansion budget, not the wall-time guard, and plans the same twice.
    (How far inside the time budget it stops is a benchmark figure:
    bench/bench_planner.py.)"""
    request, w = dense_request(), CostWeights(1, 1, 20)
    first = plan_digout(request, w)
    assert first.status == PlanStatus.BUDGET_EXHAUSTED and "node budget" in first.reason
    assert first.nodes_expanded == MAX_EXPANSIONS
    again = plan_digout(request, w)
    assert again.actions == first.actions and again.nodes_expanded == first.nodes_expanded
    replay(request, first)


def test_target_already_on_boundary_is_one_lift():
    request = DigoutRequest(2, 2, (5, FREE, FREE, FREE), 5)
    plan = plan_digout(request, CostWeights(1, 3, 8))
    assert plan.status == PlanStatus.OK
    assert [(a.type, a.pod, a.src) for a in plan.actions] == [(ActionType.LIFT, 5, 0)]
    assert plan.cost == 3


def test_regimes_on_a_full_block():
    # 5x5 full but two free cells: cheap digs dig, expensive digs slide.
    occupancy = list(range(25))
    occupancy[0] = occupancy[4] = FREE
    request = DigoutRequest(5, 5, tuple(occupancy), 12)
    cheap = plan_digout(request, CostWeights(1, 1, 0.5))
    dear = plan_digout(request, CostWeights(1, 1, 20))
    assert cheap.n_dig >= 1 and dear.n_dig == 0
    replay(request, cheap)
    replay(request, dear)


def test_schedule_runs_disjoint_jobs_at_once():
    lift, slide, lower, dig = ActionType.LIFT, ActionType.SLIDE, ActionType.LOWER, ActionType.DIG
    jobs = [
        [Action(lift, 1, 0, 0), Action(dig, 1, 0, -1)],
        [Action(lift, 2, 3, 3), Action(slide, 2, 3, 4), Action(lower, 2, 4, 4)],
        [Action(lift, 3, 1, 1), Action(slide, 3, 1, 0), Action(lower, 3, 0, 0)],
        [Action(lift, 4, 5, 5), Action(dig, 4, 5, -1)],
    ]
    steps = [(a.pod, a.robot, a.step) for a in _schedule(jobs)]
    by_pod = {}
    for pod, robot, step in steps:
        by_pod.setdefault(pod, []).append((robot, step))
    assert [s for _, s in by_pod[1]] == [0, 1] and [s for _, s in by_pod[2]] == [0, 1, 2]
    assert [s for _, s in by_pod[3]] == [2, 3, 4]  # waits for the dig freeing cell 0
    assert [s for _, s in by_pod[4]] == [0, 1]  # disjoint from all: at once
    assert by_pod[3][0][0] != by_pod[2][0][0]  # robot of pod 2 still busy at step 2
    assert len({r for r, _ in by_pod[1]} | {r for r, _ in by_pod[4]}) == 2


def test_deterministic():
    rng = random.Random(3)
    request, w = random_case(rng)
    first = plan_digout(request, w)
    for _ in range(3):
        again = plan_digout(request, w)
        assert again.actions == first.actions and again.nodes_expanded == first.nodes_expanded


@pytest.mark.parametrize("request_, reason", [
    (DigoutRequest(2, 2, (0, 1, 2), 0), "occupancy has 3 cells"),
    (DigoutRequest(2, 2, (0, 1, 2, 3), 9), "target pod 9"),
    (DigoutRequest(2, 2, (0, 1, 1, 3), 0), "duplicate"),
    (DigoutRequest(2, 2, (0, -5, 2, 3), 0), "pod ids"),
    (DigoutRequest(0, 2, (), 0), "at least 1x1"),
    (DigoutRequest(2, 2, (0, 1, 2, 3), FREE), "target pod -1"),
    (DigoutRequest(2, 2, (0, 1, 2, 3), 0, boundary=(True,)), "boundary has 1"),
    (DigoutRequest(2, 2, (0, 1, 2, 3), 0, weights=CostWeights(-1, 1, 1)), "alpha"),
    (DigoutRequest(2, 2, (0, 1, 2, 3), 0, weights=CostWeights(1, math.nan, 1)), "beta"),
    (DigoutRequest(2, 2, (0, 1, 2, 3), 0, weights=CostWeights(1, 1, math.inf)), "gamma"),
    (DigoutRequest(2, 2, None, 0), "malformed"),
])
def test_bad_requests(request_, reason):
    plan = plan_digout(request_, CostWeights())
    assert plan.status == PlanStatus.BAD_REQUEST and reason in plan.reason
    assert plan.actions == []


def test_bad_budgets_and_weights():
    request = DigoutRequest(1, 1, (0,), 0)
    assert plan_digout(request, CostWeights(), max_expansions=0).status == PlanStatus.BAD_REQUEST
    assert plan_digout(request, CostWeights(), time_budget_s=-1).status == PlanStatus.BAD_REQUEST
    assert plan_digout(request, "fast").status == PlanStatus.BAD_REQUEST


def test_request_weights_override():
    occupancy = list(range(9))
    request = DigoutRequest(3, 3, tuple(occupancy), 4, weights=CostWeights(1, 1, 100))
    plan = plan_digout(request, CostWeights(1, 1, 0))
    assert plan.weights == request.weights and plan.cost == 103


def test_no_boundary_is_no_plan():
    request = DigoutRequest(2, 2, (0, FREE, FREE, FREE), 0, boundary=(False,) * 4)
    plan = plan_digout(request, CostWeights())
    assert plan.status == PlanStatus.NO_PLAN and plan.reason and plan.actions == []




def test_node_budget_returns_best_plan_so_far():
    request, w = dense_request(), CostWeights(1, 1, 20)
    plan = plan_digout(request, w, max_expansions=3)
    assert plan.status == PlanStatus.BUDGET_EXHAUSTED and "node budget" in plan.reason
    assert plan.nodes_expanded == 3
    replay(request, plan)  # always a runnable plan
    assert plan.cost >= plan_digout(request, w).cost


@pytest.mark.parametrize("budget, reason", [
    ({"time_budget_s": 1e-9}, "time budget"),
    ({"cancel": lambda: True}, "cancelled"),
])
def test_time_budget_and_cancel_give_the_first_plan(budget, reason):
    request = dense_request()
    plan = plan_digout(request, CostWeights(1, 1, 20), **budget)
    assert plan.status == PlanStatus.BUDGET_EXHAUSTED and reason in plan.reason
    assert plan.nodes_expanded == 0
    replay(request, plan)
    # The first plan pushes pods aside where that beats digging them: cheaper
    # than the dig-out of the three pods between the centre and the edge
    # (21 + 22 + 23, then the target's lift and three slides).
    assert plan.n_lower >= 1 and plan.cost < 70


def test_first_plan_pushes_pods_aside_when_digging_costs_more():
    """With no expansion at all the plan is the first upper bound: along the
    cheapest route each pod is pushed aside by a chain of one-cell moves
    from the nearest free cell, or dug where that is cheaper."""
    # 4x5 full but (0, 4); target (1, 1). North: pods (0,3), (0,2), (0,1)
    # each move one cell east (3 x (beta + alpha)), then the target slides
    # north: 6 + 2. Every other route needs longer chains or digs.
    occupancy = tuple(FREE if cell == 4 else cell for cell in range(20))
    request = DigoutRequest(4, 5, occupancy, 6)
    plan = plan_digout(request, CostWeights(1, 1, 20), time_budget_s=1e-9)
    assert plan.nodes_expanded == 0 and plan.status == PlanStatus.BUDGET_EXHAUSTED
    assert plan.cost == 8 and plan.n_dig == 0 and plan.n_lower == 3
    assert [(a.pod, a.src, a.dst) for a in plan.actions if a.type == ActionType.SLIDE] == [
        (3, 3, 4), (2, 2, 3), (1, 1, 2), (6, 6, 1)]
    replay(request, plan)
    # Digging (0, 1) in place (beta + gamma = 1.5) beats pushing it aside.
    cheap = plan_digout(request, CostWeights(1, 1, 0.5), time_budget_s=1e-9)
    assert cheap.cost == 3.5 and cheap.n_dig == 1 and cheap.n_lower == 0
    replay(request, cheap)


def test_zero_weights_terminate():
    plan = plan_digout(dense_request(), CostWeights(0, 0, 0))
    assert plan.status == PlanStatus.OK and plan.cost == 0
    replay(dense_request(), plan)


def test_lazy_bounds_hold_off_the_relevant_cells():
    """Freeing a cell outside ``_relevant_cells`` (called as the search calls
    it) leaves the heuristic as it is, and so does then filling a free cell
    outside it; freeing any cell lowers it by at most that cell's weight:
    beta + alpha off the boundary, beta + min(alpha, gamma) on it."""
    rng = random.Random(11)
    for _ in range(150):
        side = rng.choice([5, 6, 7])
        n = side * side
        occupancy = [FREE if rng.random() < 0.15 else c for c in range(n)]
        target = rng.choice([c for c in range(n) if occupancy[c] != FREE])
        w = CostWeights(rng.choice([0.0, 1.0, 2.5]), rng.choice([0.0, 1.0, 3.0]), rng.choice([0.0, 0.5, 20.0]))
        request = DigoutRequest(side, side, tuple(occupancy), target)
        h = heuristic(request, w)
        inner, edge = w.beta + w.alpha, w.beta + min(w.alpha, w.gamma)
        assert _obstacle_costs(w) == (inner, edge)
        occupied = sum(1 << c for c, p in enumerate(occupancy) if p != FREE)
        boundary = request.boundary_mask()
        relevant = _relevant_cells(block_of(side, side, boundary), occupied,
                                   target, w.alpha, edge, h - w.beta + inner)
        for u in range(n):
            if occupancy[u] == FREE or u == target:
                continue
            freed = list(occupancy)
            freed[u] = FREE
            h_child = heuristic(DigoutRequest(side, side, tuple(freed), target), w)
            assert h_child >= h - (edge if boundary[u] else inner) - 1e-9
            if not relevant >> u & 1:
                assert h_child >= h - 1e-9, (request, w, u)
                # Its pod lowered on a free cell off the relevant cells (or dug):
                # h stays exactly h, as the search marks those children.
                for v in [v for v in range(n) if occupancy[v] == FREE and not relevant >> v & 1][:3]:
                    moved = list(freed)
                    moved[v] = occupancy[u]
                    h_moved = heuristic(DigoutRequest(side, side, tuple(moved), target), w)
                    assert abs(h_moved - h) <= 1e-9, (request, w, u, v)
                assert abs(h_child - h) <= 1e-9, (request, w, u)


def test_direct_lift_is_the_plan_of_a_target_on_the_boundary():
    """fc_digout's direct_lift, which the simulator uses instead of asking, is
    what the search plans for a target on a boundary cell, under any weights."""
    rng = random.Random(11)
    checked = 0
    for _ in range(300):
        request, w = random_case(rng)
        cell = request.occupancy.index(request.target_pod)
        lift = direct_lift(request)
        if not request.boundary_mask()[cell]:
            assert lift is None
            continue
        plan = plan_digout(request, w)
        assert lift.status == plan.status == PlanStatus.OK and lift.actions == plan.actions
        checked += 1
    assert checked > 50
    assert direct_lift(DigoutRequest(2, 2, (0, FREE, FREE, FREE), 7)) is None  # not on the block
    for odd in (DigoutRequest(2, 2, (0, FREE, FREE, FREE, FREE), 0),  # occupancy of another length
                DigoutRequest(2, 2, (0, 0, FREE, FREE), 0),  # the target twice
                DigoutRequest(2, 2, (0, FREE, FREE, FREE), 0, (True,)),  # boundary of another length
                DigoutRequest(2, 2, (0, FREE, FREE, FREE), 0, weights=CostWeights(-1.0))):  # its own weights
        assert direct_lift(odd) is None  # the planner answers those
