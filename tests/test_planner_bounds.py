"""The planner is bounded on any input (block size, time, memory) and, when
a budget stops it, returns its best plan with a proven bound."""

import heapq
import math
import random
import tracemalloc
from types import SimpleNamespace

import pytest
from helpers.reference_planner import dense_request, random_case, reference_cost, replay

import planner_node.search as search
from fc_digout.plan import FREE, CostWeights, DigoutRequest, PlanStatus
from planner_node.search import MAX_CELLS, plan_digout, plan_with_bound


def block(rows, cols, free=(), target=0):
    """A full ``rows x cols`` block but the ``free`` cells; pod ids are cell indices."""
    occupancy = tuple(FREE if cell in free else cell for cell in range(rows * cols))
    return DigoutRequest(rows, cols, occupancy, target)


@pytest.mark.source
def test_block_over_the_limit_is_refused_before_any_setup(monkeypatch):
    request = block(100, 100)
    monkeypatch.setattr(search, "block_of", lambda *a: pytest.fail("geometry built for a refused block"))
    tracemalloc.start()
    plan, lower = plan_with_bound(request, CostWeights())
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert plan.status == PlanStatus.BAD_REQUEST and plan.actions == [] and lower != lower  # nan
    assert "100x100 has 10000 cells" in plan.reason and str(MAX_CELLS) in plan.reason
    assert peak < 100_000  # bytes: nothing sized by the block


@pytest.mark.parametrize("rows, cols, refused", [(20, 20, False), (1, 400, False), (20, 21, True), (1, 401, True)])
def test_limit_is_on_the_cell_count(rows, cols, refused):
    request = block(rows, cols, free=range(1, rows * cols))  # the target alone, on the edge
    plan = plan_digout(request, CostWeights())
    assert (plan.status == PlanStatus.BAD_REQUEST) == refused, plan.reason
    if not refused:
        assert plan.status == PlanStatus.OK and plan.cost == 1.0


def test_just_under_the_limit_with_a_tiny_time_budget_gives_a_plan():
    """A full 20x20 block, target in the middle: the set-up is bounded and
    the search stops on the clock with the first plan, instead of running on."""
    request = block(20, 20, target=210)
    plan, lower = plan_with_bound(request, CostWeights(1, 1, 20), time_budget_s=1e-6)
    assert plan.status == PlanStatus.BUDGET_EXHAUSTED and "time budget" in plan.reason
    assert plan.nodes_expanded == 0 and 0 < lower <= plan.cost
    replay(request, plan)


class JumpingClock:
    """``perf_counter`` that stands still, then jumps an hour on call ``jump_at``."""

    def __init__(self, jump_at):
        self.calls, self.jump_at = 0, jump_at

    def perf_counter(self):
        self.calls += 1
        return 0.0 if self.calls < self.jump_at else 3600.0


def layers_calls(monkeypatch, jump_at, request, w):
    """Calls of ``free_layers`` (one per pod tried) in a one-expansion search
    whose clock jumps on call ``jump_at``, and the plan."""
    calls = []
    real = search.free_layers
    monkeypatch.setattr(search, "free_layers", lambda *a: calls.append(1) or real(*a))
    monkeypatch.setattr(search, "time", JumpingClock(jump_at))
    plan = plan_digout(request, w, max_expansions=1, time_budget_s=1.0)
    return len(calls), plan


@pytest.mark.source
def test_time_budget_is_checked_within_an_expansion(monkeypatch):
    """Structure, not speed: a clock running out during the first expansion
    stops it between pods, so it does less work than a whole expansion."""
    request, w = dense_request(), CostWeights(1, 1, 20)
    whole, plan = layers_calls(monkeypatch, 10**9, request, w)
    assert plan.nodes_expanded == 1
    cut, plan = layers_calls(monkeypatch, 5, request, w)  # a few clock reads into the search
    assert plan.status == PlanStatus.BUDGET_EXHAUSTED and "time budget" in plan.reason
    assert plan.nodes_expanded == 1 and cut < whole
    replay(request, plan)


