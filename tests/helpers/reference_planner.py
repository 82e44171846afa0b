"""An exhaustive reference for the planner, sharing no code with
planner_node.search: a plain Dijkstra over (occupied cells, target cell,
lifted cell) with the four atomic actions, each applied literally; plan
replay and check; random and dense test requests."""

import heapq
import itertools
import math
import random

from fc_digout.plan import FREE, ActionType, CostWeights, DigoutRequest


def edge_cells(rows, cols):
    return {r * cols + c for r in range(rows) for c in range(cols)
            if r in (0, rows - 1) or c in (0, cols - 1)}


def neighbours(cell, rows, cols):
    r, c = divmod(cell, cols)
    for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
        if 0 <= rr < rows and 0 <= cc < cols:
            yield rr * cols + cc


def atomic_moves(state, rows, cols, boundary, w):
    """Successors ``(cost, state)`` of one atomic action."""
    occupied, target, lifted = state
    if lifted is None:
        for cell in occupied:
            yield w.beta, (occupied, target, cell)  # LIFT
        return
    yield 0.0, (occupied, target, None)  # LOWER
    for nb in neighbours(lifted, rows, cols):  # SLIDE
        if nb not in occupied:
            moved = (occupied - {lifted}) | {nb}
            yield w.alpha, (moved, nb if lifted == target else target, nb)
    if lifted in boundary and lifted != target:  # DIG
        yield w.gamma, (occupied - {lifted}, target, None)


def uniform_cost(start, successors, is_goal):
    """Cheapest cost from ``start`` to a state ``is_goal`` accepts, by
    Dijkstra over ``successors(state)`` -> ``(cost, state)`` (inf if none)."""
    dist = {start: 0.0}
    tie = itertools.count()
    heap = [(0.0, next(tie), start)]
    while heap:
        d, _, state = heapq.heappop(heap)
        if d > dist[state]:
            continue
        if is_goal(state):
            return d
        for cost, nxt in successors(state):
            if d + cost < dist.get(nxt, math.inf):
                dist[nxt] = d + cost
                heapq.heappush(heap, (d + cost, next(tie), nxt))
    return math.inf


def reference_cost(rows, cols, occupancy, target_pod, w, boundary=None):
    """Optimal plan cost by uniform-cost search (inf if none)."""
    boundary = edge_cells(rows, cols) if boundary is None else boundary
    start = (frozenset(i for i, p in enumerate(occupancy) if p != FREE),
             occupancy.index(target_pod), None)
    return uniform_cost(start, lambda state: atomic_moves(state, rows, cols, boundary, w),
                        lambda state: state[2] == state[1] and state[1] in boundary)


def replay(request, plan):
    """Apply each action to the occupancy, checking legality; return the
    final occupancy and the target's final cell."""
    rows, cols = request.rows, request.cols
    boundary = {c for c, b in enumerate(request.boundary_mask()) if b}
    cells = list(request.occupancy)
    lifted = {}  # pod -> cell
    step = -1
    busy = {}  # robot -> pod it holds
    for a in plan.actions:
        assert a.step >= step, "actions must come in step order"
        step = a.step
        if a.type == ActionType.LIFT:
            assert cells[a.src] == a.pod and a.pod not in lifted and a.robot not in busy
            lifted[a.pod] = a.src
            busy[a.robot] = a.pod
        elif a.type == ActionType.SLIDE:
            assert lifted.get(a.pod) == a.src and busy.get(a.robot) == a.pod
            assert a.dst in set(neighbours(a.src, rows, cols)) and cells[a.dst] == FREE
            cells[a.src], cells[a.dst] = FREE, a.pod
            lifted[a.pod] = a.dst
        elif a.type == ActionType.LOWER:
            assert lifted.pop(a.pod) == a.src and busy.pop(a.robot) == a.pod
        else:
            assert a.type == ActionType.DIG and a.dst == -1
            assert a.src in boundary and lifted.pop(a.pod) == a.src and busy.pop(a.robot) == a.pod
            assert a.pod != request.target_pod
            cells[a.src] = FREE
    assert list(lifted) == [request.target_pod], "only the target stays lifted"
    target_cell = lifted[request.target_pod]
    assert target_cell in boundary
    return cells, target_cell


def check_steps(plan):
    """Actions sharing a step use distinct robots and distinct cells."""
    by_step = {}
    for a in plan.actions:
        by_step.setdefault(a.step, []).append(a)
    for actions in by_step.values():
        robots = [a.robot for a in actions]
        assert len(robots) == len(set(robots))
        touched = [c for a in actions for c in {a.src, a.dst} - {-1}]
        assert len(touched) == len(set(touched))


def random_boundary(rng, rows, cols):
    """Default edges (empty), one to three sides, or a random set of cells."""
    kind = rng.randrange(3)
    if kind == 0:
        return ()
    n = rows * cols
    if kind == 1:
        sides = rng.sample([lambda r, c: r == 0, lambda r, c: r == rows - 1,
                            lambda r, c: c == 0, lambda r, c: c == cols - 1], rng.randint(1, 3))
        return tuple(any(side(*divmod(cell, cols)) for side in sides) for cell in range(n))
    marks = [rng.random() < 0.2 for _ in range(n)]
    marks[rng.randrange(n)] = True
    return tuple(marks)


def random_case(rng, max_side=4):
    """A random block, target (mostly away from the boundary) and weights."""
    sides = [1, 2, 3] + [max_side] * 3
    rows, cols = rng.choice(sides), rng.choice(sides)
    n = rows * cols
    boundary = random_boundary(rng, rows, cols)
    request = DigoutRequest(rows, cols, (FREE,) * n, 0, boundary)
    inner = [c for c, b in enumerate(request.boundary_mask()) if not b]
    target_cell = rng.choice(inner) if inner and rng.random() < 0.8 else rng.randrange(n)
    density = rng.choice([rng.random(), rng.uniform(0.7, 1.0)])
    cells = {c for c in range(n) if rng.random() < density} | {target_cell}
    pods = rng.sample(range(100), len(cells))
    occupancy = [FREE] * n
    for cell, pod in zip(sorted(cells), pods):
        occupancy[cell] = pod
    def choice():
        return rng.choice([0.0, 0.0, 0.5, 1.0, 2.0, 8.0, 20.0, rng.uniform(0, 10)])

    w = CostWeights(choice(), choice(), choice())
    return DigoutRequest(rows, cols, tuple(occupancy), occupancy[target_cell], boundary), w


def dense_request(side=8, seed=0):
    rng = random.Random(seed)
    n = side * side
    occupancy = list(range(n))
    for cell in rng.sample(range(n), 3):
        occupancy[cell] = FREE
    centre = (side // 2) * side + side // 2
    if occupancy[centre] == FREE:
        occupancy[centre] = 999
    return DigoutRequest(side, side, tuple(occupancy), occupancy[centre])
