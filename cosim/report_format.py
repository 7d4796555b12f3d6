"""Formatting shared by the report's modules: numbers, matrices, how a run ended."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from .plots import Saved


def fmt(value: Any) -> str:
    """A metric as text: 4 significant digits, – for missing or NaN, yes/no for flags."""
    if value is None:
        return "–"
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            return value
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        return f"{value:.4g}"
    return str(value)


def t_change(meta: Mapping[str, Any]) -> float | None:
    """The robot's change time from a run's component parameters (None if there is none)."""
    for comp in meta.get("components", {}).values():
        value = comp.get("parameters", {}).get("t_change")
        if isinstance(value, int | float):
            return float(value)
    return None


def matrix(rows: list[list[float]]) -> str:
    """A nested list as ``[[a, b], [c, d]]`` with 3 significant digits (−0 printed as 0)."""
    return (
        "["
        + ", ".join(
            "[" + ", ".join(f"{v if abs(v) > 1e-9 else 0.0:.3g}" for v in row) + "]" for row in rows
        )
        + "]"
    )


def status(meta: Mapping[str, Any]) -> str:
    """How a run ended, in a few words."""
    if meta.get("failed"):
        return f"failed at initialization ({meta.get('reason', '')})"
    if meta.get("diverged"):
        return f"diverged at t = {fmt(meta.get('diverged_at'))} s"
    return "completed"


def manifest_entry(saved: Saved) -> dict[str, Any]:
    """A written figure's entry in ``figures/manifest.json``."""
    return {"x_range": list(saved.x_range), "points": saved.points}
