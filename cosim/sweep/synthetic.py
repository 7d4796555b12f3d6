"""A cheap pure-Python stand-in for a co-simulation, with the same metric names.

It lets campaigns be tried (and the campaign engine be tested) without FMUs: a single joint of
mass ``m`` under PD control tracking ``θ* = ref``, whose mass becomes ``m_after`` at
``t_change`` when a disturbance ``D·sin(πt/3)`` also starts (the shape of the paper's Section 4
experiment, eqs. (85)–(87), on a 1-DOF linear plant)::

    m θ̈ = τ − c θ̇ + d(t),    τ = kp (θ* − θ) − kd θ̇

integrated with classical RK4 at step ``dt``. Parameter names may carry any dotted prefix
(``plant.m_after`` and ``m_after`` are the same). A negative ``kp`` makes the loop unstable,
which is reported as divergence, like the co-simulation's metrics do.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

__all__ = ["DEFAULTS", "synthetic_run"]

#: Parameters of the synthetic run and their defaults.
DEFAULTS: dict[str, float] = {
    "m": 1.0,
    "m_after": 2.0,
    "c": 0.5,
    "D": 1.0,
    "kp": 10.0,
    "kd": 5.0,
    "ref": 1.0,
    "t_change": 5.0,
    "stop_time": 10.0,
    "dt": 0.01,
    "bound": 1e6,
    "sleep": 0.0,
}


def _parameters(parameters: Mapping[str, Any]) -> dict[str, float]:
    p = dict(DEFAULTS)
    for name, value in parameters.items():
        short = name.rsplit(".", 1)[-1]
        if short not in DEFAULTS:
            raise ValueError(f"{name}: unknown parameter (known: {', '.join(DEFAULTS)})")
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise ValueError(f"{name}: must be a number, got {value!r}")
        p[short] = float(value)
    for name in ("m", "m_after", "dt", "stop_time", "bound"):
        if not p[name] > 0:
            raise ValueError(f"{name}: must be > 0, got {p[name]!r}")
    if not 0 <= p["t_change"] < p["stop_time"]:
        raise ValueError(
            f"t_change: must lie in [0, stop_time = {p['stop_time']:g}), got {p['t_change']:g}"
        )
    return p


def synthetic_run(scenario: str, parameters: Mapping[str, Any]) -> dict[str, Any]:
    """Simulate the synthetic loop; returns the sweep's usual metrics.

    Parameters
    ----------
    scenario : str
        Ignored except that ``"unstable"`` flips the sign of ``kp``.
    parameters : Mapping
        Overrides of :data:`DEFAULTS` (dotted prefixes allowed).

    Returns
    -------
    dict
        ``rms_before``, ``rms_after`` (RMS of θ − θ* over [0, t_change) and [t_change, T]),
        ``max_abs_tau``, ``diverged``, ``diverged_at`` (None if not), ``steps``.

    Raises
    ------
    ValueError
        For an unknown parameter, a non-positive mass/step, or ``t_change`` outside
        ``[0, stop_time)``.
    """
    p = _parameters(parameters)
    kp = -p["kp"] if scenario == "unstable" else p["kp"]
    kd, c, ref, D = p["kd"], p["c"], p["ref"], p["D"]
    h, t_change = p["dt"], p["t_change"]
    steps = round(p["stop_time"] / h)
    if p["sleep"] > 0:
        time.sleep(p["sleep"])

    def accel(t: float, x: float, v: float) -> float:
        after = t >= t_change
        m = p["m_after"] if after else p["m"]
        tau = kp * (ref - x) - kd * v
        d = D * math.sin(math.pi * t / 3.0) if after else 0.0
        return (tau - c * v + d) / m

    x = v = 0.0
    sums = [0.0, 0.0]
    counts = [0, 0]
    max_tau = 0.0
    diverged_at = math.nan
    for i in range(steps):
        t = i * h
        phase = 1 if t >= t_change else 0
        sums[phase] += (x - ref) ** 2
        counts[phase] += 1
        max_tau = max(max_tau, abs(kp * (ref - x) - kd * v))
        k1x, k1v = v, accel(t, x, v)
        k2x, k2v = v + 0.5 * h * k1v, accel(t + 0.5 * h, x + 0.5 * h * k1x, v + 0.5 * h * k1v)
        k3x, k3v = v + 0.5 * h * k2v, accel(t + 0.5 * h, x + 0.5 * h * k2x, v + 0.5 * h * k2v)
        k4x, k4v = v + h * k3v, accel(t + h, x + h * k3x, v + h * k3v)
        x += h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if not (math.isfinite(x) and abs(x) < p["bound"]):
            diverged_at = (i + 1) * h
            break
    rms = [math.sqrt(s / n) if n else math.nan for s, n in zip(sums, counts, strict=True)]
    return {
        "rms_before": rms[0],
        "rms_after": rms[1],
        "max_abs_tau": max_tau,
        "diverged": math.isfinite(diverged_at),
        "diverged_at": diverged_at if math.isfinite(diverged_at) else None,
        "steps": steps,
    }


#: The metrics :func:`synthetic_run` returns (checked against ``campaign.metric``).
synthetic_run.metric_names = frozenset(  # type: ignore[attr-defined]
    {"rms_before", "rms_after", "max_abs_tau", "diverged", "diverged_at", "steps"}
)
