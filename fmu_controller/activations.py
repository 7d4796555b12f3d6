"""Activation functions (4), (5) and the input saturation γ (3) of the neural identifier.

Per channel i, with a_i, b_i, c_i > 0,

.. math::
    σ_i(x) = \\frac{a_i}{1 + e^{-b_i x_i}} - c_i, \\qquad
    φ_i(x) = \\frac{a_i}{1 + e^{-b_i x_i}} + c_i ,

σ(x) ∈ Rⁿ and φ(x) = diag(φ_1(x_1), …, φ_n(x_n)); φ_i ≥ c_i > 0 never vanishes. The logistic
is evaluated with :func:`scipy.special.expit`, which does not overflow for large |x|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import expit

from fmu_controller.errors import ConfigurationError

__all__ = ["ActivationParameters", "bound_vector", "logistic", "phi", "saturation", "sigma"]


def _positive_vector(name: str, value: object) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ConfigurationError(name, "must be a real vector") from exc
    if array.ndim != 1 or array.size == 0:
        raise ConfigurationError(name, f"must be a non-empty vector, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ConfigurationError(name, "must be finite (no NaN or inf)")
    if not np.all(array > 0):
        raise ConfigurationError(name, "every entry must be > 0")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class ActivationParameters:
    """Per-channel parameters a, b, c > 0 of the activations (4), (5).

    Attributes
    ----------
    a, b, c : np.ndarray
        Shape (n,), every entry finite and > 0. Stored as read-only float arrays.

    Raises
    ------
    ConfigurationError
        Naming ``a``, ``b`` or ``c`` when an entry is not finite and positive, or ``c`` / ``b``
        when the lengths differ from ``a``.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    def __post_init__(self) -> None:
        for name in ("a", "b", "c"):
            object.__setattr__(self, name, _positive_vector(name, getattr(self, name)))
        for name in ("b", "c"):
            if getattr(self, name).shape != self.a.shape:
                raise ConfigurationError(name, f"must have the length of a ({self.a.size})")

    @property
    def n(self) -> int:
        """Number of channels."""
        return self.a.size

    def __setstate__(self, state: dict) -> None:
        """Unpickling / deepcopy: keep the arrays read-only."""
        for value in state.values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
        self.__dict__.update(state)

    @classmethod
    def paper(cls, n: int = 2) -> ActivationParameters:
        """Section 4 values (84): a_i = 2, b_i = 2, c_i = 1/2 for every channel."""
        return cls(a=np.full(n, 2.0), b=np.full(n, 2.0), c=np.full(n, 0.5))


def logistic(x: np.ndarray, p: ActivationParameters) -> np.ndarray:
    """The shared term a_i / (1 + exp(−b_i x_i)) of (4) and (5), overflow-free."""
    return p.a * expit(p.b * np.asarray(x, dtype=float))


def sigma(x: np.ndarray, p: ActivationParameters) -> np.ndarray:
    """Sigmoid vector σ(x) of (4): σ_i = a_i / (1 + exp(−b_i x_i)) − c_i, shape (n,)."""
    return logistic(x, p) - p.c


def phi(x: np.ndarray, p: ActivationParameters) -> np.ndarray:
    """Diagonal of φ(x) of (5): φ_i = a_i / (1 + exp(−b_i x_i)) + c_i, shape (n,)."""
    return logistic(x, p) + p.c


def saturation(u: np.ndarray, bound: np.ndarray | float) -> np.ndarray:
    """Element-wise saturation γ(u) of (3): u_i if |u_i| < b_i, else b_i·sign(u_i).

    ``bound`` is one b for every channel or a vector of n; ``math.inf`` entries mean no
    saturation of that channel (γ(u)_i = u_i; NaN stays NaN).
    """
    return np.clip(np.asarray(u, dtype=float), np.negative(bound), bound)


def bound_vector(name: str, value: object, n: int) -> np.ndarray:
    """Validate a per-channel bound (b of (3), an actuator limit): shape (n,), entries ≥ 0.

    A scalar means the same bound for every channel; 0 or ``math.inf`` means none (0 is the
    FMUs' finite default for "no limit"; it becomes ``math.inf`` here). The array is read-only.

    Raises
    ------
    ConfigurationError
        Naming ``name``, for a wrong length, a non-number, NaN or an entry < 0.
    """
    if isinstance(value, bool | np.bool_):
        raise ConfigurationError(name, f"must be a real number or a vector of {n}, got a bool")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ConfigurationError(name, f"must be a real number or a vector of {n}") from exc
    if array.ndim == 0:
        array = np.full(n, float(array))
    if array.shape != (n,):
        raise ConfigurationError(name, f"must be one number or {n} entries, got {array.shape}")
    for i, entry in enumerate(array.tolist(), start=1):
        if not entry >= 0.0:  # also NaN
            raise ConfigurationError(
                name, f"must be >= 0 (0 or inf = none), got {entry:g} at entry {i}"
            )
    array[array == 0.0] = math.inf
    array.setflags(write=False)
    return array
