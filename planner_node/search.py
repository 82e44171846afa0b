"""A* digout search over the configurations of one storage block.

Pure Python, no ROS. Entry point: :func:`plan_digout`.

Search model
------------
- A state is ``(occupied-cells bitmask, target cell)`` with no pod lifted.
  Pods other than the target are interchangeable, so their ids are not part
  of the state; they are put back when the plan is written out.
- One pod is lifted at a time (``max_lifted = 1``, the default; 2 or more
  then also searches the multi-robot model of :mod:`planner_node.multilift`,
  from this search's plan). The search moves in *jobs*: one robot lifts
  a pod, slides it along a shortest path through free cells, then lowers it
  (anywhere it reached) or digs it out of the block (from the nearest
  boundary cell it can reach). A job is the sequence LIFT, SLIDE*, LOWER|DIG
  of the atomic model, so every atomic plan is a sequence of jobs and the
  optimum over jobs is the optimum over atomic actions.
- The goal is the target lifted on a boundary cell: the last job lifts the
  target and slides it to the nearest boundary cell it can reach.
- Cost: ``alpha * n_slide + beta * n_lift + gamma * n_dig``. LOWER is free.

Heuristic (admissible and consistent, see docs/planner.md)
----------------------------------------------------------
``h = beta + SP`` where SP is the cheapest walk from the target to a
boundary cell in which entering a free cell costs ``alpha`` and entering an
occupied cell costs ``alpha`` plus ``beta + alpha`` off the boundary (that
pod must be lifted and slide at least one cell, even to be dug) or
``beta + min(alpha, gamma)`` on it (it may be dug where it stands). SP is
computed bit-parallel over ``(walk length, obstacles crossed)`` layers.

Budgets and the dive
--------------------
The default expansion budget (:data:`MAX_EXPANSIONS`) is the one that stops
a hard search on the maps' blocks, so plans do not depend on machine load;
the default time budget (:data:`TIME_BUDGET_S`) guards against hangs, about
ten times later. A small time budget (40 ms for a live floor) binds first
instead, and then the plans it stops depend on the load. Blocks are at
most :data:`MAX_CELLS` cells, so the set-up is bounded; the time budget and
a state budget (memory) are checked between the pods of an expansion and
after a rollout.

The search runs in phases (:data:`_PHASES`), each ending at its share of
the expansion or the time budget, whichever comes first. A* gets the first
three quarters. After its first 1 % it also makes *rollouts*: each state it
expands that the target has just entered yields a complete plan, the path
to it and then the first plan of :func:`_fallback` from there (pods on a
route pushed aside or dug), which replaces the best plan known when
cheaper. If A* has not finished, the least f in its queue is a lower bound
on the optimum (the heuristic is consistent) and the last quarter goes to a
dive: the same queue, reordered by ``g + 10 h``, looks for complete plans
cheaper than the best known, still pruning on ``g + h`` and still rolling
out. A dive reopens a state reached again with a smaller g, so it is a
branch and bound: the plan is proven optimal when the queue runs out or the
plan's cost meets the lower bound. Otherwise the plan returned is the
cheapest found, with ``cost / lower bound`` its proven suboptimality.

Ties and zero weights
---------------------
The search runs on weights raised by ``eps = 1e-9 * (1 + max weight)`` per
counted action, so zero-cost actions still cost something and the search
stays guided when all weights are zero. Queue entries whose f values agree
to ``1e-6 * (1 + max weight)`` are ties, taken lowest h first (nearest the
goal), which cuts expansions on cost plateaus. Plans are therefore optimal
up to that tolerance; the reported cost is the exact weighted count under
the real weights.
"""

from __future__ import annotations

import heapq
import math
import numbers
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any, NamedTuple, cast

from fc_digout.plan import (
    FREE,
    Action,
    ActionType,
    CostWeights,
    DigoutRequest,
    Plan,
    PlanStatus,
)
from planner_node import multilift
from planner_node.block import Block, block_of, cells_of, free_layers, shortest_path

_EPS = 1e-9  # per-action cost added in the search, times (1 + max weight)
_TIE = 1e-6  # f values this close, times (1 + max weight), tie: lower h first

