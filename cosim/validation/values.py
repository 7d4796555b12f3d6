"""Values of model variables as the checks compare them: start values, other values, equality.

Real, Integer, Enumeration and Boolean values are handled as Python floats (as
:meth:`~cosim.validation.harness.Instance.observe` reads them); String variables are not.
"""

from __future__ import annotations

import math

from fmpy.model_description import ModelVariable

__all__ = ["NUMERIC", "other_value", "same", "set_value", "shown", "start_of"]

NUMERIC = ("Real", "Float64", "Integer", "Enumeration", "Boolean")


def start_of(v: ModelVariable) -> float | None:
    """The start value of ``v`` as a float (Boolean ``true`` is 1.0), None without one."""
    if v.start is None:
        return None
    text = str(v.start).strip()
    if v.type == "Boolean":
        return 1.0 if text in ("true", "1") else 0.0
    return float(text)


def same(a: float, b: float) -> bool:
    """Equal as values (any NaN equals any NaN; 0.0 equals -0.0)."""
    return a == b or (math.isnan(a) and math.isnan(b))


def shown(v: ModelVariable, value: float) -> str:
    """``value`` as ``v``'s type writes it (``true``, ``3``, ``0.1``)."""
    if v.type == "Boolean":
        return "true" if value else "false"
    if v.type in ("Integer", "Enumeration") and math.isfinite(value):
        return str(int(value))
    return repr(value)


def other_value(v: ModelVariable, value: float | None = None) -> float:
    """A value of ``v`` different from ``value`` (default its start value), inside its min/max
    when given."""
    start = (start_of(v) if value is None else value) or 0.0
    if v.type == "Boolean":
        return 0.0 if start else 1.0
    low = float(v.min) if v.min is not None else -math.inf
    high = float(v.max) if v.max is not None else math.inf
    if v.type in ("Integer", "Enumeration"):
        candidates: tuple[float, ...] = (start + 1.0, start - 1.0)
    elif not math.isfinite(start):
        candidates = (1.0, -1.0)
    else:
        candidates = (start * 2.0 if start else 1.0, start + 1.0, start * 0.5, start - 1.0)
    for candidate in candidates:
        if low <= candidate <= high and candidate != start:
            return candidate
    return (low + high) / 2.0 if math.isfinite(low + high) else start + 1.0


def set_value(slave: object, v: ModelVariable, value: float) -> None:
    """``fmi2SetReal``, ``fmi2SetInteger`` or ``fmi2SetBoolean`` of one value of ``v``."""
    if v.type in ("Real", "Float64"):
        slave.setReal([v.valueReference], [value])
    elif v.type in ("Integer", "Enumeration"):
        slave.setInteger([v.valueReference], [int(value)])
    else:
        slave.setBoolean([v.valueReference], [bool(value)])
