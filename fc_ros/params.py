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
:func:`check_overrides`, once a node has declared everything, refuses start-up
values (``-p``, params files) for names it never declared: rclpy ignores them.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from fc_tunables import Tunable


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
    choices: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if (self.lower is None) != (self.upper is None):
            raise ValueError(f"parameter {self.name}: a range needs both bounds")

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.choices:
            d.additional_constraints = f"one of {', '.join(self.choices)}"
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
        if self.choices and value not in self.choices:
            return f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}"
        if isinstance(self.default, float) and isinstance(value, float):
            if not math.isfinite(value):
                return f"{self.name} must be finite, got {value}"
        if self.lower is not None and self.upper is not None and isinstance(value, (int, float)) \
                and not isinstance(value, bool):
            if not self.lower <= value <= self.upper:
                return f"{self.name} must be in [{self.lower}, {self.upper}], got {value}"
        return None


def tunable_spec(t: Tunable) -> ParamSpec:
    """The owner node's parameter for tunable ``t`` (fc_tunables): its
    description, its accepted range, its default theta_0 as the start value."""
    return ParamSpec(t.name, round(t.default) if t.integer else float(t.default), t.description, *t.accepted)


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


def start_overrides(node: Node) -> set[str]:
    """Names given a value at start-up (``-p name:=value``, params files), as
    rcl parsed them from the node's arguments (through ``Node.handle``, as
    rclpy itself reads them when the node is made; rclpy keeps them in a
    private attribute only). A node made with ``parameter_overrides=`` has
    those too, which this does not see."""
    from rclpy.parameter import Parameter

    with node.handle:
        return set(node.handle.get_parameters(Parameter))


def check_overrides(node: Node) -> None:
    """Refuse start-up overrides (:func:`start_overrides`) of parameters
    ``node`` has not declared; call it once every parameter is declared
    (rclpy ignores an override no declaration reads; the public way to see
    them, ``automatically_declare_parameters_from_overrides=True``, would
    declare each without its descriptor before :func:`declare` could).
    Raises ValueError naming each unknown name with the declared names
    closest to it (all declared names when none is close).
    """
    declared = node.list_parameters([], 0).names
    unknown = sorted(name for name in start_overrides(node) if not node.has_parameter(name))
    if not unknown:
        return
    close = {name: difflib.get_close_matches(name, declared, n=3) for name in unknown}
    hints = ", ".join(f"{name} (did you mean {' or '.join(close[name])}?)" if close[name] else name for name in unknown)
    listing = "" if any(close.values()) else f"; {node.get_name()} declares {', '.join(sorted(declared))}"
    raise ValueError(f"unknown parameter{'s' if len(unknown) > 1 else ''} {hints}{listing}")
