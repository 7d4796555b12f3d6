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

For n = 2 in series-parallel form :func:`advance` uses a plain-float kernel. Because x, u are held,
σ(x) and v = φ(x)γ(u) are constant over a step and the weight rates are rank one; RK4 of the
full system then equals RK4 of the reduced system (x̂, y = W1σ + W2v),
ẏ = −s (‖σ‖² K1P + ‖v‖² K2P) Δ, followed by the rank-one weight updates
W1 ← W1 − K1P E σᵀ, W2 ← W2 − K2P E vᵀ with E = h/6 (Δ₁ + 2Δ₂ + 2Δ₃ + Δ₄) the RK4 average of
the stage errors (Δ measured against the extrapolated plant state). The tests check it against
the general NumPy path.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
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
    fast_path: bool = True,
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
    fast_path : bool
        Use the plain-float kernel for n = 2 in series-parallel form (same result to rounding).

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
    if fast_path and config.series_parallel and config.n == 2:
        return _advance_two_channel(config, state, x, u, dx, dt)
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


def _logistic(z: float) -> float:
    """1 / (1 + e^(−z)) without overflow."""
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    e = math.exp(z)
    return e / (1.0 + e)


@lru_cache(maxsize=16)
def _two_channel_constants(config: IdentifierConfig) -> tuple:
    """The configuration as plain floats for the n = 2 kernel (cached per config object)."""
    p = config.activation
    return (
        *config.a_matrix.ravel().tolist(),
        *config.k1p.ravel().tolist(),
        *config.k2p.ravel().tolist(),
        *p.a.tolist(),
        *p.b.tolist(),
        *p.c.tolist(),
        *config.w2_0.ravel().tolist(),
        config.r,
        config.dead_zone_threshold,
        config.input_bound,
        config.substeps,
        config.learning,
        (config.r * _INSIDE_BALL) ** 2 * _INSIDE_BALL,  # squared distance surely inside the ball
    )


def _two_floats(value: np.ndarray) -> list[float]:
    array = np.asarray(value, dtype=float)
    if array.shape != (2,):
        raise ValueError(f"x, u and dx must have shape (2,), got {array.shape}")
    return array.tolist()


def _advance_two_channel(
    config: IdentifierConfig,
    state: IdentifierState,
    x: np.ndarray,
    u: np.ndarray,
    dx: np.ndarray | None,
    dt: float,
) -> tuple[IdentifierState, StepInfo]:
    """:func:`advance` for n = 2, series-parallel, on plain floats (see the module docstring)."""
    constants = _two_channel_constants(config)
    act_a1, act_a2, act_b1, act_b2, act_c1, act_c2 = constants[12:18]
    x1, x2 = _two_floats(x)
    u1, u2 = _two_floats(u)
    r1, r2 = (0.0, 0.0) if dx is None else _two_floats(dx)  # Δ(τ) = x̂(τ) − (x + τ ẋ)
    logistic1 = act_a1 * _logistic(act_b1 * x1)
    logistic2 = act_a2 * _logistic(act_b2 * x2)
    (p11, p12), (p21, p22) = state.w1.tolist()
    (q11, q12), (q21, q22) = state.w2.tolist()
    result = _advance_floats(
        constants,
        *state.x_hat.tolist(), p11, p12, p21, p22, q11, q12, q21, q22,
        x1, x2, u1, u2, r1, r2,
        logistic1 - act_c1, logistic2 - act_c2,  # σ(x), (4)
        logistic1 + act_c1, logistic2 + act_c2,  # φ(x), (5)
        dt,
    )  # fmt: skip
    values = np.fromiter(result[:10], float, 10)  # x̂, W1, W2: views of one buffer
    x_hat, w1, w2 = values[0:2], values[2:6], values[6:10]
    w1.shape = w2.shape = (2, 2)
    return IdentifierState(x_hat, w1, w2), StepInfo(result[10], result[11])


