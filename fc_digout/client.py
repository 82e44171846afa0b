"""The simulator's side of the ``PlanDigout`` service: one plan at a time,
asked again when the planner is slow or comes back, given up on after an
outage.

:class:`PlannerClient` waits for each answer on a hidden node of its own
(``_fc_sim_node_planner_client``): its wait set holds one client, not the
simulator node's services and topics, which makes each round trip cheaper,
and no other callback runs in the middle of an event. The leading
underscore hides it: ``ros2 node list`` shows the simulator as one node,
``--all`` both.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from fc_digout.messages import plan_from_response, request_to_msg
from fc_digout.plan import DigoutRequest, Plan, PlannerUnavailable
from msgs_schema.srv import PlanDigout

CLIENT_NODE = "_fc_sim_node_planner_client"
"""The hidden helper node the client asks from."""


class PlannerClient:
    """Plans from the ``service`` on ``context``.

    ``timeout_s`` and ``outage_s`` (attributes, changeable between plans):
    a request unanswered for ``timeout_s`` is sent again, and at once when
    the service comes back after it was gone (a respawned planner never
    saw it); after ``outage_s`` without an answer :meth:`plan` raises
    PlannerUnavailable. Each retry is counted in ``timeouts``, logged
    through ``warn`` and reported through ``diagnose(level, message)``
    (OK again once the service answers); ``now_s`` gives the sim time the
    messages name. ``check_stop`` is called while waiting, so that a
    caller's stop request can end the wait by raising.
    """

    def __init__(self, context: Context, service: str, timeout_s: float, outage_s: float, *,
                 warn: Callable[[str], None], diagnose: Callable[[bytes, str], None],
                 now_s: Callable[[], float], check_stop: Callable[[], None]):
        self.service, self.timeout_s, self.outage_s = service, timeout_s, outage_s
        self.timeouts = 0
        self._warn, self._diagnose, self._now_s, self._check_stop = warn, diagnose, now_s, check_stop
        self._node = rclpy.create_node(CLIENT_NODE, context=context, start_parameter_services=False,
                                       enable_rosout=False)
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self._node)
        self._client = self._node.create_client(PlanDigout, service)

    def ready(self) -> bool:
        """Whether a server of the service is up."""
        return self._client.service_is_ready()

    def wait_for_service(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for a server; whether one came."""
        return self._client.wait_for_service(timeout_sec=timeout_s)

    def plan(self, request: DigoutRequest) -> Plan:
        """The planner's answer to ``request`` (see the class docstring for
        retries); PlannerUnavailable after ``outage_s`` without one, or
        ("shutting down") when the context shuts down meanwhile."""
        per_try, outage = self.timeout_s, self.outage_s
        msg = request_to_msg(request)
        t0 = sent = time.monotonic()
        future, gone = self._client.call_async(msg), False
        while not future.done():
            self._check_stop()
            try:
                self._executor.spin_once(timeout_sec=0.01)
            except ExternalShutdownException:  # a signal: not a failed plan, the run stops
                raise PlannerUnavailable("shutting down") from None
            now, ready = time.monotonic(), self.ready()
            back, gone = gone and ready, not ready
            if not back and now - sent < per_try and now - t0 < outage or future.done():
                continue
            self._client.remove_pending_request(future)
            who = self.server()
            if not back:
                self.timeouts += 1
                if now - t0 >= outage:
                    self._diagnose(DiagnosticStatus.ERROR, f"{who} did not answer for {now - t0:.0f} s")
                    raise PlannerUnavailable(f"planner {who} did not answer for {now - t0:.0f} s "
                                             f"(planner_outage_s {outage:g}); stopping the run")
                self._warn(f"planner {who} did not answer within {per_try:g} s "
                           f"({now - t0:.0f} s in all, t={self._now_s():g} s); asking again")
                self._diagnose(DiagnosticStatus.WARN, f"{who} did not answer for {now - t0:.0f} s")
            else:
                self._warn(f"planner {who} is back; asking it again (t={self._now_s():g} s)")
            future, sent = self._client.call_async(msg), now
        if time.monotonic() - t0 > per_try:
            self._diagnose(DiagnosticStatus.OK, f"{self.service} answers again")
        return plan_from_response(future.result())

    def server(self) -> str:
        """``<node> (<service>)``: the node that serves the service, as the graph lists it."""
        node = self._node
        for name, ns in node.get_node_names_and_namespaces():
            try:
                served = node.get_service_names_and_types_by_node(name, ns)
            except Exception:  # noqa: BLE001 - the node left the graph meanwhile
                continue
            if any(s == self.service for s, _ in served):
                return f"{ns.rstrip('/')}/{name} ({self.service})"
        return f"{self.service} (no node serves it now)"

    def destroy(self) -> None:
        self._executor.shutdown()
        self._node.destroy_node()
