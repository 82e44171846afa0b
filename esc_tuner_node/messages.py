"""The tuner's ROS messages: ``/esc/state`` for a step, the window a
``/throughput`` message carries and the value a parameter event carries."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from rcl_interfaces.msg import Parameter, ParameterType

from esc_tuner_node.esc import ParameterState
from esc_tuner_node.lockstep import Step
from fc_ros.time import to_msg, to_s
from msgs_schema.msg import EscParameter, EscState, Throughput


def parameter_msg(s: ParameterState, set_ok: bool, reason: str) -> EscParameter:
    return EscParameter(
        node=s.node, name=s.name, lower=s.lower, upper=s.upper, omega=s.omega, theta_hat=s.theta_hat,
        dither=s.dither, amplitude=s.amplitude, applied=s.applied, applied_raw=s.applied_raw, high_passed=s.high_passed,
        demodulated=s.demodulated, gradient=s.gradient, set_ok=set_ok, reason=reason)


def state_msg(step: Step, states: Sequence[ParameterState], sets: Mapping[int, tuple[bool, str]], run_id: str,
              active: bool, nominal: float | None) -> EscState:
    """``/esc/state`` for ``step``: each parameter's state with its (set_ok,
    reason), from ``sets`` by index (the answers to the step's sets; one not
    there: set for an active tuner's update, else not, with the step's hold
    reason), the throughput measured, and normalised by ``nominal`` (NaN
    without one or without a throughput)."""
    y = step.y
    msg = EscState(run_id=run_id, update_index=step.index, active=active, throughput=float(y),
                   throughput_normalised=float(y / nominal) if nominal and math.isfinite(y) else math.nan)
    msg.header.stamp = to_msg(step.t)
    default = (active and not step.hold_reason, step.hold_reason)
    msg.parameters = [parameter_msg(s, *sets.get(i, default)) for i, s in enumerate(states)]
    return msg


def window_row(msg: Throughput) -> dict[str, Any] | None:
    """The window of a ``/throughput`` message as :class:`esc_tuner_node.intake.WindowIntake`
    takes it (``t_start``, ``t_end``: sim seconds; ``completed``); None for a bad one: a
    ``rate_per_hour`` NaN or negative, or an end not after the start."""
    t_end, t_start = to_s(msg.window_end), to_s(msg.window_start)
    if not math.isfinite(msg.rate_per_hour) or msg.rate_per_hour < 0 or t_end <= t_start:
        return None
    return {"t_start": t_start, "t_end": t_end, "completed": msg.completed}


def event_value(param: Parameter) -> float:
    """The number a changed parameter of a ``/parameter_events`` message holds (a double or an integer)."""
    v = param.value
    return float(v.double_value if v.type == ParameterType.PARAMETER_DOUBLE else v.integer_value)
