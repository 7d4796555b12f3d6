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
import re
from collections.abc import Iterable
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


class MetricsAccumulator:
    """The metrics of a run computed chunk by chunk (a result streamed to disk, see the module).

    Parameters
    ----------
    names : list of str
        Column names of the rows (``time`` first), as recorded.
    spec : MetricsSpec
        Which signals the metrics read.

    Every metric is a sum, a count, a maximum or a last value, so chunks give exactly the
    metrics of the whole result (up to the rounding of the sums).
    """

    def __init__(self, names: list[str], spec: MetricsSpec) -> None:
        index = {n: i for i, n in enumerate(names)}
        fake = np.empty(0, dtype=[(n, np.float64) for n in names])
        self.spec = spec
        pairs = zip(columns(fake, spec.theta), columns(fake, spec.theta_ref), strict=False)
        self.errors = [(index[c], index[r]) for c, r in pairs]
        self.torque = [index[c] for c in columns(fake, spec.torque)]
        w2, dz = columns(fake, spec.w2_distance), columns(fake, spec.dead_zone)
        self.w2 = index[w2[0]] if w2 else None
        self.dead_zone = index[dz[0]] if dz else None
        k = len(self.errors)
        self.squares = np.zeros((k, 2))  # Σ e² before / after the change
        self.counts = np.zeros((k, 2), dtype=np.int64)
        self.final = np.full(k, math.nan)
        self.max_torque = math.nan
        self.max_w2 = math.nan
        self.dead_zone_active = 0
        self.rows = 0

    def update(self, rows: np.ndarray) -> None:
        """Add a 2-D float array of rows (columns as ``names``)."""
        if not len(rows):
            return
        time = rows[:, 0]
        t_change = self.spec.t_change
        after = np.zeros(len(rows), dtype=bool) if t_change is None else time >= t_change
        for i, (c, r) in enumerate(self.errors):
            error = rows[:, c] - rows[:, r]
            finite = np.isfinite(error)
            for window, mask in enumerate((finite & ~after, finite & after)):
                self.squares[i, window] += float(np.dot(error[mask], error[mask]))
                self.counts[i, window] += int(mask.sum())
            self.final[i] = error[-1]
        if self.torque:
            values = np.abs(rows[:, self.torque])
            if np.isfinite(values).any():
                self.max_torque = float(np.nanmax([np.nanmax(values), self.max_torque]))
        if self.w2 is not None:
            column = rows[:, self.w2]
            if not np.isnan(column).all():
                self.max_w2 = float(np.nanmax([np.nanmax(column), self.max_w2]))
        if self.dead_zone is not None:
            self.dead_zone_active += int(np.count_nonzero(rows[:, self.dead_zone] > 0.5))
        self.rows += len(rows)

    def metrics(self) -> dict[str, Any]:
        """The metrics of every row added so far (see the module docstring)."""
        out: dict[str, Any] = {}
        for i in range(len(self.errors)):
            for window, label in enumerate(("before", "after")):
                n = self.counts[i, window]
                rms = math.sqrt(self.squares[i, window] / n) if n else math.nan
                out[f"rms_theta{i + 1}_{label}"] = rms
            out[f"final_error_theta{i + 1}"] = float(self.final[i])
        out["max_abs_torque"] = self.max_torque
        out["max_w2_distance"] = self.max_w2
        counted = self.dead_zone is not None and self.rows
        out["dead_zone_fraction"] = self.dead_zone_active / self.rows if counted else math.nan
        return out


def compute_metrics(result: np.ndarray, spec: MetricsSpec) -> dict[str, Any]:
    """Tracking and learning metrics of a recorded result (see the module docstring).

    Signals the result does not contain give NaN metrics (e.g. no ``w2_distance`` for PD).
    """
    names = list(result.dtype.names or ())
    accumulator = MetricsAccumulator(names, spec)
    accumulator.update(result.view(np.float64).reshape(len(result), len(names)))
    return accumulator.metrics()


class MetricNames:
    """The metric names a run function can return: fixed names and per-joint patterns.

    ``"rms_theta<i>_after"`` stands for ``rms_theta1_after``, ``rms_theta2_after``, …
    """

    def __init__(self, names: Iterable[str]) -> None:
        self.names = tuple(names)
        self._fixed = {n for n in self.names if "<i>" not in n}
        self._patterns = [
            re.compile(re.escape(n).replace("<i>", r"[1-9]\d*")) for n in self.names if "<i>" in n
        ]

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and (
            name in self._fixed or any(p.fullmatch(name) for p in self._patterns)
        )

    def __str__(self) -> str:
        return ", ".join(self.names)


#: What :func:`cosim.runner.run_scenario` reports for every run (see the module docstring).
RUN_METRICS = MetricNames(
    [
        "rms_theta<i>_before",
        "rms_theta<i>_after",
        "final_error_theta<i>",
        "max_abs_torque",
        "max_w2_distance",
        "dead_zone_fraction",
        "diverged",
        "diverged_at",
        "wall_time_s",
        "us_per_step",
        "steps",
    ]
)
