"""Checks of untrusted values (a tuner's state file, its settings): finite numbers,
JSON objects with exactly the expected fields, dataclass fields by their annotation.
Each raises ValueError naming the field that fails."""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import MISSING, fields
from typing import Any


def finite(value: float, what: str) -> float:
    """``value`` as a float; ValueError naming ``what`` when it is not finite."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite, got {value}")
    return value


def clip01(x: float) -> float:
    """``x`` projected onto [0, 1]."""
    return min(1.0, max(0.0, x))


def json_object(raw: object, where: str, keys: Collection[str], optional: Collection[str] = ()) -> dict[str, Any]:
    """``raw`` as a JSON object with exactly ``keys`` (those in ``optional`` may be missing)."""
    if not isinstance(raw, dict):
        raise ValueError(f"{where or 'the state'} must be an object, got {raw!r}")
    prefix = f"{where}." if where else ""
    unknown = sorted(map(str, set(raw) - set(keys)))
    if unknown:
        raise ValueError(f"{prefix}{unknown[0]}: unknown field")
    missing = sorted(set(keys) - set(optional) - set(raw))
    if missing:
        raise ValueError(f"{prefix}{missing[0]}: missing")
    return raw


def json_number(raw: object, where: str) -> float:
    """A finite JSON number (not a bool) as a float."""
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise ValueError(f"{where} must be a number, got {raw!r}")
    return finite(raw, where)


def dataclass_fields(cls: type, raw: object, where: str) -> dict[str, Any]:
    """``raw`` checked against the fields of dataclass ``cls`` (annotated str,
    bool, int, float or float | None): the keyword arguments to build it with."""
    fs = {f.name: f for f in fields(cls)}
    kwargs = json_object(raw, where, fs, {name for name, f in fs.items() if f.default is not MISSING})
    for key, value in kwargs.items():
        kind, label = str(fs[key].type), f"{where}.{key}"
        if kind in ("float", "float | None"):
            if not (value is None and kind == "float | None"):
                json_number(value, label)
        elif not isinstance(value, {"str": str, "bool": bool, "int": int}[kind]) or (
                kind == "int" and isinstance(value, bool)):
            raise ValueError(f"{label} must be a {kind}, got {value!r}")
    return kwargs
