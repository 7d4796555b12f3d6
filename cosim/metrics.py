"""Metrics of one run, computed from the recorded result (uniform samples at the output interval).

- ``rms_theta{i}_before`` / ``rms_theta{i}_after``: RMS of the tracking error θi − θi* over
  [t0, t_change) and [t_change, T] (the robot changes at t_change, Section 4); ``after`` is NaN
  when the run ends before the change.
- ``final_error_theta{i}``: θi − θi* at the last recorded time (the steady-state offset of a PD
  without integral action under gravity).
- ``max_abs_torque``: max |τi| over time and joints.
- ``max_w2_distance``: max ‖W2 − W2⁰‖ (the projection (16) keeps it ≤ r).
- ``dead_zone_fraction``: fraction of the samples with the dead zone (17) active.
- ``diverged``, ``diverged_at``, ``wall_time_s``, ``us_per_step``, ``steps``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .scenario import MetricsSpec


def columns(result: np.ndarray, signal: str) -> list[str]:
    """Fields of ``result`` for ``signal`` (``plant.theta`` → ``plant.theta[1]``, ...)."""
    names = result.dtype.names or ()
    if signal in names:
        return [signal]
    prefix = signal + "["
    return sorted((n for n in names if n.startswith(prefix)), key=_index_key)


def _index_key(name: str) -> tuple[int, ...]:
    inside = name[name.rfind("[") + 1 : -1]
    try:
        return tuple(int(i) for i in inside.split(","))
    except ValueError:
        return (0,)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def compute_metrics(result: np.ndarray, spec: MetricsSpec) -> dict[str, Any]:
    """Tracking and learning metrics of a recorded result (see the module docstring).

    Signals the result does not contain give NaN metrics (e.g. no ``w2_distance`` for PD).
    """
    out: dict[str, Any] = {}
    time = result["time"] if len(result) else np.empty(0)
    theta = columns(result, spec.theta)
    ref = columns(result, spec.theta_ref)
    t_change = spec.t_change
    for i, (c, r) in enumerate(zip(theta, ref, strict=False), start=1):
        error = result[c] - result[r]
        finite = np.isfinite(error)
        if t_change is None:
            before, after = finite, np.zeros_like(finite)
        else:
            before = finite & (time < t_change)
            after = finite & (time >= t_change)
        out[f"rms_theta{i}_before"] = _rms(error[before])
        out[f"rms_theta{i}_after"] = _rms(error[after])
        out[f"final_error_theta{i}"] = float(error[-1]) if len(error) else math.nan
    torque = columns(result, spec.torque)
    if torque and len(result):
        values = np.abs(np.column_stack([result[c] for c in torque]))
        out["max_abs_torque"] = float(np.nanmax(values)) if np.isfinite(values).any() else math.nan
    else:
        out["max_abs_torque"] = math.nan
    w2 = columns(result, spec.w2_distance)
    out["max_w2_distance"] = float(np.nanmax(result[w2[0]])) if w2 and len(result) else math.nan
    dz = columns(result, spec.dead_zone)
    out["dead_zone_fraction"] = (
        float(np.mean(result[dz[0]] > 0.5)) if dz and len(result) else math.nan
    )
    return out