def test_state_budget_bounds_memory():
    """A 20x20 block with a free cell in ten: one expansion queues more
    states than the budget allows for a few expansions, so the search stops
    on states, not expansions, and still returns a runnable plan."""
    rng = random.Random(1)
    free = {cell for cell in range(400) if rng.random() < 0.1} - {210}
    request = block(20, 20, free=free, target=210)
    plan = plan_digout(request, CostWeights(1, 1, 20), max_expansions=3)
    cap = search._STATES_PER_EXPANSION * 3
    assert plan.status == PlanStatus.BUDGET_EXHAUSTED and f"state budget of {cap}" in plan.reason
    assert plan.nodes_expanded < 3
    replay(request, plan)


def check_bound(request, w, max_expansions):
    """A budget-stopped plan is runnable and its lower bound is below the
    exhaustive optimum; the reason states the same bound."""
    plan, lower = plan_with_bound(request, w, max_expansions=max_expansions)
    optimum = reference_cost(request.rows, request.cols, list(request.occupancy), request.target_pod, w,
                             {c for c, b in enumerate(request.boundary_mask()) if b})
    tolerance = 1e-6 * (1 + max(w.alpha, w.beta, w.gamma))
    assert lower <= optimum + tolerance <= plan.cost + 2 * tolerance, (request, w, max_expansions)
    if plan.status == PlanStatus.OK:
        assert lower == plan.cost
        return False
    assert plan.status == PlanStatus.BUDGET_EXHAUSTED and f"optimum >= {lower:.6g}" in plan.reason
    if lower > 0:
        assert f"cost {plan.cost:.6g} <= {plan.cost / lower:.4g} x optimum" in plan.reason
    replay(request, plan)
    return True


def test_bounds_of_stopped_searches_hold_against_exhaustive_optima():
    rng = random.Random(5)
    stopped = 0
    for _ in range(600):
        request, w = random_case(rng)
        stopped += check_bound(request, w, rng.choice([1, 2, 3, 4]))
    assert stopped > 30  # the budgets did stop many of them


def test_dive_beats_the_first_plan():
    """On a hard 8x8 block (A* cannot finish in the default budget) the
    dive in the second half of the budget finds a plan cheaper than the
    first plan (pods pushed aside or dug) that a budget of one expansion
    returns, and the bound says how far it is."""
    request, w = dense_request(), CostWeights(1, 1, 20)
    first = plan_digout(request, w, max_expansions=1)
    plan, lower = plan_with_bound(request, w, time_budget_s=600.0)  # expansions bind, even on a busy machine
    assert plan.status == PlanStatus.BUDGET_EXHAUSTED and plan.nodes_expanded == search.MAX_EXPANSIONS
    assert plan.cost < first.cost and 0 < lower < plan.cost
    replay(request, plan)


def test_finished_search_bound_is_its_cost():
    plan, lower = plan_with_bound(block(3, 3, free={7}, target=4), CostWeights(1, 1, 8))
    assert plan.status == PlanStatus.OK and lower == plan.cost == 2.0


def test_no_plan_bound_is_infinite():
    request = DigoutRequest(2, 2, (0, FREE, FREE, FREE), 0, boundary=(False,) * 4)
    plan, lower = plan_with_bound(request, CostWeights())
    assert plan.status == PlanStatus.NO_PLAN and lower == float("inf")


def picture(*rows):
    """A request from rows of ``#`` (a pod), ``.`` (free) and ``T`` (the target, pod 0)."""
    marks = "".join(rows)
    occupancy = tuple(FREE if m == "." else 0 if m == "T" else cell + 1 for cell, m in enumerate(marks))
    return DigoutRequest(len(rows), len(rows[0]), occupancy, 0)