MAX_EXPANSIONS = 2_000
"""Default expansion budget: 0.2-0.5 s of search on a dense 8x8 block in
CPython (0.1-0.25 ms per expansion once the queue is large, more on a busy
machine), so the same request gives the same plan whatever the machine
load. The maps' blocks needed at most 184 expansions (MAP1), 83 (MAP2) and
601 (MAP1_N1), over rho 1-4 and gamma 0-20 (docs/planner.md)."""
TIME_BUDGET_S = 5.0
"""Default wall-time budget: a hang guard, about ten times what the
expansion budget takes; a plan it stops depends on the machine load. A
live floor that must be answered within 50 ms sets 0.04 instead."""
MAX_CELLS = 400
"""Largest block planned (rows * cols): the maps' blocks are N x N with
N <= 20. Set-up is linear in the cells and an expansion grows with their
square, so a bound on the cells bounds the time between budget checks."""
MAX_LIFTED = 16
"""Most pods a plan may hold lifted at once (``max_lifted``), each on its
own robot; 1, the default, is the one-lifted search of this module, 2 or
more the multi-robot model of :mod:`planner_node.multilift`."""
_STATES_PER_EXPANSION = 100
"""The search stops once it has queued this many states per expansion of
its budget: memory bounded whatever the block (about 450 bytes a state;
a dense 8x8 block queues 35-40 per expansion)."""
class _Phase(NamedTuple):
    """One phase of the search: its share of the budgets, the weight of h in
    the queue order ``g + weight * h`` (1 is A*, more a dive for cheaper
    complete plans) and whether it makes rollouts (each expanded state that
    the target entered also tries the first plan from there)."""

    share: float
    weight: float
    rollouts: bool


Job = tuple[int, int, Any]
"""One job of a plan: (pod cell, end cell, LOWER | DIG, or None for the final target job)."""


_PHASES = (_Phase(0.01, 1.0, False), _Phase(0.74, 1.0, True), _Phase(0.25, 10.0, True))
"""The search's phases (see the module docstring). Rollouts wait for 1 % of
the budgets (20 expansions, or 50 ms, at the defaults): a search that
finishes sooner, as most on the maps' blocks do, keeps the plan A* finds,
and one that runs long is where a rollout's cost (about one expansion's)
pays."""


def _obstacle_distance(block: Block, occupied: int, target: int, alpha: float, inner: float,
                       edge: float) -> float:
    """Cheapest walk from ``target`` to a boundary cell: ``alpha`` per cell
    entered, plus ``inner`` per occupied non-boundary cell and ``edge`` for
    an occupied boundary cell entered. ``inf`` if no boundary cell exists.

    A walk ends at the first boundary cell it enters (weights are >= 0), so
    ``reach[k]`` holds the non-boundary cells reachable by a walk of the
    current length crossing at most ``k`` occupied cells; more than
    ``depth`` of them never beats the straight shortest path, so
    ``k <= depth``.
    """
    if block.boundary >> target & 1:
        return 0.0
    others = occupied & ~(1 << target)
    boundary, grow = block.boundary, block.grow
    inside = block.full & ~boundary
    free_in, occ_in = inside & ~others, inside & others
    free_edge, occ_edge = boundary & ~others, boundary & others
    depth = block.depth[target]
    top = others.bit_count() if depth == math.inf else min(int(depth), others.bit_count())
    reach = [1 << target] * (top + 1)
    best = math.inf
    length = 0
    while True:
        length += 1
        step = alpha * length
        while top >= 0 and step + inner * top >= best:
            top -= 1
        if top < 0:
            return best
        changed = False
        below = 0  # the cells next to reach[k - 1] before this step
        for k in range(top + 1):
            old = reach[k]
            cells = grow(old)
            if cells & free_edge:
                if step + inner * k < best:
                    best = step + inner * k
            elif cells & occ_edge and step + inner * k + edge < best:
                best = step + inner * k + edge
            new = old | (cells & free_in) | (below & occ_in)
            below = cells
            if new != old:
                changed = True
                reach[k] = new
        if not changed:
            return best


