"""The ablation at velocity level: what the neural network adds to each compensator.

For every compensator (A exact (43), B finite difference (47), C sliding mode (61), D local
optimal (78)) four variants run on the same robot, reference and change at 480 s:

- ``learning on``: the neurocontroller with the learning law (15)-(17);
- ``frozen``: the same with the weights frozen at W⁰ (``learning = false``);
- ``gain-matched PD``: a PD whose gains are the controller's effective linear gains
  (``kind = "matched_pd"``, :func:`cosim.runner.effective_gains`), run as an explicitly
  requested linear law even when the gains are indefinite;
- ``PD 10/5``: the paper's baseline (87), one run shared by all four compensators;
- ``PD + gravity (model-based)``: PD 10/5 plus the gravity torque of the nominal arm (the robot
  before its change), at the neurocontroller's step and torque limit, one shared run;
- ``noisy sensors`` (optional, only where a run exists): learning on with sensor noise on θ, θ̇
  and θ̈ (the plant's ``noise_std``), for the compensators that feed back an acceleration.

Scenarios join the table through their ``[report]`` keys ``compensator`` (A-D) and ``variant``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..results import is_partial

COMPENSATORS = {
    "A": "A: exact (43)",
    "B": "B: finite difference (47)",
    "C": "C: sliding mode (61)",
    "D": "D: local optimal (78)",
}
MODEL_BASED = "PD + gravity (model-based)"
NOISY = "noisy sensors"
VARIANTS = ("learning on", "frozen", "gain-matched PD", "PD 10/5", MODEL_BASED)
#: variants shown only for the compensators that have a run of them
OPTIONAL_VARIANTS = (NOISY,)


def rms_norm(meta: Mapping[str, Any], window: str) -> float:
    """RMS of ‖θ − θ*‖ over ``window`` ("before" = [t0, t_c), "after" = [t_c, T]).

    ``(RMS e1² + RMS e2²)^½`` from the per-joint metrics; NaN when the run did not reach the
    window (diverged or failed before it).
    """
    total = 0.0
    for joint in (1, 2):
        value = meta.get("metrics", {}).get(f"rms_theta{joint}_{window}")
        try:
            value = float(value)
        except (TypeError, ValueError):
            return math.nan
        total += value * value
    return math.sqrt(total) if math.isfinite(total) else math.nan


@dataclass(frozen=True)
class AblationRow:
    """One compensator and variant: the run's name and its metadata (None if it did not run)."""

    compensator: str
    variant: str
    run: str | None
    meta: Mapping[str, Any] | None

    @property
    def before(self) -> float:
        return rms_norm(self.meta, "before") if self.meta else math.nan

    @property
    def after(self) -> float:
        return rms_norm(self.meta, "after") if self.meta else math.nan

    @property
    def max_torque(self) -> float:
        value = (self.meta or {}).get("metrics", {}).get("max_abs_torque")
        try:
            return float(value)
        except (TypeError, ValueError):
            return math.nan


def ablation_rows(runs: Mapping[str, Mapping[str, Any]]) -> list[AblationRow]:
    """One row per compensator and variant of :data:`VARIANTS` (``4 × 5``), in the order of the
    table, each followed by its rows of :data:`OPTIONAL_VARIANTS` that ran.

    A variant without a run gives a row with ``run = None`` (the table says "not run").
    """
    index: dict[tuple[str, str], str] = {}
    shared: dict[str, str] = {}
    for name, meta in runs.items():
        rep = meta.get("report", {})
        variant = rep.get("variant")
        if variant not in VARIANTS and variant not in OPTIONAL_VARIANTS:
            continue
        if rep.get("compensator") in COMPENSATORS:
            index[(rep["compensator"], variant)] = name
        else:
            shared[variant] = name  # PD 10/5, model-based: the same run for every compensator
    rows = []
    for comp in COMPENSATORS:
        for variant in VARIANTS:
            name = index.get((comp, variant), shared.get(variant))
            rows.append(AblationRow(comp, variant, name, runs.get(name) if name else None))
        for variant in OPTIONAL_VARIANTS:
            name = index.get((comp, variant))
            if name is not None:
                rows.append(AblationRow(comp, variant, name, runs.get(name)))
    return rows


def on_frozen_ratio(rows: list[AblationRow], compensator: str) -> float:
    """RMS after the change, learning on / frozen, for one compensator.

    NaN if either run is missing or partial (a ratio over different spans compares nothing).
    """
    by = {r.variant: r for r in rows if r.compensator == compensator}
    on, frozen = by.get("learning on"), by.get("frozen")
    if on is None or frozen is None or not frozen.after > 0.0:
        return math.nan
    if is_partial(on.meta or {}) or is_partial(frozen.meta or {}):
        return math.nan
    return on.after / frozen.after
