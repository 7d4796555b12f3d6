"""Dynamic neural network identifier (2)/(84): learning law (15), dead zone (17), projection (16).

Continuous-time model, with z = x (series-parallel, (84)) or z = x̂ (parallel, (2)) and
Δ = x̂ − x:

    dx̂/dt = A x̂ + W1 σ(z) + W2 φ(z) γ(u),
    dW1/dt = −s K1P Δ σ(z)ᵀ,     dW2/dt = −s Pr[K2P Δ (φ(z) γ(u))ᵀ],

with s the dead zone (17). The W2 law is the gradient form that cancels 2ΔᵀP W̃2 φγ in the
Lyapunov derivative; (15) prints the factors as K2P φ γ Δᵀ (the transpose), see
``docs/identifier.md``.

Discrete time (:func:`advance`, sampled data): over a step [t, t + dt] the input u and the
activation argument x are held (zero-order hold); the state (x̂, W1, W2) is integrated with
``config.substeps`` classical RK4 sub-steps. Inside the step the plant state that the error
Δ(τ) = x̂(τ) − x(τ) of the learning law needs is not measured; it is extrapolated as
x(t + τ) ≈ x(t) + τ·ẋ(t) when the measured derivative ``dx`` is given (first-order hold; the
error of the learning signal is then O(dt²)), else held at x(t) (O(dt)). The dead zone (17) is
evaluated from that Δ at the start of each sub-step and held over it, so weights do not move at
all while ‖Δ‖² ≤ η/λmin(Q0). After every sub-step W2 is projected onto the ball
‖W2 − W2⁰‖_F ≤ r (the Euclidean projection, the discrete-time counterpart of (16)), so the ball
holds after every step.

The native core (``fmu_controller/csrc``, :mod:`fmu_controller.native_core`) implements the
same step in C for the FMUs; the tests hold it equal to this module.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from fmu_controller.activations import phi, saturation, sigma
from fmu_controller.errors import NumericalDivergenceError
from fmu_controller.identifier_config import IdentifierConfig

__all__ = [
    "IdentifierState",
    "StepInfo",
    "advance",
    "dead_zone_active",
    "identification_error",
    "learning_law",
    "neural_model_rhs",
    "project_w2",
]

# Distances are kept ≤ r(1 − 4ε), so that any rounding of a recomputed ‖W2 − W2⁰‖_F stays ≤ r.
_INSIDE_BALL = 1.0 - 4.0 * float(np.finfo(float).eps)
_PROJECTION_ATTEMPTS = 3


def _float_array(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    """Strictly parse nested lists of real numbers (no bools, strings or None) of ``shape``."""

    def parse(item: object, dims: tuple[int, ...]) -> list:
        if not dims:
            if isinstance(item, bool) or not isinstance(item, int | float):
                raise ValueError(f"{name}: entries must be real numbers, got {type(item).__name__}")
            number = float(item) if abs(item) < 1e308 else math.inf
            if not math.isfinite(number):
                raise ValueError(f"{name}: entries must be finite")
            return number
        if not isinstance(item, list | tuple) or len(item) != dims[0]:
            raise ValueError(f"{name}: expected a list of length {dims[0]}")
        return [parse(entry, dims[1:]) for entry in item]

    return np.array(parse(value, shape), dtype=float)


@dataclass(slots=True)
class IdentifierState:
    """State of the identifier: neural state x̂ (n,) and weights W1, W2 (n, n) of (2)."""

    x_hat: np.ndarray
    w1: np.ndarray
    w2: np.ndarray

    def copy(self) -> IdentifierState:
        """Deep copy (independent arrays)."""
        return IdentifierState(self.x_hat.copy(), self.w1.copy(), self.w2.copy())

    def to_dict(self) -> dict[str, list]:
        """JSON-safe dict of lists of floats; :meth:`from_dict` restores it exactly."""
        return {"x_hat": self.x_hat.tolist(), "w1": self.w1.tolist(), "w2": self.w2.tolist()}

    @classmethod
    def from_dict(cls, data: Mapping[str, object], n: int) -> IdentifierState:
        """Restore a state written by :meth:`to_dict`.

        Raises
        ------
        ValueError
            When ``data`` is not a mapping with exactly the keys ``x_hat``, ``w1``, ``w2`` holding
            finite real numbers of shapes (n,), (n, n), (n, n).
        """
        if not isinstance(data, Mapping) or set(data) != {"x_hat", "w1", "w2"}:
            raise ValueError("identifier state must be a mapping with keys x_hat, w1, w2")
        return cls(
            x_hat=_float_array("x_hat", data["x_hat"], (n,)),
            w1=_float_array("w1", data["w1"], (n, n)),
            w2=_float_array("w2", data["w2"], (n, n)),
        )

    @classmethod
    def initial(cls, config: IdentifierConfig, x0: np.ndarray) -> IdentifierState:
        """x̂ = x0, W1 = W1⁰, W2 = W2⁰."""
        x_hat = np.array(x0, dtype=float)
        if x_hat.shape != (config.n,) or not np.all(np.isfinite(x_hat)):
            raise ValueError(f"x0 must be a finite vector of length {config.n}")
        return cls(x_hat, config.w1_0.copy(), config.w2_0.copy())


class StepInfo(NamedTuple):
    """Facts about one :func:`advance` call, at the start of the step (time t).

    Attributes
    ----------
    dead_zone_active : bool
        ‖Δ(t)‖² ≤ η/λmin(Q0) (17): learning was off during the first sub-step.
    identification_error : float
        ‖x̂(t) − x(t)‖, the error the learning law saw.
    """

    dead_zone_active: bool
    identification_error: float


def _regressors(
    config: IdentifierConfig, x_hat: np.ndarray, x: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """σ(z) and φ(z)γ(u) with z = x (series-parallel, (84)) or z = x̂ (parallel, (2))."""
    z = x if config.series_parallel else x_hat
    p = config.activation
    return sigma(z, p), phi(z, p) * saturation(u, config.input_bound)


def _gradient(
    config: IdentifierConfig, delta: np.ndarray, sig: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(15) with s = 1: −K1P Δ σᵀ and −K2P Δ (φγ)ᵀ."""
    return -np.outer(config.k1p @ delta, sig), -np.outer(config.k2p @ delta, v)


