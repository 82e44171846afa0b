"""The bridge's Parameters panel without a graph (fc_foxglove.parameters,
fc_foxglove.convert): values as Foxglove sees them, sets answered, refused,
superseded and given up, through fake service clients and a fake server."""

from __future__ import annotations

import foxglove
import pytest
from rcl_interfaces.msg import ParameterType, ParameterValue, SetParametersResult
from rcl_interfaces.srv import SetParameters

from fc_foxglove.convert import to_foxglove, to_ros
from fc_foxglove.parameters import Parameters

DOUBLE = ParameterType.PARAMETER_DOUBLE


def _double(x: float) -> ParameterValue:
    return ParameterValue(type=DOUBLE, double_value=x)


class Future:
    def __init__(self, request):
        self.request, self.callbacks, self.response = request, [], None

    def add_done_callback(self, callback):
        self.callbacks.append(callback)

    def answer(self, successful: bool, reason: str = ""):
        self.response = SetParameters.Response(results=[SetParametersResult(successful=successful, reason=reason)])
        for callback in self.callbacks:
            callback(self)

    def result(self):
        return self.response


class Setter:
    def __init__(self):
        self.sent, self.removed = [], []

    def call_async(self, request):
        self.sent.append(Future(request))
        return self.sent[-1]

    def remove_pending_request(self, future):
        self.removed.append(future)


class Server:
    def __init__(self):
        self.log = []

    def publish_parameter_values(self, params):
        self.log.append(("values", [(p.name, p.get_value()) for p in params]))

    def publish_status(self, message, level, id=None):
        self.log.append(("status", message, id))


@pytest.fixture
def panel():
    setter, server, now = Setter(), Server(), [0.0]
    params = Parameters({"planner_node": setter}, server, lambda: 5.0, clock=lambda: now[0])
    params.update("planner_node", [("gamma", _double(8.0)), ("service_name", ParameterValue(
        type=ParameterType.PARAMETER_STRING, string_value="/plan_digout"))])
    return params, setter, server, now


def _gamma(value: float) -> foxglove.Parameter:
    return foxglove.Parameter("/planner_node.gamma", value=value, type=foxglove.ParameterType.Float64)


def test_values_convert_both_ways_and_a_value_of_another_type_does_not_fit():
    assert to_foxglove("/n.x", _double(2.0)).get_value() == 2.0
    assert to_foxglove("/n.x", _double(2.0)).type == foxglove.ParameterType.Float64
    assert to_foxglove("/n.x", ParameterValue()).get_value() is None, "not set"
    assert to_ros(DOUBLE, 5) == _double(5.0), "an integer for a float parameter"
    assert to_ros(ParameterType.PARAMETER_INTEGER_ARRAY, [1, 2]).integer_array_value.tolist() == [1, 2]
    assert to_ros(DOUBLE, [5.0]) is None and to_ros(ParameterType.PARAMETER_DOUBLE_ARRAY, 5.0) is None
    # refused, not sent: unchecked, a string or a bool went out as a denormal double (a string for "high" as 2e-323)
    assert to_ros(DOUBLE, "high") is None and to_ros(DOUBLE, True) is None
    assert to_ros(ParameterType.PARAMETER_INTEGER, "x") is None and to_ros(ParameterType.PARAMETER_STRING, 5) is None
    assert to_ros(ParameterType.PARAMETER_NOT_SET, 1) is None
    # a bool is an int to the field checks: refused for integers, kept for bools
    assert to_ros(ParameterType.PARAMETER_INTEGER, True) is None
    assert to_ros(ParameterType.PARAMETER_INTEGER_ARRAY, [1, True]) is None
    assert to_ros(ParameterType.PARAMETER_BOOL, True).bool_value is True
    assert to_ros(ParameterType.PARAMETER_BOOL_ARRAY, [True, False]).bool_array_value == [True, False]


def test_the_panel_gets_what_the_nodes_reported(panel):
    params, _, server, _ = panel
    assert [p.name for p in params.get([])] == ["/planner_node.gamma", "/planner_node.service_name"]
    assert [p.get_value() for p in params.get(["/planner_node.gamma", "/nobody.x"])] == [8.0]
    assert server.log == [], "a listing is not an update"
    params.update("planner_node", [("gamma", _double(6.0))], publish=True)
    assert server.log == [("values", [("/planner_node.gamma", 6.0)])]


def test_a_set_goes_to_the_node_and_its_answer_follows_as_an_update(panel):
    params, setter, server, _ = panel
    params.set(_gamma(5.5), "s1")
    (sent,) = setter.sent
    assert [(p.name, p.value.double_value) for p in sent.request.parameters] == [("gamma", 5.5)]
    assert params.get(["/planner_node.gamma"])[0].get_value() == 8.0, "the value in force until the node answers"
    sent.answer(True)
    assert server.log == [("values", [("/planner_node.gamma", 5.5)])]
    assert params.get(["/planner_node.gamma"])[0].get_value() == 5.5


def test_a_refused_set_sends_the_old_value_again_with_the_nodes_reason(panel):
    params, setter, server, _ = panel
    params.set(_gamma(99.0))
    setter.sent[0].answer(False, "out of range")
    assert server.log == [("status", "/planner_node.gamma: out of range", None),
                          ("values", [("/planner_node.gamma", 8.0)])]


def test_an_answer_without_one_result_is_a_refusal(panel):
    params, setter, server, _ = panel
    params.set(_gamma(5.0))
    (sent,) = setter.sent
    sent.response = SetParameters.Response(results=[])
    for callback in sent.callbacks:
        callback(sent)
    assert server.log == [("status", "/planner_node.gamma: /planner_node/set_parameters gave 0 results for one set",
                           None), ("values", [("/planner_node.gamma", 8.0)])]


def test_what_cannot_be_sent_is_refused_at_once_with_the_requests_id(panel):
    params, setter, server, _ = panel
    params.set(foxglove.Parameter("/planner_node.nothing", value=1.0), "a")
    params.set(foxglove.Parameter("/planner_node.gamma", value=[1.0]), "b")
    params.set(foxglove.Parameter("/planner_node.gamma", value="high"), "c")
    assert setter.sent == []
    assert server.log == [("status", "/planner_node.nothing: no such parameter", "a"),
                          ("status", "/planner_node.gamma: value [1.0] does not fit the parameter's type", "b"),
                          ("status", "/planner_node.gamma: value 'high' does not fit the parameter's type", "c")]


def test_only_the_latest_set_of_a_parameter_is_answered(panel):
    params, setter, server, _ = panel
    params.set(_gamma(4.0))
    params.set(_gamma(3.0))
    first, second = setter.sent
    first.answer(True)
    assert server.log == [], "superseded"
    second.answer(True)
    assert server.log == [("values", [("/planner_node.gamma", 3.0)])]


def test_a_set_unanswered_within_the_timeout_is_given_up(panel):
    params, setter, server, now = panel
    params.set(_gamma(4.0))
    now[0] = 5.0
    params.check()
    assert setter.removed == [] and server.log == []
    now[0] = 5.1
    params.check()
    assert setter.removed == setter.sent
    assert server.log == [("status", "/planner_node.gamma: /planner_node/set_parameters did not answer within 5 s",
                           None), ("values", [("/planner_node.gamma", 8.0)])]
    setter.sent[0].answer(True)
    assert len(server.log) == 2, "an answer after giving up is ignored"
