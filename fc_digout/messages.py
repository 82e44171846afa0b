"""Conversions between the planner core's types and ``msgs_schema/srv/PlanDigout``.

Used by the planner node (server side) and the simulator's planner client
(client side, ``fc_digout.client``).
No validation here: the core answers BAD_REQUEST for malformed requests.
"""

from __future__ import annotations

import math

from fc_digout.plan import Action, ActionType, CostWeights, DigoutRequest, Plan, PlanStatus
from msgs_schema.msg import DigoutAction
from msgs_schema.srv import PlanDigout


def request_to_msg(request: DigoutRequest) -> PlanDigout.Request:
    msg = PlanDigout.Request(
        rows=request.rows,
        cols=request.cols,
        occupancy=list(request.occupancy),
        boundary=list(request.boundary),
        target_pod=request.target_pod,
    )
    if request.weights is not None:
        msg.override_cost = True
        msg.alpha, msg.beta, msg.gamma = request.weights.alpha, request.weights.beta, request.weights.gamma
    return msg


def request_from_msg(msg: PlanDigout.Request) -> DigoutRequest:
    weights = CostWeights(msg.alpha, msg.beta, msg.gamma) if msg.override_cost else None
    return DigoutRequest(
        rows=msg.rows,
        cols=msg.cols,
        occupancy=tuple(int(v) for v in msg.occupancy),
        target_pod=msg.target_pod,
        boundary=tuple(bool(b) for b in msg.boundary),
        weights=weights,
    )


def plan_to_response(plan: Plan, res: PlanDigout.Response, lower_bound: float = math.nan) -> PlanDigout.Response:
    """Fill ``res`` from ``plan`` and its proven ``lower_bound`` on the optimum
    (``search.plan_with_bound``) and return it. ``cost`` is NaN without actions."""
    res.status = int(plan.status)
    res.reason = plan.reason
    res.actions = [
        DigoutAction(type=int(a.type), pod=a.pod, from_cell=a.src, to_cell=a.dst, robot=a.robot, step=a.step)
        for a in plan.actions
    ]
    res.n_slide, res.n_lift, res.n_lower, res.n_dig = plan.n_slide, plan.n_lift, plan.n_lower, plan.n_dig
    res.cost = float(plan.cost) if plan.actions else math.nan
    res.alpha, res.beta, res.gamma = plan.weights.alpha, plan.weights.beta, plan.weights.gamma
    res.lower_bound = float(lower_bound)
    res.nodes_expanded = plan.nodes_expanded
    res.planning_time_ms = plan.planning_time_ms
    return res


def plan_from_response(res: PlanDigout.Response) -> Plan:
    actions = [
        Action(type=ActionType(a.type), pod=a.pod, src=a.from_cell, dst=a.to_cell, robot=a.robot, step=a.step)
        for a in res.actions
    ]
    return Plan(
        status=PlanStatus(res.status),
        reason=res.reason,
        actions=actions,
        cost=res.cost if actions else math.inf,
        weights=CostWeights(res.alpha, res.beta, res.gamma),
        nodes_expanded=res.nodes_expanded,
        planning_time_ms=res.planning_time_ms,
    )
