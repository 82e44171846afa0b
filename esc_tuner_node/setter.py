"""Setting the tuned values on their nodes, as ``ros2 param set`` does: one
``/<node>/set_parameters`` request per node and update.

A set unanswered for ``RESEND_S`` is sent again (a respawned node never saw
it; a set is idempotent, and the first answer counts), at once when its
service is first seen (a set sent before it is lost), and one still
unanswered ``timeout_s`` after its service was seen is given up, as is one
whose service is not seen within ``timeout_s``. Time the process itself was
not running (SIGSTOP, a stalled machine) does not count.

Why not ``rclpy.parameter_client.AsyncParameterClient``: it makes six
service clients per node where one is used, has no timeout or resend, and
its ``wait_for_services`` sleeps; docs/esc.md "Setting parameters" gives
the measurement.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future

from esc_tuner_node.operators import Setting

CHECK_PERIOD_S = 0.2
"""Wall seconds between checks of unanswered sets."""
RESEND_S = 1.0
"""Wall seconds after which an unanswered set is sent again."""

Results = dict[int, tuple[bool, str]]
"""Each state's (index in the states sent) (successful, reason)."""


@dataclass
class _Pending:
    futures: list[Future]  # one per send, the first answered counts
    idx: list[int]
    request: SetParameters.Request
    waited_s: float  # for the service to be seen
    answer_s: float  # for the answer, since the service was seen
    tried: float  # monotonic time of the last send
    seen: bool  # the service was ready at the last send or check


class ParameterSetter:
    """Sets states on the nodes they name (``ParameterState.node``), through
    service clients of ``node`` (the tuner's own rclpy node).

    :meth:`send` sends one batch; once every node has answered or given up,
    ``on_done(results)`` is called with each state's (successful, reason).
    ``timeout_s()`` is read at each check (a run-time parameter).
    """

    def __init__(self, node: Node, targets: Iterable[str], timeout_s: Callable[[], float],
                 on_done: Callable[[Results], None]):
        self._node, self._timeout_s, self._on_done = node, timeout_s, on_done
        self._clients = {t: node.create_client(SetParameters, f"/{t}/set_parameters") for t in dict.fromkeys(targets)}
        self._pending: dict[str, _Pending] = {}
        self._results: Results = {}
        self._last_check = time.monotonic()
        node.create_timer(CHECK_PERIOD_S, self._check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def send(self, states: Sequence[Setting]) -> None:
        """Set every state's ``applied_raw`` on its node (a double parameter)."""
        self._results = {}
        by_node: dict[str, list[int]] = {}
        for i, s in enumerate(states):
            by_node.setdefault(s.node, []).append(i)
        for target, idx in by_node.items():
            request = SetParameters.Request(parameters=[
                ParameterMsg(name=states[i].name, value=ParameterValue(
                    type=ParameterType.PARAMETER_DOUBLE, double_value=float(states[i].applied_raw)))
                for i in idx])
            self._pending[target] = _Pending([self._call(target, request)], idx, request, 0.0, 0.0, time.monotonic(),
                                             self._clients[target].service_is_ready())
        if not self._pending:
            self._on_done({})

    def _call(self, target: str, request: SetParameters.Request) -> Future:
        future = self._clients[target].call_async(request)
        future.add_done_callback(lambda f: self._answered(target, request, f))
        return future

    def _answered(self, target: str, request: SetParameters.Request, future: Future) -> None:
        """The first answer to ``request`` (sent once or more); a late answer
        to an earlier batch is not this one's."""
        entry = self._pending.get(target)
        if entry is None or entry.request is not request or future.result() is None:
            return
        del self._pending[target]
        for i, r in zip(entry.idx, future.result().results):
            self._results[i] = (r.successful, r.reason)
        self._finish()

    def _check(self) -> None:
        now = time.monotonic()
        step, self._last_check = now - self._last_check, now
        step = min(step, CHECK_PERIOD_S)  # a check that came late: the process was not running
        limit = self._timeout_s()
        for target, p in list(self._pending.items()):
            client = self._clients[target]
            ready = client.service_is_ready()
            if ready:
                p.answer_s += step
            else:
                p.waited_s += step
            if p.answer_s > limit or p.waited_s > limit:
                del self._pending[target]
                for future in p.futures:
                    client.remove_pending_request(future)
                why = f"no answer from /{target}/set_parameters" if p.answer_s > limit else \
                    f"/{target}/set_parameters is not available"
                for i in p.idx:
                    self._results[i] = (False, why)
                self._node.get_logger().warning(f"{why} within {limit:g} s")
            elif now - p.tried > RESEND_S or (ready and not p.seen):
                p.futures.append(self._call(target, p.request))
                p.tried = now
            p.seen = ready
        self._finish()

    def _finish(self) -> None:
        if not self._pending and self._results:
            results, self._results = self._results, {}
            self._on_done(results)