def _advance_floats(
    constants: tuple,
    xh1: float,
    xh2: float,
    p11: float,
    p12: float,
    p21: float,
    p22: float,
    q11: float,
    q12: float,
    q21: float,
    q22: float,
    x1: float,
    x2: float,
    u1: float,
    u2: float,
    r1: float,
    r2: float,
    s1: float,
    s2: float,
    f1: float,
    f2: float,
    dt: float,
) -> tuple:
    """The n = 2 series-parallel kernel of :func:`advance` on plain floats.

    The one float implementation of the RK4 integration of (84) + (15) with the dead zone (17)
    and the projection (16), shared by :func:`advance` and the controller's n = 2 step
    (:mod:`fmu_controller.controller`), which passes the σ(x), φ(x) it has already evaluated.

    Parameters
    ----------
    constants : tuple
        :func:`_two_channel_constants` of the configuration.
    xh1 ... q22 : float
        x̂, W1, W2 (row-major) at t.
    x1, x2, u1, u2, r1, r2 : float
        Measured x, the input before the saturation γ (3), the measured ẋ (0 without it).
    s1, s2, f1, f2 : float
        σ(x) (4) and the diagonal of φ(x) (5).
    dt : float
        Step length.

    Returns
    -------
    tuple
        ``(x̂1, x̂2, W1 (4), W2 (4), dead_zone_active, identification_error)`` at t + dt (the
        last two at t, see :class:`StepInfo`).

    Raises
    ------
    ValueError
        For non-finite x, u, ẋ or dt not finite and > 0.
    NumericalDivergenceError
        When the new state is not finite.
    """
    (
        a11, a12, a21, a22,
        k11, k12, k21, k22,
        l11, l12, l21, l22,
        _a1, _a2, _b1, _b2, _c1, _c2,
        c11, c12, c21, c22,
        r, threshold, bound, substeps, learning, inside2,
    ) = constants  # fmt: skip
    if not (math.isfinite(x1 + x2 + u1 + u2 + r1 + r2) and math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"x, u and dx must be finite and dt finite and > 0, got dt = {dt}")
    # (one assignment per statement below: cheaper in CPython than tuple assignments)
    # φ(x) γ(u) (3); the conditional expressions equal min(max(u, −b), b), NaN included,
    # and cost less than the two built-in calls
    v1 = f1 * (-bound if u1 < -bound else bound if u1 > bound else u1)
    v2 = f2 * (-bound if u2 < -bound else bound if u2 > bound else u2)
    ss = s1 * s1 + s2 * s2
    vv = v1 * v1 + v2 * v2
    m11 = ss * k11 + vv * l11  # M = ‖σ‖² K1P + ‖v‖² K2P
    m12 = ss * k12 + vv * l12
    m21 = ss * k21 + vv * l21
    m22 = ss * k22 + vv * l22
    e1 = xh1 - x1
    e2 = xh2 - x2
    error2 = e1 * e1 + e2 * e2
    dead_zone = error2 <= threshold
    error = math.sqrt(error2)
    h = dt / substeps
    half = 0.5 * h
    sixth = h / 6.0
    for i in range(substeps):
        tau = i * h
        e1 = xh1 - x1 - tau * r1
        e2 = xh2 - x2 - tau * r2
        learn = learning and e1 * e1 + e2 * e2 > threshold
        if learn:
            n11, n12, n21, n22 = m11, m12, m21, m22
        else:
            n11 = n12 = n21 = n22 = 0.0
        y1 = p11 * s1 + p12 * s2 + q11 * v1 + q12 * v2
        y2 = p21 * s1 + p22 * s2 + q21 * v1 + q22 * v2
        # stage 1: (x̂, y); the stage errors E are accumulated for the weight updates
        d1 = a11 * xh1 + a12 * xh2 + y1
        d2 = a21 * xh1 + a22 * xh2 + y2
        z1 = -(n11 * e1 + n12 * e2)
        z2 = -(n21 * e1 + n22 * e2)
        E1 = e1
        E2 = e2
        sum1 = d1
        sum2 = d2
        # stages 2 and 3 at t + τ + h/2
        ref1 = x1 + (tau + half) * r1
        ref2 = x2 + (tau + half) * r2
        X1 = xh1 + half * d1
        X2 = xh2 + half * d2
        Y1 = y1 + half * z1
        Y2 = y2 + half * z2
        e1 = X1 - ref1
        e2 = X2 - ref2
        d1 = a11 * X1 + a12 * X2 + Y1
        d2 = a21 * X1 + a22 * X2 + Y2
        z1 = -(n11 * e1 + n12 * e2)
        z2 = -(n21 * e1 + n22 * e2)
        E1 += 2.0 * e1
        E2 += 2.0 * e2
        sum1 += 2.0 * d1
        sum2 += 2.0 * d2
        X1 = xh1 + half * d1
        X2 = xh2 + half * d2
        Y1 = y1 + half * z1
        Y2 = y2 + half * z2
        e1 = X1 - ref1
        e2 = X2 - ref2
        d1 = a11 * X1 + a12 * X2 + Y1
        d2 = a21 * X1 + a22 * X2 + Y2
        z1 = -(n11 * e1 + n12 * e2)
        z2 = -(n21 * e1 + n22 * e2)
        E1 += 2.0 * e1
        E2 += 2.0 * e2
        sum1 += 2.0 * d1
        sum2 += 2.0 * d2
        # stage 4 at t + τ + h
        X1 = xh1 + h * d1
        X2 = xh2 + h * d2
        Y1 = y1 + h * z1
        Y2 = y2 + h * z2
        xh1 += sixth * (sum1 + a11 * X1 + a12 * X2 + Y1)
        xh2 += sixth * (sum2 + a21 * X1 + a22 * X2 + Y2)
        if learn:  # rank-one weight updates W1 -= K1P E σᵀ, W2 -= K2P E vᵀ (15)
            E1 = sixth * (E1 + (X1 - x1 - (tau + h) * r1))
            E2 = sixth * (E2 + (X2 - x2 - (tau + h) * r2))
            z1 = k11 * E1 + k12 * E2
            z2 = k21 * E1 + k22 * E2
            p11 -= z1 * s1
            p12 -= z1 * s2
            p21 -= z2 * s1
            p22 -= z2 * s2
            z1 = l11 * E1 + l12 * E2
            z2 = l21 * E1 + l22 * E2
            q11 -= z1 * v1
            q12 -= z1 * v2
            q21 -= z2 * v1
            q22 -= z2 * v2
        o11 = q11 - c11
        o12 = q12 - c12
        o21 = q21 - c21
        o22 = q22 - c22
        if o11 * o11 + o12 * o12 + o21 * o21 + o22 * o22 > inside2:  # outside: project (16)
            q11, q12, q21, q22 = _project_two_channel(q11, q12, q21, q22, c11, c12, c21, c22, r)
    if not math.isfinite(xh1 + xh2 + p11 + p12 + p21 + p22 + q11 + q12 + q21 + q22):
        raise _diverged()
    return xh1, xh2, p11, p12, p21, p22, q11, q12, q21, q22, dead_zone, error


def _project_two_channel(
    q11: float,
    q12: float,
    q21: float,
    q22: float,
    c11: float,
    c12: float,
    c21: float,
    c22: float,
    r: float,
) -> tuple[float, float, float, float]:
    """:func:`project_w2` on the entries of a 2×2 W2 (q) and W2⁰ (c)."""
    limit = r * _INSIDE_BALL
    o11, o12, o21, o22 = q11 - c11, q12 - c12, q21 - c21, q22 - c22
    distance = math.sqrt(o11 * o11 + o12 * o12 + o21 * o21 + o22 * o22)
    for _ in range(_PROJECTION_ATTEMPTS):
        if distance <= limit:
            return q11, q12, q21, q22
        scale = limit / distance * _INSIDE_BALL
        q11, q12, q21, q22 = (
            c11 + o11 * scale,
            c12 + o12 * scale,
            c21 + o21 * scale,
            c22 + o22 * scale,
        )
        o11, o12, o21, o22 = q11 - c11, q12 - c12, q21 - c21, q22 - c22
        distance = math.sqrt(o11 * o11 + o12 * o12 + o21 * o21 + o22 * o22)
    return (q11, q12, q21, q22) if distance <= limit else (c11, c12, c21, c22)