def _relevant_cells(block: Block, occupied: int, target: int, alpha: float, obstacle: float,
                    limit: float) -> int:
    """Mask of the cells some walk from ``target`` to the boundary costing
    less than ``limit`` may pass, walks costing ``alpha`` per cell entered
    plus ``obstacle`` per occupied cell entered: the cheapest walk to the
    cell, plus ``alpha * depth`` for the rest, is below ``limit`` (by more
    than ``1e-12 * limit``, for rounding). With ``obstacle`` at most the
    weights of :func:`_obstacle_distance`, freeing a cell outside it cannot
    lower that distance below ``limit - obstacle``: the search passes
    ``SP + inner``, so freeing such a cell leaves SP as it is (walks that
    cost exactly the limit only reach SP again)."""
    others = occupied & ~(1 << target)
    free = block.full & ~others
    grow, shallow = block.grow, block.shallow
    limit *= 1.0 - 1e-12
    top = others.bit_count() if obstacle <= 0 else min(others.bit_count(), int(limit // obstacle))
    reach = [1 << target] * (top + 1)
    relevant = 0
    length = 0
    while True:
        for k in range(top + 1):
            spare = limit - alpha * length - obstacle * k
            if spare < 0:
                break
            deepest = len(shallow) - 1 if alpha <= 0 else min(int(spare // alpha), len(shallow) - 1)
            relevant |= reach[k] & shallow[deepest]
        length += 1
        if alpha * length > limit:
            return relevant
        changed = False
        below = 0  # the cells next to reach[k - 1] before this step
        for k in range(top + 1):
            old = reach[k]
            cells = grow(old)
            new = old | (cells & free) | (below & others)
            below = cells
            if new != old:
                changed = True
                reach[k] = new
        if not changed:
            return relevant


def _obstacle_costs(w: CostWeights) -> tuple[float, float]:
    """``(inner, edge)``: what an occupied cell on the target's walk adds to
    the heuristic, off and on the boundary. Its pod must be lifted (beta) and
    then slide at least one cell (alpha) or, on a boundary cell only, be dug
    where it stands (gamma): ``beta + alpha`` and ``beta + min(alpha, gamma)``."""
    return w.beta + w.alpha, w.beta + min(w.alpha, w.gamma)


def _lower_bound(block: Block, occupied: int, target: int, w: CostWeights) -> float:
    """The heuristic: cost still needed from a state with nothing lifted."""
    return w.beta + _obstacle_distance(block, occupied, target, w.alpha, *_obstacle_costs(w))


def heuristic(request: DigoutRequest, weights: CostWeights) -> float:
    """Admissible, consistent lower bound on the cost of any plan for a valid
    ``request`` under ``weights`` (no perturbation). For tests and tools."""
    block = block_of(request.rows, request.cols, request.boundary_mask())
    occupied = sum(1 << cell for cell, pod in enumerate(request.occupancy) if pod != FREE)
    return _lower_bound(block, occupied, request.occupancy.index(request.target_pod), weights)


def _validate(request: DigoutRequest, weights: object, max_expansions: object, time_budget_s: object,
              max_lifted: object) -> str | None:
    """Reason a request cannot be planned, or None."""
    if not isinstance(weights, CostWeights):
        return f"weights must be CostWeights, got {type(weights).__name__}"
    reason = weights.validate()
    if reason:
        return reason
    rows, cols = request.rows, request.cols
    if not (isinstance(rows, int) and isinstance(cols, int)) or rows < 1 or cols < 1:
        return f"block must be at least 1x1, got {rows!r}x{cols!r}"
    n = rows * cols
    if n > MAX_CELLS:
        return f"block {rows}x{cols} has {n} cells, more than the {MAX_CELLS} the planner accepts"
    occupancy = request.occupancy
    if len(occupancy) != n:
        return f"occupancy has {len(occupancy)} cells, block {rows}x{cols} has {n}"
    if any(not isinstance(pod, numbers.Integral) or pod < FREE for pod in occupancy):
        return f"occupancy entries must be pod ids >= 0 or FREE ({FREE})"
    pods = [pod for pod in occupancy if pod != FREE]
    if len(set(pods)) != len(pods):
        return "duplicate pod ids in occupancy"
    if request.target_pod == FREE or request.target_pod not in pods:
        return f"target pod {request.target_pod!r} is not on the block"
    if request.boundary and len(request.boundary) != n:
        return f"boundary has {len(request.boundary)} cells, block has {n}"
    if not (isinstance(max_expansions, int) and max_expansions >= 1):
        return f"max_expansions must be an int >= 1, got {max_expansions!r}"
    if not (isinstance(time_budget_s, (int, float)) and time_budget_s > 0):
        return f"time_budget_s must be > 0, got {time_budget_s!r}"
    if isinstance(max_lifted, bool) or not (isinstance(max_lifted, int) and 1 <= max_lifted <= MAX_LIFTED):
        return f"max_lifted must be an int in [1, {MAX_LIFTED}], got {max_lifted!r}"
    return None


def _fallback(block: Block, occupied: int, target: int, w: CostWeights) -> tuple[list[Any], float]:
    """The search's first upper bound: a plan that always exists when the
    block has a boundary cell. Along a route from the target to the boundary,
    each pod on it, the one nearest the boundary first, is either dug (slid
    out along the cleared rest of the route) or *pushed aside*: the nearest
    free cell off the route is brought to it by a chain of one-cell moves,
    each pod between them moving one cell toward the free cell (``beta +
    alpha`` per move), whichever costs less; then the target slides out.
    Routes tried: the straight lines from the target to the boundary and
    one shortest grid path (with every pod dug, the dig-out plan). Returns
    the cheapest plan's jobs and cost."""
    if block.boundary >> target & 1:
        return [(target, target, None)], w.beta
    best: tuple[list[Any], float] = ([], math.inf)
    for route in _routes(block, target):
        plan = _clear_route(block, occupied, route, w)
        if plan[1] < best[1]:
            best = plan
    return best


def _routes(block: Block, target: int) -> Iterator[list[int]]:
    """Routes from ``target`` to the boundary: the straight lines that reach
    a boundary cell, then a shortest grid path (BFS, neighbours in N, S, W,
    E order), as lists of cells from the target."""
    cols = block.cols
    rows = block.full.bit_length() // cols
    r0, c0 = divmod(target, cols)
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        route, r, c = [target], r0 + dr, c0 + dc
        while 0 <= r < rows and 0 <= c < cols:
            route.append(r * cols + c)
            if block.boundary >> route[-1] & 1:
                yield route
                break
            r, c = r + dr, c + dc
    exit_layer = next(layer for layer in free_layers(block, target, block.full) if layer & block.boundary)
    yield shortest_path(block, target, next(cells_of(exit_layer & block.boundary)), block.full)


def _clear_route(block: Block, occupied: int, route: list[int], w: CostWeights) -> tuple[list[Any], float]:
    """Jobs and cost of :func:`_fallback`'s plan along ``route``."""
    end, jobs = route[-1], []
    avoid = sum(1 << cell for cell in route)
    step = w.beta + w.alpha  # one pod moved one cell
    cost = w.beta + w.alpha * (len(route) - 1)
    for i in range(len(route) - 1, 0, -1):
        cell = route[i]
        if not occupied >> cell & 1:
            continue
        dig = w.beta + w.gamma + w.alpha * (len(route) - 1 - i)
        chain = _chain(block, occupied, cell, avoid, math.ceil(dig / step) - 1 if step > 0 else 0)
        if chain and step * (len(chain) - 1) < dig:
            for src, dst in zip(chain[1:], chain):  # each pod one cell toward the free cell
                jobs.append((src, dst, ActionType.LOWER))
            occupied ^= (1 << chain[0]) | (1 << cell)
            cost += step * (len(chain) - 1)
        else:
            jobs.append((cell, end, ActionType.DIG))
            occupied ^= 1 << cell
            cost += dig
    return jobs + [(route[0], end, None)], cost


def _chain(block: Block, occupied: int, cell: int, avoid: int, longest: int) -> list[int]:
    """Cells ``[free, p1, ..., cell]`` of a shortest chain of occupied cells
    from ``cell`` to a free cell, all off ``avoid`` but ``cell``, of at most
    ``longest`` moves; ``[]`` if there is none."""
    grow, allowed = block.grow, block.full & ~avoid
    layers = [1 << cell]
    seen = layers[0]
    while len(layers) <= longest:
        frontier = grow(layers[-1] & occupied) & allowed & ~seen
        if not frontier:
            return []
        if frontier & ~occupied:
            cells = [next(cells_of(frontier & ~occupied))]
            for layer in reversed(layers):  # back to ``cell``, one neighbour a layer
                cells.append(next(cells_of(grow(1 << cells[-1]) & layer)))
            return cells
        seen |= frontier
        layers.append(frontier)
    return []


def _phase_limits(max_expansions: int, started: float, time_budget_s: float) -> list[tuple[int, float, _Phase]]:
    """(expansions at which the phase ends, ``perf_counter`` time at which
    it ends, the phase) for each of :data:`_PHASES`: a phase ends at its
    share of either budget, whichever comes first, so a search the time
    budget stops has had its dive too. The last ends at ``max_expansions``
    and has no time limit of its own (the search checks the deadline)."""
    limits, share = [], 0.0
    for phase in _PHASES:
        share += phase.share
        limits.append((math.ceil(max_expansions * share), started + time_budget_s * share, phase))
    limits[-1] = (max_expansions, math.inf, limits[-1][2])
    return limits


class _Stop(Exception):
    """A budget ran out within an expansion; the message says which."""


def _astar(block: Block, occupied: int, target: int, w: CostWeights, max_expansions: int,
           started: float, time_budget_s: float,
           cancel: Callable[[], bool] | None) -> tuple[list[Job], str, int, float]:
    """A* over jobs, then, if its share of the expansion or the time budget
    (counted from ``started``) runs out, a dive; see the module docstring
    and :data:`_PHASES`.

    Returns ``(jobs, stopped, expanded, lower)``: the jobs ``(pod cell, end
    cell, LOWER | DIG | None for the final target job)`` of the cheapest
    plan, or of the best plan known when stopped early (at worst the first
    plan of :func:`_fallback`); ``stopped`` says why the search stopped
    early, "" if it proved the plan optimal; ``lower`` a lower bound on the optimum
    under ``w``, up to one tie unit: the plan's cost when ``stopped`` is "",
    else the least f left in the queue when A* last ran.
    """
    alpha, beta, gamma = w.alpha, w.beta, w.gamma
    boundary, full, grow, depth = block.boundary, block.full, block.grow, block.depth
    inner, edge = _obstacle_costs(w)
    shift = full.bit_length()
    start = (target << shift) | occupied
    h_cache: dict[int, float] = {}
    rings_of: dict[int, list[int]] = {}  # target cell -> masks of the cells at each distance from it
    cells_in: dict[int, tuple[int, ...]] = {}  # mask -> its cells, ascending (layers recur within a search)
    best_g = {start: 0.0}
    parent: dict[int, tuple[int, tuple[Any, ...]]] = {}
    closed: set[int] = set()  # expanded by A*, so with their least g
    dived: dict[int, float] = {}  # expanded in a dive: the g they had then
    deadline = started + time_budget_s
    per_tie = 1.0 / (_TIE * (1.0 + max(alpha, beta, gamma)))
    max_states = _STATES_PER_EXPANSION * max_expansions
    weight = 1.0  # of h in the queue key: 1 while A* runs
    counter = 0
    fallback, goal_cost = _fallback(block, occupied, target, w)
    best = (start, fallback)  # the best plan known: a state on it, and its jobs from there

    def cells(mask: int) -> tuple[int, ...]:
        """:func:`cells_of` ``mask`` as a tuple, remembered for the search."""
        found = cells_in.get(mask)
        if found is None:
            found = cells_in[mask] = tuple(cells_of(mask))
        return found

    def h_of(key: int) -> float:
        h = h_cache.get(key)
        if h is None:
            h = h_cache[key] = _lower_bound(block, key & full, key >> shift, w)
        return h

    def queue_key(f: float, h: float) -> int:
        """Queue order, in tie units: f for A*, g + weight * h in a dive."""
        return round((f + (weight - 1.0) * h) * per_tie)

    h_start = h_of(start)
    # Heap entries: (queue key, f, h, insertion count, state key, g, h exact?).
    heap = [(queue_key(h_start, h_start), h_start, h_start, 0, start, 0.0, True)]

    def check() -> None:
        """Raise _Stop when the time or the state budget is spent."""
        if time.perf_counter() > deadline:
            raise _Stop("time budget hit")
        if len(best_g) > max_states:
            raise _Stop(f"state budget of {max_states} queued states hit")

    def push(child: int, g_child: float, h_child: float, exact: bool, via: int, job: tuple[Any, ...]) -> None:
        # ``h_child`` is exact, or a lower bound checked when popped (lazy A*).
        nonlocal counter
        if g_child + h_child >= goal_cost or g_child >= best_g.get(child, math.inf):
            return
        best_g[child] = g_child
        parent[child] = (via, job)
        counter += 1
        f = g_child + h_child
        heapq.heappush(heap, (queue_key(f, h_child), f, h_child, counter, child, g_child, exact))

    def nearest_boundary(u: int, layers: list[int]) -> tuple[int, int] | None:
        """(distance, cell) of the first boundary cell reachable from ``u``."""
        if boundary >> u & 1:
            return 0, u
        for i, layer in enumerate(layers):
            if layer & boundary:
                return i + 1, next(cells_of(layer & boundary))
        return None

    def roll_out(key: int, g: float) -> None:
        """A rollout: the first plan from state ``key``, reached at cost
        ``g``, becomes the best plan known if it is cheaper."""
        nonlocal goal_cost, best
        tail, cost = _fallback(block, key & full, key >> shift, w)
        if g + cost < goal_cost:
            goal_cost, best = g + cost, (key, tail)

    def expand(key: int, g: float, h_parent: float, rollouts: bool) -> None:
        """Push the children of one state, after a rollout from it if
        ``rollouts`` and the target just entered it; raises _Stop after the
        rollout, between pods and between the target's moves (each computes
        an h)."""
        nonlocal goal_cost, best
        occ, t = key & full, key >> shift
        if rollouts and key != start and parent[key][0] >> shift != t:
            roll_out(key, g)
            check()
        free = full & ~occ
        # Lazy lower bounds for children moving another pod off cell u: freeing
        # one cell lowers SP by at most its weight (``inner``, ``edge`` on the
        # boundary), and not at all off the cells that cheaper walks may pass
        # (``relevant``). Filling a cell off them leaves every cheapest walk
        # open, so a child that touches no relevant cell has h exactly h_parent.
        relevant = _relevant_cells(block, occ, t, alpha, edge, h_parent - beta + inner)
        floor = beta + alpha * depth[t]
        lazy_in, lazy_edge = max(h_parent - inner, floor), max(h_parent - edge, floor)
        job_base = g + beta
        cheapest = job_base + min(alpha, gamma)  # of any child moving another pod
        movable = occ & grow(free)
        for u in cells_of(occ & boundary & ~movable & ~(1 << t)):  # can only be dug where it stands
            push((t << shift) | (occ ^ (1 << u)), job_base + gamma,
                 lazy_edge if relevant >> u & 1 else h_parent, not relevant >> u & 1, key, (u, u, ActionType.DIG))
        # Pods nearest the target first: among equal (f, h) the queue takes the
        # earliest pushed, and moves near the target are the likely useful ones.
        liftable = movable | (boundary & (1 << t))
        rings = rings_of.get(t)
        if rings is None:
            rings = rings_of[t] = [1 << t] + free_layers(block, t, full)
        for u in (u for ring in rings for u in cells(ring & liftable)):
            if u != t:
                if relevant >> u & 1:
                    lazy_h = lazy_edge if boundary >> u & 1 else lazy_in
                else:
                    lazy_h = h_parent
                if cheapest + lazy_h >= goal_cost:
                    continue  # no child of this pod can beat the best plan known
            check()
            layers = free_layers(block, u, free)
            exit_ = nearest_boundary(u, layers)
            if u == t:
                if exit_ is not None and job_base + alpha * exit_[0] < goal_cost:
                    goal_cost = job_base + alpha * exit_[0]
                    best = (key, [(u, exit_[1], None)])
                for i, layer in enumerate(layers):
                    for v in cells(layer):
                        check()  # each child's h is computed here
                        child = (v << shift) | (occ ^ (1 << u) ^ (1 << v))
                        push(child, job_base + alpha * (i + 1), h_of(child), True, key, (u, v, ActionType.LOWER))
                continue
            lifted = (t << shift) | (occ ^ (1 << u))
            for i, layer in enumerate(layers):
                g_child = job_base + alpha * (i + 1)
                if g_child + lazy_h >= goal_cost:
                    break  # farther layers cost more
                for v in cells(layer):
                    child = lifted | (1 << v)
                    if g_child < best_g.get(child, math.inf):  # push's own test, without the call
                        push(child, g_child, lazy_h, not relevant & (1 << u | 1 << v), key, (u, v, ActionType.LOWER))
            if exit_ is not None:
                child = (t << shift) | (occ ^ (1 << u))
                push(child, job_base + alpha * exit_[0] + gamma, lazy_h, not relevant >> u & 1, key,
                     (u, exit_[1], ActionType.DIG))

    def reorder(new_weight: float) -> None:
        """Enter a phase: reorder the queue by g + new_weight * h."""
        nonlocal weight
        weight = new_weight
        heap[:] = [(queue_key(e[1], e[2]),) + e[1:] for e in heap]
        heapq.heapify(heap)

    expanded, stopped, lower = 0, "", h_start
    phases = iter(_phase_limits(max_expansions, started, time_budget_s))
    limit, until, phase = next(phases)
    try:
        while heap:
            check()  # also between lazy re-evaluations, each computing an h
            entry = heapq.heappop(heap)
            _, f, h, _, key, g, exact = entry
            if f >= goal_cost:  # nothing left can beat the best plan known
                if weight == 1.0:
                    break
                continue
            if key in closed or g > best_g[key] or dived.get(key, math.inf) <= g:
                continue
            h_parent = h if exact else h_of(key)
            if not exact and g + h_parent > f:
                counter += 1
                f = g + h_parent
                heapq.heappush(heap, (queue_key(f, h_parent), f, h_parent, counter, key, g, True))
                continue
            if weight == 1.0:
                lower = max(lower, f)  # the least f in the queue, up to one tie unit
            if expanded >= limit or time.perf_counter() >= until:
                following = next(phases, None)
                if following is None:
                    stopped = f"node budget of {max_expansions} expansions hit"
                    break
                limit, until, phase = following
                if phase.weight == weight:
                    heapq.heappush(heap, entry)
                else:
                    heap.append(entry)
                    reorder(phase.weight)
                continue
            if cancel is not None and cancel():
                stopped = "cancelled"
                break
            if weight == 1.0:
                closed.add(key)
            else:
                dived[key] = g
            expanded += 1
            expand(key, g, h_parent, phase.rollouts)
            if goal_cost <= lower:  # the best plan meets the lower bound: optimal
                break
    except _Stop as stop:
        stopped = str(stop)
    if not stopped:
        lower = goal_cost
    key, tail = best
    jobs = []
    while key != start:
        key, job = parent[key]
        jobs.append(job)
    jobs.reverse()
    return jobs + tail, stopped, expanded, lower


def _write_jobs(block: Block, occupancy: tuple[int, ...], jobs: Sequence[Job]) -> list[list[Action]]:
    """Replay jobs on the real occupancy and spell each out as atomic actions."""
    pods = list(occupancy)
    occupied = sum(1 << cell for cell, pod in enumerate(pods) if pod != FREE)
    written = []
    for u, end, last in jobs:
        pod = pods[u]
        cells = shortest_path(block, u, end, block.full & ~occupied)
        actions = [Action(ActionType.LIFT, pod, u, u)]
        actions += [Action(ActionType.SLIDE, pod, a, b) for a, b in zip(cells, cells[1:])]
        pods[u] = FREE
        occupied &= ~(1 << u)
        if last is ActionType.LOWER:
            actions.append(Action(ActionType.LOWER, pod, end, end))
            pods[end] = pod
            occupied |= 1 << end
        elif last is ActionType.DIG:
            actions.append(Action(ActionType.DIG, pod, end, -1))
        written.append(actions)
    return written


def _schedule(jobs: list[list[Action]]) -> list[Action]:
    """Assign robots and steps to jobs (each job is one robot's, its actions
    in consecutive steps).

    Rule: a job starts one step after the last earlier job that touches any
    of its cells has finished, else at step 0; jobs on disjoint cells commute,
    so running them at once gives the same block as running them in order.
    A job that starts with a LIFT takes a robot that is free when it starts
    (lowest index first); one that does not (the multi-robot model, a pod
    still lifted) goes on with the robot under its pod. A robot that lowered
    its pod is free again after that job; one that dug left with its pod.
    """
    placed: list[tuple[set[int], int]] = []  # (cells, last step) of each job
    robot_free_at: list[float] = []  # first step each robot may start again
    carrier: dict[int, int] = {}  # lifted pod -> its robot
    out = []
    for actions in jobs:
        cells = {a.src for a in actions} | {a.dst for a in actions if a.dst >= 0}
        first = max((end + 1 for other, end in placed if other & cells), default=0)
        last = first + len(actions) - 1
        pod = actions[0].pod
        if actions[0].type == ActionType.LIFT:
            robot = next((r for r, at in enumerate(robot_free_at) if at <= first), len(robot_free_at))
            if robot == len(robot_free_at):
                robot_free_at.append(0)
        else:
            robot = carrier[pod]
        if actions[-1].type == ActionType.LOWER:
            robot_free_at[robot] = last + 1
            carrier.pop(pod, None)
        else:  # dug, or still under its pod
            robot_free_at[robot] = math.inf
            carrier[pod] = robot
        placed.append((cells, last))
        out += [
            Action(a.type, a.pod, a.src, a.dst, robot=robot, step=first + i)
            for i, a in enumerate(actions)
        ]
    out.sort(key=lambda a: a.step)  # stable: job order kept within a step
    return out


def plan_cost(plan: Plan, weights: CostWeights) -> float:
    """``alpha * n_slide + beta * n_lift + gamma * n_dig`` of a plan's actions."""
    return float(weights.alpha * plan.n_slide + weights.beta * plan.n_lift + weights.gamma * plan.n_dig)


def plan_digout(
    request: DigoutRequest,
    weights: CostWeights,
    *,
    max_expansions: object = MAX_EXPANSIONS,   # an int >= 1; object: a bad one is a BAD_REQUEST, in either build
    time_budget_s: object = TIME_BUDGET_S,     # a number > 0
    cancel: Callable[[], bool] | None = None,
    max_lifted: object = 1,                    # an int in [1, MAX_LIFTED]
) -> Plan:
    """Cheapest digout plan bringing ``request.target_pod`` lifted onto a
    boundary cell of its block.

    ``request.weights``, when not None, overrides ``weights``. ``cancel`` is
    polled once per expansion; returning True stops the search.
    ``max_lifted`` is the most pods the plan may hold lifted at once, each
    on its own robot: 1 plans with one pod in the air at a time; 2 or more
    then searches the paper's multi-robot model (:mod:`planner_node.multilift`)
    for a cheaper plan, with the same expansion and state budgets again and
    what is left of the time budget (so up to ``2 * max_expansions``
    expansions in all); a plan it proves is OK in that model. The default
    budgets make the expansion budget (deterministic) the one that stops a
    hard search; the time budget is a hang guard (see :data:`MAX_EXPANSIONS`).
    Every stage is bounded (blocks of at most :data:`MAX_CELLS` cells) or
    checks the time budget, so the answer comes within ``time_budget_s``
    plus a few milliseconds (one pod's pushes or one rollout, and the
    write-out). Never raises on bad input; the status says
    what happened:

    - OK: ``actions`` is an optimal plan (robot and step assigned).
    - BAD_REQUEST: a block of more than :data:`MAX_CELLS` cells (refused
      before anything is allocated for it), occupancy of the wrong length,
      bad pod ids, duplicate ids, target not on the block, boundary of the
      wrong length, weights negative or not finite, bad budgets. No actions.
    - NO_PLAN: the block has no boundary cell (with one, a plan always
      exists: dig the pods on a path out). No actions.
    - BUDGET_EXHAUSTED: ``max_expansions`` expansions, ``time_budget_s``
      seconds, the state budget or ``cancel`` stopped the search;
      ``actions`` is the best complete plan found (at worst the first plan:
      the pods on a route pushed aside or dug), so the caller always has a
      plan to run, and ``reason`` states its proven bound: ``cost <= r x
      optimum`` and the lower bound on the optimum (see
      :func:`plan_with_bound`).
    """
    return plan_with_bound(request, weights, max_expansions=max_expansions, time_budget_s=time_budget_s,
                           cancel=cancel, max_lifted=max_lifted)[0]


def plan_with_bound(
    request: DigoutRequest,
    weights: CostWeights,
    *,
    max_expansions: object = MAX_EXPANSIONS,   # an int >= 1; object: a bad one is a BAD_REQUEST, in either build
    time_budget_s: object = TIME_BUDGET_S,     # a number > 0
    cancel: Callable[[], bool] | None = None,
    max_lifted: object = 1,                    # an int in [1, MAX_LIFTED]
) -> tuple[Plan, float]:
    """:func:`plan_digout`'s plan and a proven lower bound on the optimum
    cost: ``plan.cost`` when OK, ``inf`` for NO_PLAN, ``nan`` for
    BAD_REQUEST, and for BUDGET_EXHAUSTED the least f the A* phase left in
    its queue (a lower bound as the heuristic is consistent; with
    ``max_lifted >= 2`` the multi-robot search's, a bound on that model's
    optimum), capped at ``plan.cost``. Like the optimality of OK plans, the bound holds up to
    the tie tolerance ``1e-6 * (1 + max weight)`` (see the module docstring)."""
    started = time.perf_counter()

    def answer(status: PlanStatus, reason: str, **fields: Any) -> Plan:
        return Plan(status, reason, planning_time_ms=(time.perf_counter() - started) * 1e3, **fields)

    w = request.weights if request.weights is not None else weights
    try:
        reason = _validate(request, w, max_expansions, time_budget_s, max_lifted)
    except TypeError as exc:  # e.g. occupancy or boundary not a sequence
        reason = f"malformed request: {exc}"
    if reason:
        return answer(PlanStatus.BAD_REQUEST, reason,
                      weights=w if isinstance(w, CostWeights) else CostWeights()), math.nan
    n_expansions, n_lifted = cast(int, max_expansions), cast(int, max_lifted)   # valid now (_validate)
    budget_s = float(cast(float, time_budget_s))
    block = block_of(request.rows, request.cols, request.boundary_mask())
    if not block.boundary:
        return answer(PlanStatus.NO_PLAN, "block has no boundary cell", weights=w), math.inf
    eps = _EPS * (1.0 + max(w.alpha, w.beta, w.gamma))
    search_w = CostWeights(w.alpha + eps, w.beta + eps, w.gamma + eps)
    occupied = sum(1 << cell for cell, pod in enumerate(request.occupancy) if pod != FREE)
    target = request.occupancy.index(request.target_pod)
    deadline = started + budget_s
    jobs, stopped, expanded, lower = _astar(block, occupied, target, search_w, n_expansions, started,
                                            budget_s, cancel)
    written = _write_jobs(block, tuple(request.occupancy), jobs)
    if n_lifted > 1:
        upper = sum(plan_cost(Plan(PlanStatus.OK, actions=job), search_w) for job in written)
        moves, multi_stopped, more, lower = multilift.search(
            block, occupied, target, search_w, n_lifted, n_expansions, _STATES_PER_EXPANSION * n_expansions,
            upper, lambda: "time budget hit" if time.perf_counter() > deadline else "", cancel,
            _TIE * (1.0 + max(w.alpha, w.beta, w.gamma)))
        expanded += more
        if moves is not None:
            written = multilift.write_moves(block, tuple(request.occupancy), moves)
        if multi_stopped:  # say what each search did; the bound is the multi-robot search's
            first = f"the one-lifted search {stopped}" if stopped else "the one-lifted plan is optimal in its model"
            stopped = f"{multi_stopped} in the multi-robot search ({first})"
        else:
            stopped = ""  # the second search finished: optimal in the multi-robot model
    plan = answer(PlanStatus.BUDGET_EXHAUSTED if stopped else PlanStatus.OK, "",
                  actions=_schedule(written), weights=w, nodes_expanded=expanded)
    plan.cost = plan_cost(plan, w)
    if not stopped:
        return plan, plan.cost
    lower = min(plan.cost, lower)
    plan.reason = f"{stopped}; best plan found, {_bound_text(plan.cost, lower)}"
    return plan, lower


def _bound_text(cost: float, lower: float) -> str:
    """How far ``cost`` is proven from the optimum, given ``lower`` <= optimum."""
    if lower > 0:
        return f"cost {cost:.6g} <= {cost / lower:.4g} x optimum (optimum >= {lower:.6g})"
    return f"cost {cost:.6g}, optimum >= 0 (no ratio bound)"
