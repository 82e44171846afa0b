"""Parameter values between ROS (``rcl_interfaces/ParameterValue``) and Foxglove (``foxglove.Parameter``)."""

from __future__ import annotations

from typing import Any

import foxglove
from rcl_interfaces.msg import ParameterType, ParameterValue

_NATIVE = {ParameterType.PARAMETER_BOOL: "bool_value", ParameterType.PARAMETER_INTEGER: "integer_value",
           ParameterType.PARAMETER_DOUBLE: "double_value", ParameterType.PARAMETER_STRING: "string_value",
           ParameterType.PARAMETER_BOOL_ARRAY: "bool_array_value",
           ParameterType.PARAMETER_INTEGER_ARRAY: "integer_array_value",
           ParameterType.PARAMETER_DOUBLE_ARRAY: "double_array_value",
           ParameterType.PARAMETER_STRING_ARRAY: "string_array_value"}


def to_foxglove(name: str, value: ParameterValue) -> foxglove.Parameter:
    """A ROS parameter value as a Foxglove parameter (floats typed as such; an unset or byte-array value as none)."""
    field = _NATIVE.get(value.type)
    if field is None:
        return foxglove.Parameter(name)
    native: Any = getattr(value, field)
    if value.type == ParameterType.PARAMETER_DOUBLE:
        return foxglove.Parameter(name, value=float(native), type=foxglove.ParameterType.Float64)
    if value.type == ParameterType.PARAMETER_DOUBLE_ARRAY:
        return foxglove.Parameter(name, value=[float(v) for v in native], type=foxglove.ParameterType.Float64Array)
    return foxglove.Parameter(name, value=list(native) if field.endswith("_array_value") else native)


def to_ros(kind: int, native: object) -> ParameterValue | None:
    """A value from Foxglove as a ROS value of the parameter's type ``kind``; None when it does not fit."""
    field = _NATIVE.get(kind)
    if field is None:
        return None
    scalar = kind in (ParameterType.PARAMETER_BOOL, ParameterType.PARAMETER_INTEGER,
                      ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_STRING)
    if scalar and isinstance(native, (list, dict)) or not scalar and not isinstance(native, list):
        return None
    items = native if isinstance(native, list) else [native]
    boolean = kind in (ParameterType.PARAMETER_BOOL, ParameterType.PARAMETER_BOOL_ARRAY)
    if not boolean and any(isinstance(x, bool) for x in items):
        return None  # a bool is an int to the field checks: true for an integer would go out as 1
    try:
        if kind == ParameterType.PARAMETER_DOUBLE and isinstance(native, (int, float)) \
                and not isinstance(native, bool):
            native = float(native)
        return ParameterValue(type=kind, check_fields=True, **{field: native})  # field checks: off by default
    except (TypeError, ValueError, AssertionError):
        return None
