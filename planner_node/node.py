"""ROS 2 adapter for the digout planner: serves ``msgs_schema/srv/PlanDigout``.

Parameters alpha, beta, gamma (plan cost weights), the search budget and
the model (``max_lifted``) change at run time through the standard
parameter services (``ros2 param set /planner_node gamma 12.0``); a change
applies to the next request, never to one being planned. Out-of-range or non-finite values are rejected with a
reason and change nothing.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from fc_digout.messages import plan_to_response, request_from_msg
from fc_digout.plan import CostWeights
from fc_ros.launch import run_node
from fc_ros.params import ParamSpec, declare, tunable_spec, values
from fc_tunables import TUNABLES
from msgs_schema.srv import PlanDigout
from planner_node.search import MAX_EXPANSIONS, MAX_LIFTED, TIME_BUDGET_S, plan_with_bound

PARAMS = (
    tunable_spec(TUNABLES["alpha"]),
    ParamSpec("beta", 1.0, "Cost of one LIFT: 1 counts actions; fc-run --weights seconds sets its robot-seconds "
              "(5.69 at the default kinematics)", 0.0, 10.0),
    tunable_spec(TUNABLES["gamma"]),
    ParamSpec("max_expansions", MAX_EXPANSIONS, "Search nodes expanded per request (deterministic budget)",
              100, 50_000_000),
    ParamSpec("time_budget_ms", TIME_BUDGET_S * 1000.0, "Wall time per request: a hang guard at the default; "
              "set 40 to answer within 50 ms on a live floor (docs/planner.md); a plan it cuts short depends "
              "on machine load", 1.0, 600_000.0),
    ParamSpec("max_lifted", 1, "Pods the search may hold lifted at once, each on its own robot: 1 one at a "
              "time, 2+ the paper's multi-robot model (docs/planner.md)", 1, MAX_LIFTED),
    ParamSpec("service_name", "/plan_digout", "Name of the PlanDigout service", read_only=True),
)


class PlannerNode(Node):
    """Serves digout plans with the current cost weights."""

    def __init__(self, **kwargs):
        super().__init__("planner_node", **kwargs)
        declare(self, PARAMS)
        self._settings = values(self, PARAMS)
        self.add_post_set_parameters_callback(self._on_params_set)
        self.create_service(PlanDigout, self._settings["service_name"], self._serve)
        self.plans_served = 0

    def _on_params_set(self, params) -> None:
        # The next request reads the new values; a request in progress kept its own.
        self._settings = values(self, PARAMS)

    @property
    def weights(self) -> CostWeights:
        s = self._settings
        return CostWeights(s["alpha"], s["beta"], s["gamma"])

    def _serve(self, req: PlanDigout.Request, res: PlanDigout.Response) -> PlanDigout.Response:
        s = self._settings
        plan, lower_bound = plan_with_bound(
            request_from_msg(req),
            self.weights,
            max_expansions=s["max_expansions"],
            time_budget_s=s["time_budget_ms"] / 1000.0,
            max_lifted=s["max_lifted"],
        )
        self.plans_served += 1
        return plan_to_response(plan, res, lower_bound)


def main(args=None) -> int:
    return run_node("planner_node", PlannerNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
