"""Planners for simulator tests: a small greedy one (not the project's A*) and one that fails in turn.

``greedy_plan(request)`` clears a shortest path from the target to the block
edge: each obstructing pod is slid aside into a free cell off the path, or,
when that costs more under the weights (or no cell is free), slid out along
the cleared path and dug. Then the target slides to the edge. Plans are
legal by construction; one robot per dug pod, robot 0 for the rest.
"""

from __future__ import annotations

import collections

from fc_digout.plan import FREE, Action, ActionType, CostWeights, DigoutRequest, Plan, PlanStatus

DEFAULT_WEIGHTS = CostWeights()


def greedy_plan(request: DigoutRequest, weights: CostWeights = DEFAULT_WEIGHTS) -> Plan:
    rows, cols = request.rows, request.cols
    occ = list(request.occupancy)
    if request.target_pod not in occ:
        return Plan(PlanStatus.BAD_REQUEST, reason="target not in block")
    w = request.weights or weights
    bnd = request.boundary_mask()
    start = occ.index(request.target_pod)

    def nbrs(c):
        r, k = divmod(c, cols)
        for dr, dk in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            if 0 <= r + dr < rows and 0 <= k + dk < cols:
                yield (r + dr) * cols + k + dk

    # 0-1 BFS: path from the target to the edge crossing the fewest pods.
    dist, prev = {start: 0}, {start: None}
    dq = collections.deque([start])
    while dq:
        c = dq.popleft()
        for n in nbrs(c):
            d = dist[c] + (occ[n] != FREE)
            if n not in dist or d < dist[n]:
                dist[n], prev[n] = d, c
                (dq.appendleft if occ[n] == FREE else dq.append)(n)
    exit_cell = min((c for c in dist if bnd[c]), key=lambda c: (dist[c], c))
    path = []
    c = exit_cell
    while c is not None:
        path.append(c)
        c = prev[c]
    path.reverse()  # target ... exit
    on_path = set(path)
    actions, step, robot = [], 0, 1

    def act(t, pod, src, dst, rb):
        nonlocal step
        actions.append(Action(t, pod, src, dst, rb, step))
        step += 1

    # Clear obstructions from the exit inward.
    for i in range(len(path) - 1, 0, -1):
        c = path[i]
        pod = occ[c]
        if pod == FREE:
            continue
        side = [n for n in nbrs(c) if occ[n] == FREE and n not in on_path]
        slide_cost = w.beta + w.alpha
        dig_cost = w.beta + w.alpha * (len(path) - 1 - i) + w.gamma
        if side and slide_cost <= dig_cost:
            act(ActionType.LIFT, pod, c, c, 0)
            act(ActionType.SLIDE, pod, c, side[0], 0)
            act(ActionType.LOWER, pod, side[0], side[0], 0)
            occ[c], occ[side[0]] = FREE, pod
        else:
            act(ActionType.LIFT, pod, c, c, robot)
            cur = c
            for nxt in path[i + 1:]:
                act(ActionType.SLIDE, pod, cur, nxt, robot)
                cur = nxt
            act(ActionType.DIG, pod, cur, -1, robot)
            occ[c] = FREE
            robot += 1
    act(ActionType.LIFT, request.target_pod, start, start, 0)
    for a, b in zip(path, path[1:]):
        act(ActionType.SLIDE, request.target_pod, a, b, 0)
    plan = Plan(PlanStatus.OK, actions=actions, weights=w)
    plan.cost = w.alpha * plan.n_slide + w.beta * plan.n_lift + w.gamma * plan.n_dig
    return plan


def failing_planner():
    """A planner that fails in every way a planner can, in turn: no plan, an
    exception, budget out with no plan, an illegal plan (the greedy plan less
    its first action), then a good greedy plan."""
    calls = {"n": 0}

    def plan(request: DigoutRequest) -> Plan:
        calls["n"] += 1
        k = calls["n"] % 5
        if k == 1:
            return Plan(PlanStatus.NO_PLAN, reason="none")
        if k == 2:
            raise RuntimeError("planner bug")
        if k == 3:
            return Plan(PlanStatus.BUDGET_EXHAUSTED, reason="out of budget")
        result = greedy_plan(request)
        if k == 4:
            result.actions = result.actions[1:]
        return result

    return plan
