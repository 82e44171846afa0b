"""The paper's multi-robot digout model: several pods lifted at once, each
on its own robot, under the same cost ``alpha * n_slide + beta * n_lift +
gamma * n_dig``.

Pure Python, no ROS. :func:`planner_node.search.plan_with_bound` calls
:func:`search` when ``max_lifted >= 2``, after the one-lifted search, whose
plan is a plan of this model too and so its first upper bound.

Model
-----
- A state is ``(occupied cells, lifted cells, target cell)``. A lifted pod
  still occupies its cell (nothing slides onto it) and holds one robot; at
  most ``max_lifted`` pods, the target included, are lifted at once.
- Moves (each a run of one pod's atomic actions, so every atomic plan is a
  sequence of moves and the optimum over moves is the optimum over atomic
  actions):

  - MOVE: slide a pod along a shortest path through free cells to any cell
    it reaches, lifting it first if it stands (``beta``), ``alpha`` per
    cell; it stays lifted;
  - DIG: the same to the nearest boundary cell it reaches (or where it
    stands on one), then out of the block (``gamma``);
  - LOWER (free): only when ``max_lifted`` pods are lifted, so that another
    can be. Postponing a LOWER never costs more (a lowered pod lifted again
    pays ``beta`` twice), so lowering only at the cap loses no plan;
  - GOAL: the target slid to the nearest boundary cell it reaches.

  Pods still lifted at the end are lowered where they are.
- What a second lifted pod buys: a pod that must move twice, with other
  moves between, pays ``beta`` once instead of twice, and the target may
  wait lifted part-way out.

Heuristic (admissible and consistent)
-------------------------------------
``h = beta * [target standing] + SP``: SP is the cheapest walk from the
target to a boundary cell, entering a free cell costing ``alpha`` and an
occupied one ``alpha + c``. A standing pod must still be lifted and then
leave its cell by sliding or, on the boundary, by a dig where it stands:
``c = beta + alpha`` off the boundary, ``beta + min(alpha, gamma)`` on it.
A lifted pod pays the same without ``beta``. A move of another pod off
``u`` lowers only ``u``'s charge, by at most the move's cost; a LOWER only
raises charges; a move of the target by ``d`` cells lowers SP by at most
``alpha * d``. SP is a Dijkstra over the cells (plain Python: this model is
an option, and its planning time is measured in docs/planner.md).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Sequence
from typing import Any

from fc_digout.plan import FREE, Action, ActionType, CostWeights
from planner_node.block import Block, cells_of, free_layers, shortest_path

MOVE, DIG, LOWER, GOAL = "move", "dig", "lower", "goal"

Move = tuple[Any, int, int]
"""One move of the search: (its kind, from cell, to cell)."""


def lower_bound(block: Block, occupied: int, lifted: int, target: int, w: CostWeights) -> float:
    """The heuristic ``h`` of a state (see the module docstring)."""
    standing = 0.0 if lifted >> target & 1 else w.beta
    if block.boundary >> target & 1:
        return standing
    enter_inner, enter_edge = w.alpha + w.alpha, w.alpha + min(w.alpha, w.gamma)  # entering a lifted pod's cell
    dist = {target: 0.0}
    heap = [(0.0, target)]
    while heap:
        d, cell = heapq.heappop(heap)
        if d > dist[cell]:
            continue
        if block.boundary >> cell & 1:
            return standing + d
        for nb in block.neighbours[cell]:
            step = w.alpha
            if occupied >> nb & 1:
                step = enter_edge if block.boundary >> nb & 1 else enter_inner
                if not lifted >> nb & 1:
                    step += w.beta
            if d + step < dist.get(nb, math.inf):
                dist[nb] = d + step
                heapq.heappush(heap, (d + step, nb))
    return math.inf  # no boundary cell reachable at all: no plan


class _Stop(Exception):
    """A budget ran out within an expansion; the message says which."""


def search(block: Block, occupied: int, target: int, w: CostWeights, max_lifted: int, max_expansions: int,
           max_states: int, upper: float, over: Callable[[], str], cancel: Callable[[], bool] | None,
           tie: float) -> tuple[list[Move] | None, str, int, float]:
    """A* over moves from ``occupied`` (nothing lifted) to the target lifted
    on a boundary cell, pruned at ``upper`` (the cost of a plan known).

    ``over()`` names a spent budget of the caller (time), "" while there is
    none; it is polled before every pop and every pod of an expansion. The
    search also stops after ``max_expansions`` expansions, once it has
    queued ``max_states`` states, or when ``cancel()`` says so. ``tie``: f
    values closer than this are ties, taken lowest h first, then in the
    order queued.

    Returns ``(moves, stopped, expanded, lower)``: the moves ``(kind, cell,
    end cell)`` of a plan cheaper than ``upper`` by more than ``tie``, or
    None if none was found; ``stopped`` is "" when the search finished
    (then no plan of this model beats the result by more than ``tie``) or
    says which budget stopped it; ``lower`` is a lower bound on this
    model's optimum (when stopped, the largest f expanded, which is the
    least f left up to one tie unit).
    """
    alpha, beta, gamma, full, boundary = w.alpha, w.beta, w.gamma, block.full, block.boundary
    shift = full.bit_length()

    def pack(occ: int, lifted: int, t: int) -> int:
        return (((lifted << shift) | t) << shift) | occ

    start = pack(occupied, 0, target)
    best_g = {start: 0.0}
    parent: dict[int, tuple[int, tuple[str, int, int]]] = {}
    goal: tuple[int, tuple[str, int, int]] | None = None
    goal_cost = upper - tie
    closed: set[int] = set()
    counter = 0
    h0 = lower_bound(block, occupied, 0, target, w)
    heap = [(round(h0 / tie), h0, 0, start, 0.0)]

    def check() -> None:
        reason = over()
        if reason:
            raise _Stop(reason)
        if len(best_g) > max_states:
            raise _Stop(f"state budget of {max_states} queued states hit")

    def push(occ: int, lifted: int, t: int, g: float, via: int, move: tuple[str, int, int]) -> None:
        nonlocal counter
        key = pack(occ, lifted, t)
        if g >= best_g.get(key, math.inf) or key in closed:
            return
        h = lower_bound(block, occ, lifted, t, w)
        if g + h >= goal_cost:
            return
        best_g[key] = g
        parent[key] = (via, move)
        counter += 1
        heapq.heappush(heap, (round((g + h) / tie), h, counter, key, g))

    expanded, stopped, lower = 0, "", h0
    try:
        while heap:
            check()
            _, h, _, key, g = heapq.heappop(heap)
            f = g + h
            if f >= goal_cost:
                break
            if key in closed or g > best_g[key]:
                continue
            lower = max(lower, f)
            if expanded >= max_expansions:
                stopped = f"node budget of {max_expansions} expansions hit"
                break
            if cancel is not None and cancel():
                stopped = "cancelled"
                break
            closed.add(key)
            expanded += 1
            occ, t = key & full, key >> shift & full
            lifted = key >> (2 * shift)
            free = full & ~occ
            at_cap = bin(lifted).count("1") >= max_lifted
            for u in cells_of(occ):
                standing = not lifted >> u & 1
                if standing and at_cap:
                    continue
                check()
                base = g + (beta if standing else 0.0)
                layers = free_layers(block, u, free)
                exit_ = (0, u) if boundary >> u & 1 else next(
                    ((i + 1, next(cells_of(layer & boundary))) for i, layer in enumerate(layers) if layer & boundary),
                    None)
                rest = lifted & ~(1 << u)
                if u == t:
                    if exit_ is not None and base + alpha * exit_[0] < goal_cost:
                        goal_cost = base + alpha * exit_[0]
                        goal = (key, (GOAL, u, exit_[1]))
                elif exit_ is not None:
                    push(occ ^ (1 << u), rest, t, base + alpha * exit_[0] + gamma, key, (DIG, u, exit_[1]))
                for i, layer in enumerate(layers):
                    for v in cells_of(layer):
                        push(occ ^ (1 << u) ^ (1 << v), rest | (1 << v), v if u == t else t, base + alpha * (i + 1),
                             key, (MOVE, u, v))
            if at_cap:
                for u in cells_of(lifted):
                    push(occ, lifted ^ (1 << u), t, g, key, (LOWER, u, u))
    except _Stop as stop:
        stopped = str(stop)
    if goal is None:
        return None, stopped, expanded, (lower if stopped else upper)
    moves = [goal[1]]
    key = goal[0]
    while key != start:
        key, move = parent[key]
        moves.append(move)
    moves.reverse()
    return moves, stopped, expanded, (lower if stopped else goal_cost)


def write_moves(block: Block, occupancy: tuple[int, ...], moves: Sequence[Move]) -> list[list[Action]]:
    """Replay moves on the real occupancy and spell each out as atomic
    actions, one list per move; pods other than the target still lifted at
    the end get a LOWER each."""
    pods = list(occupancy)
    occupied = sum(1 << cell for cell, pod in enumerate(pods) if pod != FREE)
    lifted: set[int] = set()  # cells of lifted pods
    written = []
    for kind, u, end in moves:
        pod = pods[u]
        if kind == LOWER:
            lifted.discard(u)
            written.append([Action(ActionType.LOWER, pod, u, u)])
            continue
        actions = [] if u in lifted else [Action(ActionType.LIFT, pod, u, u)]
        cells = shortest_path(block, u, end, block.full & ~occupied)
        actions += [Action(ActionType.SLIDE, pod, a, b) for a, b in zip(cells, cells[1:])]
        pods[u], lifted = FREE, lifted - {u}
        occupied &= ~(1 << u)
        if kind == DIG:
            actions.append(Action(ActionType.DIG, pod, end, -1))
        else:
            pods[end] = pod
            occupied |= 1 << end
            lifted.add(end)
        written.append(actions)
        if kind == GOAL:
            written += [[Action(ActionType.LOWER, pods[c], c, c)] for c in sorted(lifted - {end})]
    return written
