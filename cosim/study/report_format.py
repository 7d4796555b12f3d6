"""Formatting shared by the report's modules: numbers, matrices, how a run ended."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..results import is_partial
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


def partial_note(meta: Mapping[str, Any]) -> str:
    """``"partial: interrupted at t = 29.27 s"`` for a partial run (``stopped by an error``
    for one an error in the master stopped), else ``""``."""
    if not is_partial(meta):
        return ""
    at = meta.get("diverged_at")
    how = "stopped by an error" if meta.get("error") else "interrupted"
    return f"partial: {how}" + (f" at t = {fmt(at)} s" if at is not None else "")


def marked(label: str, meta: Mapping[str, Any]) -> str:
    """A run's label for a table cell or a figure title, with its partial note if it has one."""
    note = partial_note(meta)
    return f"{label} ({note})" if note else label


def run_title(name: str, meta: Mapping[str, Any]) -> str:
    """A run's title (its ``[report]`` title) with the component parameters its ``--set``
    overrides changed, so that ``neuro_d --set plant.D=2`` is not titled "D = 3" alone; marked
    when partial."""
    title = meta.get("report", {}).get("title", name)
    components = set(meta.get("components", {}))
    changed = [o for o in meta.get("overrides") or () if o.split(".", 1)[0] in components]
    return marked(title + (f" [--set {', '.join(changed)}]" if changed else ""), meta)


def status(meta: Mapping[str, Any]) -> str:
    """How a run ended, in a few words."""
    if meta.get("failed"):
        return f"failed at initialization ({meta.get('reason', '')})"
    if is_partial(meta):
        return partial_note(meta)
    if meta.get("diverged"):
        return f"diverged at t = {fmt(meta.get('diverged_at'))} s"
    return "completed"


def manifest_entry(saved: Saved) -> dict[str, Any]:
    """A written figure's entry in ``figures/manifest.json``."""
    return {"x_range": list(saved.x_range), "points": saved.points}
