"""The multi-robot model (``max_lifted >= 2``) against an exhaustive search of
its atomic actions.

The reference shares no code with planner_node: a plain Dijkstra over
(occupied cells, target cell, lifted cells) with LIFT, SLIDE, LOWER and DIG
applied literally, at most ``max_lifted`` pods lifted at once.
"""

import random

import pytest
from helpers.reference_planner import check_steps, dense_request, neighbours, random_case, replay, uniform_cost

from fc_digout.plan import FREE, CostWeights, PlanStatus
from fc_sim_node.digout import check_plan
from planner_node import multilift
from planner_node.block import block_of
from planner_node.cli import parse_grid
from planner_node.multilift import lower_bound
from planner_node.search import MAX_LIFTED, plan_digout, plan_with_bound


def atomic_moves(state, rows, cols, boundary, w, max_lifted):
    """Successors ``(cost, state)`` of one atomic action."""
    occupied, target, lifted = state
    if len(lifted) < max_lifted:
        for cell in occupied - lifted:
            yield w.beta, (occupied, target, lifted | {cell})  # LIFT
    for cell in lifted:
        yield 0.0, (occupied, target, lifted - {cell})  # LOWER
        for nb in neighbours(cell, rows, cols):  # SLIDE
            if nb not in occupied:
                yield w.alpha, ((occupied - {cell}) | {nb}, nb if cell == target else target,
                                (lifted - {cell}) | {nb})
        if cell in boundary and cell != target:  # DIG
            yield w.gamma, (occupied - {cell}, target, lifted - {cell})


def reference_cost(request, w, max_lifted):
    """Optimal plan cost of the multi-robot model by uniform-cost search."""
    rows, cols = request.rows, request.cols
    boundary = {c for c, b in enumerate(request.boundary_mask()) if b}
    start = (frozenset(i for i, p in enumerate(request.occupancy) if p != FREE),
             request.occupancy.index(request.target_pod), frozenset())
    return uniform_cost(start, lambda state: atomic_moves(state, rows, cols, boundary, w, max_lifted),
                        lambda state: state[1] in state[2] and state[1] in boundary)


def small_case(seed, payoff=False):
    """A random block of at most 9 cells (the reference's states grow as 3^cells).
    With ``payoff`` its weights are where a second pod in the air can pay:
    lifts dear against slides, digs dearer still."""
    rng = random.Random(seed)
    while True:
        request, w = random_case(rng, max_side=3)
        if request.rows * request.cols <= 9 and (not payoff or min(request.rows, request.cols) > 1):
            break
    if payoff:
        w = CostWeights(rng.choice([0.0, 0.5, 1.0]), rng.choice([3.0, 5.0, 10.0]), rng.choice([20.0, 100.0]))
    return request, w, rng.choice([2, 2, 3, 4])


def lifted_along(request, moves, k):
    """Replay the search's moves; the most pods lifted after any move (<= k)."""
    occupied = {c for c, p in enumerate(request.occupancy) if p != FREE}
    lifted, most = set(), 0
    for kind, u, end in moves:
        if kind == multilift.LOWER:
            lifted.discard(u)
        elif kind == multilift.DIG:
            occupied.discard(u)
            lifted.discard(u)
        else:
            occupied.discard(u)
            occupied.add(end)
            lifted.discard(u)
            lifted.add(end)
        most = max(most, len(lifted))
    return most


@pytest.mark.parametrize("chunk", range(6))
def test_multilift_cost_equals_exhaustive_search(chunk):
    for seed in range(chunk * 40, chunk * 40 + 40):
        request, w, k = small_case(seed, payoff=seed % 2 == 1)
        plan = plan_digout(request, w, max_lifted=k)
        expected = reference_cost(request, w, k)
        assert plan.status == PlanStatus.OK, (seed, plan.reason)
        assert plan.cost == pytest.approx(expected, rel=1e-6, abs=1e-6), (seed, request, w, k)
        assert plan.cost == pytest.approx(w.alpha * plan.n_slide + w.beta * plan.n_lift + w.gamma * plan.n_dig)
        assert plan.cost <= plan_digout(request, w).cost + 1e-9
        replay(request, plan)
        check_steps(plan)


def test_the_exhaustive_cases_include_blocks_where_the_model_pays():
    """Without such blocks the test above would pass with the search off."""
    cheaper = 0
    for seed in range(1, 240, 2):
        request, w, k = small_case(seed, payoff=True)
        cheaper += plan_digout(request, w, max_lifted=k).cost < plan_digout(request, w).cost - 1e-9
    assert cheaper >= 4


