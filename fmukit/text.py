"""Numbers and strings written as C and XML literals, exactly (``repr`` round-trips)."""

from __future__ import annotations

import math

__all__ = ["c_double", "c_string", "xml_double"]


def c_double(value: float) -> str:
    """``value`` as a C99 ``double`` literal that reads back bit for bit (NAN, INFINITY)."""
    value = float(value)
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "(-INFINITY)"
    text = repr(value)
    return text if any(ch in text for ch in ".e") else text + ".0"


def c_string(text: str) -> str:
    """``text`` as a C string literal (backslashes and double quotes escaped)."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def xml_double(value: float) -> str:
    """``value`` as an exact, schema-valid xs:double (``repr`` round-trips; INF, -INF, NaN)."""
    value = float(value)
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "INF" if value > 0 else "-INF"
    return repr(value)
