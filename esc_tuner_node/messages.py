"""The tuner's ROS messages: ``/esc/state`` for a step, and the value a
parameter event carries."""

from __future__ import annotations

import math
from collections.abc import Sequence

from rcl_interfaces.msg import Parameter, ParameterType

from esc_tuner_node.esc import ParameterState
from esc_tuner_node.lockstep import Step
from fc_ros.time import to_msg
from msgs_schema.msg import EscParameter, EscState


def parameter_msg(s: ParameterState, set_ok: bool, reason: str) -> EscParameter:
    return EscParameter(
        node=s.node, name=s.name, lower=s.lower, upper=s.upper, omega=s.omega, theta_hat=s.theta_hat,
        dither=s.dither, amplitude=s.amplitude, applied=s.applied, applied_raw=s.applied_raw, high_passed=s.high_passed,
        demodulated=s.demodulated, gradient=s.gradient, set_ok=set_ok, reason=reason)


def state_msg(step: Step, states: Sequence[ParameterState], sets: Sequence[tuple[bool, str]], run_id: str,
              active: bool, nominal: float | None) -> EscState:
    """``/esc/state`` for ``step``: each parameter's state with its (set_ok,
    reason), the throughput measured, and normalised by ``nominal`` (NaN
    without one or without a throughput)."""
    y = step.y
    msg = EscState(run_id=run_id, update_index=step.index, active=active, throughput=float(y),
                   throughput_normalised=float(y / nominal) if nominal and math.isfinite(y) else math.nan)
    msg.header.stamp = to_msg(step.t)
    msg.parameters = [parameter_msg(s, ok, reason) for s, (ok, reason) in zip(states, sets)]
    return msg


def event_value(param: Parameter) -> float:
    """The number a changed parameter of a ``/parameter_events`` message holds (a double or an integer)."""
    v = param.value
    return float(v.double_value if v.type == ParameterType.PARAMETER_DOUBLE else v.integer_value)
