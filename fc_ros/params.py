"""Declared parameters with descriptors, and the checks every node applies.

Each node lists its parameters as :class:`ParamSpec` rows. :func:`declare`
declares them with a descriptor (description, range, read-only) and installs
two hooks:

- a pre-set hook that turns an integer into a float for a float parameter,
  so ``ros2 param set /planner_node gamma 5`` works as a user expects;
- an on-set hook that rejects non-finite floats and values outside the range
  with a reason, before anything changes (rclpy applies the descriptor range
  first; the hook also covers parameters declared without one) and runs an
  optional whole-set check.

Parameters a node does not list (``use_sim_time``, ...) pass through.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: default (its type fixes the parameter's type), a
    description, an optional inclusive range, and whether it may change after
    start-up."""

    name: str
    default: Any
    description: str
    lower: float | None = None
    upper: float | None = None
    read_only: bool = False

    def __post_init__(self) -> None:
        if (self.lower is None) != (self.upper is None):
            raise ValueError(f"parameter {self.name}: a range needs both bounds")

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.lower is None or self.upper is None or isinstance(self.default, (bool, str)):
            return d
        if isinstance(self.default, int):
            d.integer_range = [IntegerRange(from_value=int(self.lower), to_value=int(self.upper), step=0)]
        else:
            d.floating_point_range = [
                FloatingPointRange(from_value=float(self.lower), to_value=float(self.upper), step=0.0)
            ]
        d.additional_constraints = f"range [{self.lower}, {self.upper}]"
        return d

    def check(self, value: Any) -> str | None:
        """Return why ``value`` is not acceptable, or None."""
        if isinstance(self.default, float) and isinstance(value, float):
            if not math.isfinite(value):
                return f"{self.name} must be finite, got {value}"
        if self.lower is not None and self.upper is not None and isinstance(value, (int, float)) \
                and not isinstance(value, bool):
            if not self.lower <= value <= self.upper:
                return f"{self.name} must be in [{self.lower}, {self.upper}], got {value}"
        return None


Validator = Callable[[dict[str, Any]], str | None]


def declare(node: Node, specs: Sequence[ParamSpec], validate: Validator | None = None) -> None:
    """Declare ``specs`` on ``node`` with descriptors and install the hooks.

    ``validate`` (optional) sees the proposed values by name after the
    per-parameter checks and returns a reason to reject the whole set, or
    None. Raises rclpy's exceptions when a start-up override (``-p``) is of
    the wrong type or out of range: the node must not start on bad input.
    """
    by_name = {s.name: s for s in specs}

    def coerce(params: list[Parameter]) -> list[Parameter]:
        out = []
        for p in params:
            spec = by_name.get(p.name)
            if spec is not None and isinstance(spec.default, float) and p.type_ == Parameter.Type.INTEGER:
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            out.append(p)
        return out

    def on_set(params: list[Parameter]) -> SetParametersResult:
        proposed = {}
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue
            reason = spec.check(p.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            proposed[p.name] = p.value
        if validate is not None and proposed:
            reason = validate(proposed)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_pre_set_parameters_callback(coerce)
    node.add_on_set_parameters_callback(on_set)
    for spec in specs:
        node.declare_parameter(spec.name, spec.default, spec.descriptor())
        reason = spec.check(node.get_parameter(spec.name).value)
        if reason:
            raise ValueError(reason)


def values(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Current values of ``specs`` by name."""
    return {s.name: node.get_parameter(s.name).value for s in specs}