# gamma 20: the first plan pushes pods along a route (22); the optimum (15)
# moves the target into the free cell above it first.
ESCORT = picture("########", "###.####", "####.###", "####T###", ".#######", "#######.", "########", "###.#.##")
NO_ROLLOUTS = (search._Phase(0.75, 1.0, False), search._Phase(0.25, 10.0, False))


@pytest.mark.source
def test_rollouts_find_a_better_plan_early(monkeypatch):
    """With a budget of 20 expansions a rollout from a state the target
    entered finds the optimum; A* and the dive alone still return the first
    plan with a budget of 300."""
    w = CostWeights(1, 1, 20)
    plan = plan_digout(ESCORT, w, max_expansions=20, time_budget_s=600.0)
    assert plan.status == PlanStatus.BUDGET_EXHAUSTED and plan.cost == 15
    replay(ESCORT, plan)
    monkeypatch.setattr(search, "_PHASES", NO_ROLLOUTS)
    assert plan_digout(ESCORT, w, max_expansions=300, time_budget_s=600.0).cost == 22


@pytest.mark.source
def test_rollouts_wait_for_one_percent_of_the_budget(monkeypatch):
    """A search that finishes within 1 % of its expansion budget makes no
    rollout (one first plan, the search's start), so it returns the plan A*
    alone finds; with a budget a hundred times smaller the same search rolls
    out, and the cost is the same."""
    request, w = block(5, 5, free={0, 6}, target=12), CostWeights(1, 1, 20)
    calls = []
    real = search._fallback
    monkeypatch.setattr(search, "_fallback", lambda *a: calls.append(1) or real(*a))
    plan = plan_digout(request, w, max_expansions=2000)
    assert plan.status == PlanStatus.OK and plan.nodes_expanded == 7 and len(calls) == 1
    with monkeypatch.context() as patch:
        patch.setattr(search, "_PHASES", NO_ROLLOUTS)
        assert plan_digout(request, w, max_expansions=2000).actions == plan.actions
    calls.clear()
    small = plan_digout(request, w, max_expansions=7)  # rollouts from the second expansion on
    assert small.status == PlanStatus.OK and len(calls) > 1 and small.cost == plan.cost


def test_phases_end_at_their_share_of_either_budget():
    limits = search._phase_limits(2000, 10.0, 0.04)
    assert [(n, until, phase.weight, phase.rollouts) for n, until, phase in limits] == [
        (20, pytest.approx(10.0004), 1.0, False), (1500, pytest.approx(10.03), 1.0, True), (2000, math.inf, 10.0, True)]


class SteadyClock:
    """``perf_counter`` that moves 0.1 ms per call."""

    def __init__(self):
        self.now = 0.0

    def perf_counter(self):
        self.now += 1e-4
        return self.now


@pytest.mark.source
def test_a_search_the_clock_stops_has_dived(monkeypatch):
    """The phases follow the time budget when it binds first: a hard search
    stopped by the clock entered the dive (the one reorder of the queue, by
    ``g + 10 h``) and popped states in it, instead of spending its whole
    time in A*; the expansion budget is far from reached."""
    pops, reorders = [], []

    def pop(heap):
        pops.append(1)
        return heapq.heappop(heap)

    monkeypatch.setattr(search, "time", SteadyClock())
    monkeypatch.setattr(search, "heapq", SimpleNamespace(
        heappush=heapq.heappush, heappop=pop, heapify=lambda h: reorders.append(len(pops)) or heapq.heapify(h)))
    request = dense_request()
    plan = plan_digout(request, CostWeights(1, 1, 20), max_expansions=10**6, time_budget_s=2.0)
    assert plan.status == PlanStatus.BUDGET_EXHAUSTED and "time budget" in plan.reason
    assert len(reorders) == 1 and len(pops) - reorders[0] > 100 and plan.nodes_expanded < 10**4
    replay(request, plan)