def neural_model_rhs(
    config: IdentifierConfig, state: IdentifierState, x: np.ndarray, u: np.ndarray
) -> np.ndarray:
    """dx̂/dt = A x̂ + W1 σ(z) + W2 φ(z) γ(u) of (2) (z = x̂) or (84) (z = x, series-parallel).

    Parameters
    ----------
    x : np.ndarray
        Measured plant state (activation argument in series-parallel form).
    u : np.ndarray
        Plant input before the saturation γ (3).
    """
    sig, v = _regressors(config, state.x_hat, x, u)
    return config.a_matrix @ state.x_hat + state.w1 @ sig + state.w2 @ v


def learning_law(
    config: IdentifierConfig, state: IdentifierState, x: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Weight rates of (15) outside the dead zone (s = 1) and before the projection (16).

    Returns
    -------
    (np.ndarray, np.ndarray)
        dW1/dt = −K1P Δ σ(z)ᵀ and dW2/dt = −K2P Δ (φ(z) γ(u))ᵀ, Δ = x̂ − x.
    """
    sig, v = _regressors(config, state.x_hat, x, u)
    return _gradient(config, state.x_hat - x, sig, v)


def dead_zone_active(config: IdentifierConfig, delta: np.ndarray) -> bool:
    """True inside the dead zone of (17), ‖Δ‖² ≤ η/λmin(Q0), where learning stops (s = 0)."""
    delta = np.asarray(delta, dtype=float)
    return bool(delta @ delta <= config.dead_zone_threshold)


def project_w2(config: IdentifierConfig, w2: np.ndarray) -> np.ndarray:
    """Euclidean projection of W2 onto the ball ‖W2 − W2⁰‖_F ≤ r (discrete-time (16)).

    Inside the ball W2 is returned unchanged; outside, W2 − W2⁰ is scaled radially back onto
    the sphere (just inside it, so that rounding in W2⁰ + (W2 − W2⁰) cannot leave the ball).
    Since r < ‖W2⁰‖_F the result is never zero.
    """
    limit = config.r * _INSIDE_BALL
    offset = w2 - config.w2_0
    distance = float(np.linalg.norm(offset))
    for _ in range(_PROJECTION_ATTEMPTS):
        if distance <= limit:
            return w2
        w2 = config.w2_0 + offset * (limit / distance * _INSIDE_BALL)
        offset = w2 - config.w2_0
        distance = float(np.linalg.norm(offset))
    return w2 if distance <= limit else config.w2_0.copy()


def identification_error(state: IdentifierState, x: np.ndarray) -> float:
    """‖Δ‖ = ‖x̂ − x‖ (Euclidean)."""
    return float(np.linalg.norm(state.x_hat - np.asarray(x, dtype=float)))


def _checked_inputs(
    config: IdentifierConfig, x: np.ndarray, u: np.ndarray, dt: float, dx: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = config.n
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    dx = np.zeros(n) if dx is None else np.asarray(dx, dtype=float)
    if x.shape != (n,) or u.shape != (n,) or dx.shape != (n,):
        raise ValueError(f"x, u and dx must have shape ({n},)")
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be finite and > 0, got {dt}")
    if not math.isfinite(float(x @ x + u @ u + dx @ dx)):
        raise ValueError("x, u and dx must be finite")
    return x, u, dx


def _rk4_substep(
    config: IdentifierConfig,
    state: IdentifierState,
    plant: tuple[np.ndarray, np.ndarray, np.ndarray],
    tau: float,
    h: float,
    learn: bool,
) -> IdentifierState:
    """One RK4 step of (2)+(15) from t + τ, x, u held, Δ against x + τ·ẋ, s held; then (16)."""
    x, u, dx = plant

    def rates(st: IdentifierState, at: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        sig, v = _regressors(config, st.x_hat, x, u)
        rhs = config.a_matrix @ st.x_hat + st.w1 @ sig + st.w2 @ v
        if not learn:
            return rhs, np.zeros_like(st.w1), np.zeros_like(st.w2)
        return (rhs, *_gradient(config, st.x_hat - (x + at * dx), sig, v))

    def shifted(k: tuple[np.ndarray, ...], c: float) -> IdentifierState:
        return IdentifierState(state.x_hat + c * k[0], state.w1 + c * k[1], state.w2 + c * k[2])

    k1 = rates(state, tau)
    k2 = rates(shifted(k1, 0.5 * h), tau + 0.5 * h)
    k3 = rates(shifted(k2, 0.5 * h), tau + 0.5 * h)
    k4 = rates(shifted(k3, h), tau + h)
    x_hat, w1, w2 = (
        base + (h / 6.0) * (a + 2.0 * b + 2.0 * c + d)
        for base, a, b, c, d in zip((state.x_hat, state.w1, state.w2), k1, k2, k3, k4, strict=True)
    )
    return IdentifierState(x_hat, w1, project_w2(config, w2))


def advance(
    config: IdentifierConfig,
    state: IdentifierState,
    x: np.ndarray,
    u: np.ndarray,
    dt: float,
    *,
    dx: np.ndarray | None = None,
) -> tuple[IdentifierState, StepInfo]:
    """Integrate the identifier (2)/(84) and the learning law (15)–(17) over [t, t + dt].

    x and u are held constant over the step (zero-order hold); ``config.substeps`` RK4
    sub-steps, dead zone (17) held per sub-step, projection (16) after every sub-step.

    Parameters
    ----------
    config : IdentifierConfig
    state : IdentifierState
        State at t; not modified.
    x : np.ndarray
        Measured plant state at t, shape (n,).
    u : np.ndarray
        Plant input over [t, t + dt] (before the saturation γ), shape (n,).
    dt : float
        Step length, > 0.
    dx : np.ndarray, optional
        Measured plant derivative ẋ(t). When given, the learning law compares x̂(t + τ) with
        x(t) + τ·ẋ(t) inside the step (first-order hold), else with x(t). Recommended whenever
        ẋ is measured: it removes the O(dt) bias of the held state (Remark 6 then holds to
        O(dt²)).
    Returns
    -------
    (IdentifierState, StepInfo)
        The state at t + dt and facts about the step (at t).

    Raises
    ------
    ValueError
        For wrong shapes, non-finite x, u or dx, or dt not finite and > 0.
    NumericalDivergenceError
        When the step produces a non-finite state (learning rates far too large for dt; use
        more ``substeps``); ``state`` is unchanged.
    """
    x, u, dx = _checked_inputs(config, x, u, dt, dx)
    h = dt / config.substeps
    with np.errstate(all="ignore"):  # a divergence is detected and reported below
        delta = state.x_hat - x
        info = StepInfo(dead_zone_active(config, delta), float(np.linalg.norm(delta)))
        for i in range(config.substeps):
            tau = i * h
            learn = config.learning and not dead_zone_active(config, state.x_hat - (x + tau * dx))
            state = _rk4_substep(config, state, (x, u, dx), tau, h, learn)
    if not all(np.all(np.isfinite(a)) for a in (state.x_hat, state.w1, state.w2)):
        raise _diverged()
    return state, info


def _diverged() -> NumericalDivergenceError:
    return NumericalDivergenceError(
        "identifier step produced a non-finite state: learning rates too large for the step "
        "(increase substeps or reduce K1P, K2P)"
    )
