"""The bridge's Parameters panel: the served nodes' parameters as Foxglove
names them (``/<node>.<name>``), with the values last known, and the sets
an operator sends through each node's ``set_parameters`` service, as ``ros2
param set`` does.

A set is answered at once with the value in force; the node's answer
follows as a parameter update: the new value, or, refused (or unanswered
within ``set_timeout_s``), the old one again and an error status with the
node's reason. The SDK's thread reads values and sends sets and never waits
on the graph; the executor's thread takes the nodes' values and answers.
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING

import foxglove
from foxglove.websocket import StatusLevel, WebSocketServer
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterValue
from rcl_interfaces.srv import SetParameters

from fc_foxglove.convert import to_foxglove, to_ros

if TYPE_CHECKING:
    from rclpy.client import Client
    from rclpy.task import Future


class Parameters:
    """The parameters of the nodes ``setters`` holds a ``set_parameters``
    client of, served through ``server``; a set waits at most ``timeout_s()``
    wall seconds on ``clock`` (read at each :meth:`check`: it may change at
    run time). Every method may be called from either thread."""

    def __init__(self, setters: Mapping[str, Client], server: WebSocketServer, timeout_s: Callable[[], float],
                 clock: Callable[[], float] = time.monotonic):
        self._setters, self._server, self._timeout_s, self._clock = setters, server, timeout_s, clock
        self._values: dict[str, tuple[str, str, ParameterValue]] = {}  # key -> (node, name, value)
        self._sets: dict[str, tuple[Future, float, ParameterValue]] = {}  # key -> (future, sent, old value)
        self._lock = threading.Lock()

    def update(self, node: str, values: Iterable[tuple[str, ParameterValue]], publish: bool = False) -> None:
        """The values ``node`` reports, by name; ``publish``: send them to the
        clients as parameter updates (changes, not a listing)."""
        keyed = [(f"/{node}.{name}", name, value) for name, value in values]
        with self._lock:
            self._values.update({key: (node, name, value) for key, name, value in keyed})
        if publish and keyed:
            self._server.publish_parameter_values([to_foxglove(key, value) for key, _, value in keyed])

    def get(self, keys: Iterable[str]) -> list[foxglove.Parameter]:
        """The values last known of ``keys`` (every one, sorted, when empty); unknown keys are left out."""
        with self._lock:
            keys = list(keys) or sorted(self._values)
            return [to_foxglove(k, self._values[k][2]) for k in keys if k in self._values]

    def set(self, param: foxglove.Parameter, request_id: str | None = None) -> None:
        """Send ``param`` to its node; an error status (``request_id``'s) when it cannot be sent."""
        if reason := self._send(param):
            self._server.publish_status(f"{param.name}: {reason}", StatusLevel.Error, id=request_id)

    def _send(self, param: foxglove.Parameter) -> str:
        """Why ``param`` cannot be sent, or '' once it is."""
        with self._lock:
            known = self._values.get(param.name)
        if known is None:
            return "no such parameter"
        node, name, old = known
        value = to_ros(old.type, param.get_value())
        if value is None:
            return f"value {param.get_value()!r} does not fit the parameter's type"
        request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=value)])
        future = self._setters[node].call_async(request)
        with self._lock:
            self._sets[param.name] = (future, self._clock(), old)
        future.add_done_callback(functools.partial(self._answered, param.name, value))
        return ""

    def _answered(self, key: str, value: ParameterValue, future: Future) -> None:
        with self._lock:
            pending = self._sets.get(key)
            if pending is None or pending[0] is not future:
                return  # given up already, or a later set of the same parameter is in flight
            del self._sets[key]
            node, name, old = self._values[key]
        answer = future.result()
        results = list(answer.results) if answer is not None else []
        if len(results) != 1:
            self._refused(key, old, f"/{node}/set_parameters gave {len(results)} results for one set")
        elif results[0].successful:
            self.update(node, [(name, value)], publish=True)
        else:
            self._refused(key, old, results[0].reason or "refused")

    def check(self) -> None:
        """Give up the sets unanswered for ``timeout_s()``."""
        limit, now = self._timeout_s(), self._clock()
        with self._lock:
            late = [(k, self._values[k][0], f, old) for k, (f, sent, old) in self._sets.items() if now - sent > limit]
            for key, _, _, _ in late:
                del self._sets[key]
        for key, node, future, old in late:
            self._setters[node].remove_pending_request(future)
            self._refused(key, old, f"/{node}/set_parameters did not answer within {limit:g} s")

    def _refused(self, key: str, old: ParameterValue, reason: str) -> None:
        self._server.publish_status(f"{key}: {reason}", StatusLevel.Error)
        self._server.publish_parameter_values([to_foxglove(key, old)])
