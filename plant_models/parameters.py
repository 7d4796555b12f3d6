"""Parameters of the two-link robot arm of Section 4 of the paper, eqs. (79)–(81).

The defaults are the paper's values (Section 4): m1 = m2 = 1.53 kg, l1 = l2 = 0.365 m,
r1 = r2 = 0.1 m, v1 = v2 = 0.4 N·m·s/rad, k1 = k2 = 0.8 N·m, and the robustness test at
t = 480 s (m = 3.5 kg, l = 0.5 m, friction replaced by the disturbance D·sin(πt/3)).
The same names, defaults and checks are used by the plant FMU (see :mod:`plant_models.variables`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

Pair = tuple[float, float]

#: Fields that hold one value per joint.
PAIR_FIELDS = ("m", "l", "r", "v", "k", "theta0", "dtheta0", "m_after", "l_after")


def _pair(name: str, value: object) -> Pair:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (2,):
        raise ValueError(f"{name}: expected two values (one per joint), got {array.shape[0]}")
    return (float(array[0]), float(array[1]))


@dataclass(frozen=True)
class RobotParameters:
    """Physical and numerical parameters of the two-link arm, eq. (79).

    Attributes
    ----------
    m, l, r : pair of float
        Link masses (kg), lengths (m) and radii (m). Each link is a solid cylinder of mass m,
        length l and radius r with its centre of mass at l/2.
    v, k : pair of float
        Viscous (N·m·s/rad) and Coulomb (N·m) friction coefficients: F_i = v_i θ̇_i +
        k_i tanh(θ̇_i/ε).
    eps : float
        Smoothing velocity ε (rad/s) of the Coulomb friction, > 0.
    g : float
        Gravitational acceleration (m/s²), acting along −y.
    theta0, dtheta0 : pair of float
        Initial joint angles (rad; θ1 from the horizontal, θ2 relative to link 1) and rates.
    t_change : float
        Time (s) from which ``m_after``, ``l_after`` and the disturbance apply (``inf``: never).
    m_after, l_after : pair of float
        Link masses and lengths for t ≥ t_change.
    D : float
        Amplitude (N·m) of the disturbance torque D·sin(πt/3) on each joint for t ≥ t_change.
    h_internal : float
        Internal fixed RK4 step (s), > 0.
    torque_limit : float
        Symmetric actuator limit |τ_i| ≤ torque_limit (N·m); 0 (the default, the FMU's finite
        spelling of none) or ``inf`` means no limit.
    noise_std : float
        Standard deviation of the additive Gaussian sensor noise on θ, θ̇, θ̈ (0 = off).
    noise_seed : int
        Seed of the noise generator (:mod:`plant_models.noise`).
    """

    m: Pair = (1.53, 1.53)
    l: Pair = (0.365, 0.365)  # noqa: E741  (the paper's symbol)
    r: Pair = (0.1, 0.1)
    v: Pair = (0.4, 0.4)
    k: Pair = (0.8, 0.8)
    eps: float = 0.05
    g: float = 9.81
    theta0: Pair = (0.0, 0.0)
    dtheta0: Pair = (0.0, 0.0)
    t_change: float = 480.0
    m_after: Pair = (3.5, 3.5)
    l_after: Pair = (0.5, 0.5)
    D: float = 1.0
    h_internal: float = 1e-3
    torque_limit: float = 0.0  # no limit (0 or inf)
    noise_std: float = 0.0
    noise_seed: int = 0

    def __post_init__(self) -> None:
        for name in PAIR_FIELDS:
            object.__setattr__(self, name, _pair(name, getattr(self, name)))
        for f in fields(self):
            if f.name not in PAIR_FIELDS and f.name != "noise_seed":
                object.__setattr__(self, f.name, float(getattr(self, f.name)))
        object.__setattr__(self, "noise_seed", int(self.noise_seed))
        for name, value in self.scalar_items():
            reason = check_value(name, value)
            if reason:
                raise ValueError(f"{name}: {reason}, got {value!r}")

    def scalar_items(self) -> list[tuple[str, float]]:
        """Every parameter as ``(fmu_name, value)``, e.g. ``("m[1]", 1.53)``."""
        items: list[tuple[str, float]] = []
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in PAIR_FIELDS:
                items += [(f"{f.name}[{i + 1}]", value[i]) for i in range(2)]
            else:
                items.append((f.name, value))
        return items

    @property
    def limited(self) -> bool:
        """True when the torque limit is active (finite and positive)."""
        return 0.0 < self.torque_limit < math.inf


#: Admissibility rule of each parameter (shared with the C FMU through plant_models.variables).
RULES = {
    "m": "positive",
    "l": "positive",
    "r": "nonnegative",
    "v": "nonnegative",
    "k": "nonnegative",
    "eps": "positive",
    "g": "finite",
    "theta0": "finite",
    "dtheta0": "finite",
    "t_change": "not_nan",
    "m_after": "positive",
    "l_after": "positive",
    "D": "finite",
    "h_internal": "positive",
    "torque_limit": "nonnegative_or_inf",
    "noise_std": "nonnegative",
    "noise_seed": "any",
}

_REASONS = {
    "positive": "must be finite and > 0",
    "nonnegative": "must be finite and >= 0",
    "finite": "must be finite",
    "not_nan": "must not be NaN",
    "nonnegative_or_inf": "must be >= 0 (0 or inf = no limit)",
}


def rule_of(fmu_name: str) -> str:
    """Admissibility rule of a parameter given its FMU name (``"m[1]"`` → ``"positive"``)."""
    return RULES[fmu_name.split("[")[0]]


def check_value(fmu_name: str, value: float) -> str:
    """Return why ``value`` is not admissible for ``fmu_name``, or ``""`` when it is."""
    rule = rule_of(fmu_name)
    ok = {
        "positive": math.isfinite(value) and value > 0.0,
        "nonnegative": math.isfinite(value) and value >= 0.0,
        "finite": math.isfinite(value),
        "not_nan": not math.isnan(value),
        "nonnegative_or_inf": not math.isnan(value) and value >= 0.0,
        "any": True,
    }[rule]
    return "" if ok else _REASONS[rule]