def test_the_search_holds_at_most_max_lifted_pods_in_the_air():
    """The cap is the model's: along the plan's moves at most k pods are
    lifted (the step schedule may still run disjoint jobs at once)."""
    found = 0
    for seed in range(1, 200, 2):
        request, w, k = small_case(seed, payoff=True)
        block = block_of(request.rows, request.cols, request.boundary_mask())
        occupied = sum(1 << c for c, p in enumerate(request.occupancy) if p != FREE)
        target = request.occupancy.index(request.target_pod)
        one = plan_digout(request, w).cost
        moves, stopped, _, _ = multilift.search(block, occupied, target, w, k, 10_000, 10**6, one, lambda: "",
                                                None, 1e-6)
        assert stopped == ""
        if moves is not None:
            found += 1
            assert lifted_along(request, moves, k) <= k
            assert moves[-1][0] == multilift.GOAL
    assert found >= 5


def test_one_lifted_reference_is_the_one_lifted_search():
    """The reference with max_lifted 1 is the one-lifted model: it agrees with
    the default search, so the reference itself is checked."""
    for seed in range(60):
        request, w, _ = small_case(seed)
        assert reference_cost(request, w, 1) == pytest.approx(plan_digout(request, w).cost, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("grid, weights, one, multi", [
    ("boundary: E\n.###\nT#.#\n", CostWeights(0.0, 1.0, 100.0), 7.0, 5.0),
    ("boundary: W\n.##\n##T\n", CostWeights(1.0, 5.0, 100.0), 48.0, 33.0),
])
def test_the_issue_examples_are_cheaper_with_two_lifted(grid, weights, one, multi):
    request = parse_grid(grid)
    assert plan_digout(request, weights).cost == one
    plan = plan_digout(request, weights, max_lifted=MAX_LIFTED)
    assert plan.status == PlanStatus.OK and plan.cost == multi
    assert reference_cost(request, weights, MAX_LIFTED) == multi
    replay(request, plan)


def test_heuristic_consistent_across_atomic_actions():
    """h(s) <= cost + h(s') for every atomic action from random states with
    pods lifted, and h(goal) = 0: so h is admissible."""
    rng = random.Random(5)
    checked = 0
    for seed in range(150):
        request, w, k = small_case(seed)
        rows, cols = request.rows, request.cols
        block = block_of(rows, cols, request.boundary_mask())
        boundary = {c for c, b in enumerate(request.boundary_mask()) if b}
        occupied = frozenset(i for i, p in enumerate(request.occupancy) if p != FREE)
        target = request.occupancy.index(request.target_pod)
        lifted = frozenset(c for c in occupied if rng.random() < 0.4)

        def h(state, block=block, w=w):
            occ, t, up = state
            return lower_bound(block, sum(1 << c for c in occ), sum(1 << c for c in up), t, w)

        state = (occupied, target, lifted)
        for cost, nxt in atomic_moves(state, rows, cols, boundary, w, len(lifted) + 1):
            assert h(state) <= cost + h(nxt) + 1e-9, (seed, state, nxt)
            checked += 1
        if target in boundary:
            assert h((occupied, target, lifted | {target})) == 0.0
    assert checked > 500


def test_the_simulator_runs_a_multilift_plan():
    """A plan with two pods lifted at once passes the simulator's replay."""
    request = parse_grid("boundary: E\n.###\nT#.#\n.###\n####\n")
    w = CostWeights(0.0, 1.0, 100.0)
    plan = plan_digout(request, w, max_lifted=3)
    assert plan.cost < plan_digout(request, w).cost and plan.most_lifted() >= 2
    checked = check_plan(request.occupancy, 4, request.boundary_mask(), request.target_pod, plan)
    assert checked.n_dig == plan.n_dig and checked.n_slide == plan.n_slide


def test_budget_stop_keeps_a_plan_no_worse_than_one_lifted():
    request = dense_request()
    w = CostWeights(1.0, 1.0, 20.0)
    single = plan_digout(request, w, max_expansions=300)
    plan, lower = plan_with_bound(request, w, max_expansions=300, max_lifted=3)
    assert plan.status == PlanStatus.BUDGET_EXHAUSTED
    assert "multi-robot search" in plan.reason
    assert plan.cost <= single.cost and lower <= plan.cost
    assert plan.nodes_expanded > single.nodes_expanded
    replay(request, plan)


def test_deterministic():
    request = dense_request(side=5, seed=3)
    w = CostWeights(1.0, 2.0, 6.0)
    a, b = (plan_digout(request, w, max_lifted=2) for _ in range(2))
    assert a.actions == b.actions and a.cost == b.cost


@pytest.mark.parametrize("value", [0, MAX_LIFTED + 1, 2.0, "2", True])
def test_bad_max_lifted_is_a_bad_request(value):
    plan = plan_digout(parse_grid("T.\n..\n"), CostWeights(), max_lifted=value)
    assert plan.status == PlanStatus.BAD_REQUEST and "max_lifted" in plan.reason

