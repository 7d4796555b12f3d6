# ruff: noqa: E741  (``l`` is the paper's symbol for the link lengths; the contract names it so)
"""Dynamics of the planar two-link arm, eq. (79), and the reference RK4 integrator.

``M(θ)θ̈ + C(θ, θ̇)θ̇ + G(θ) + F(θ̇) = τ + d(t)`` (79), solved as ``θ̈ = M⁻¹[τ + d − Cθ̇ − G − F]``
(eq. (81) with the sign of the torque corrected, see docs/plant.md). Links are solid cylinders
(mass m, length l, radius r, centre of mass at l/2, inertia ``m(3r² + l²)/12`` about the centre
for rotation about a transverse axis); θ1 is measured from the horizontal, θ2 relative to link 1,
gravity acts along −y. Before ``t_change`` the friction is ``F_i = v_i θ̇_i + k_i tanh(θ̇_i/ε)``
and d = 0; from ``t_change`` on the links have ``m_after``, ``l_after``, F = 0 and
``d_i = D sin(πt/3)``.

This module is the Python twin of the C plant FMU (``plant_models/c/twolinkrobot.c``): the same
expressions in the same order, so the two agree to rounding (a test holds them equal).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from plant_models import noise
from plant_models.parameters import RobotParameters

ArrayLike = Sequence[float] | np.ndarray
State4 = tuple[float, float, float, float]


class Phase(NamedTuple):
    """Coefficients of (79) valid on one side of ``t_change``.

    ``M11 = a1 + 2 a2 cos θ2``, ``M12 = a3 + a2 cos θ2``, ``M22 = a3``; ``Cθ̇ = a2 sin θ2 ·
    [−(2θ̇1θ̇2 + θ̇2²), θ̇1²]``; ``G1 = b1 cos θ1 + b2 cos(θ1 + θ2)``, ``G2 = b2 cos(θ1 + θ2)``.
    """

    a1: float
    a2: float
    a3: float
    b1: float
    b2: float
    v1: float
    v2: float
    k1: float
    k2: float
    eps: float
    D: float
    after: bool


def link_coefficients(
    m: ArrayLike, l: ArrayLike, r: ArrayLike, g: float
) -> tuple[float, float, float, float, float]:
    """Inertia and gravity coefficients ``(a1, a2, a3, b1, b2)`` of (79) for cylinder links."""
    m1, m2 = float(m[0]), float(m[1])
    l1, l2 = float(l[0]), float(l[1])
    r1, r2 = float(r[0]), float(r[1])
    lc1 = 0.5 * l1
    lc2 = 0.5 * l2
    i1 = m1 * (3.0 * r1 * r1 + l1 * l1) / 12.0
    i2 = m2 * (3.0 * r2 * r2 + l2 * l2) / 12.0
    a1 = i1 + i2 + m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2)
    a2 = m2 * l1 * lc2
    a3 = i2 + m2 * lc2 * lc2
    b1 = (m1 * lc1 + m2 * l1) * g
    b2 = m2 * lc2 * g
    return a1, a2, a3, b1, b2


def phase_before(params: RobotParameters) -> Phase:
    """Coefficients for t < t_change: nominal links, friction on, no disturbance."""
    p = params
    return Phase(*link_coefficients(p.m, p.l, p.r, p.g), *p.v, *p.k, p.eps, 0.0, False)


def phase_after(params: RobotParameters) -> Phase:
    """Coefficients for t ≥ t_change: changed links, no friction, disturbance D·sin(πt/3)."""
    p = params
    return Phase(
        *link_coefficients(p.m_after, p.l_after, p.r, p.g), 0.0, 0.0, 0.0, 0.0, p.eps, p.D, True
    )


def phase_at(t: float, params: RobotParameters) -> Phase:
    """The phase that applies at time ``t`` (the change holds for t ≥ t_change)."""
    return phase_after(params) if t >= params.t_change else phase_before(params)


def limit_torque(tau1: float, tau2: float, limit: float) -> tuple[float, float]:
    """Clip both torques to ``[−limit, limit]``; ``limit`` 0 or inf means no limit."""
    if 0.0 < limit < math.inf:
        tau1 = min(max(tau1, -limit), limit)
        tau2 = min(max(tau2, -limit), limit)
    return tau1, tau2


def _accel(
    t: float, q1: float, q2: float, w1: float, w2: float, tau1: float, tau2: float, ph: Phase
) -> tuple[float, float]:
    """θ̈ = M⁻¹[τ + d − Cθ̇ − G − F] (79), (81) on plain floats (the hot path)."""
    c2 = math.cos(q2)
    s2 = math.sin(q2)
    m11 = ph.a1 + 2.0 * ph.a2 * c2
    m12 = ph.a3 + ph.a2 * c2
    m22 = ph.a3
    h = ph.a2 * s2
    c12 = math.cos(q1 + q2)
    rhs1 = tau1 + h * (2.0 * w1 * w2 + w2 * w2) - ph.b1 * math.cos(q1) - ph.b2 * c12
    rhs2 = tau2 - h * w1 * w1 - ph.b2 * c12
    if ph.after:
        d = ph.D * math.sin(math.pi * t / 3.0)
        rhs1 = rhs1 + d
        rhs2 = rhs2 + d
    else:
        rhs1 = rhs1 - ph.v1 * w1 - ph.k1 * math.tanh(w1 / ph.eps)
        rhs2 = rhs2 - ph.v2 * w2 - ph.k2 * math.tanh(w2 / ph.eps)
    det = m11 * m22 - m12 * m12
    return (m22 * rhs1 - m12 * rhs2) / det, (m11 * rhs2 - m12 * rhs1) / det


def _energy(q1: float, q2: float, w1: float, w2: float, ph: Phase) -> float:
    """Kinetic ½θ̇ᵀMθ̇ plus potential energy (zero with both links horizontal)."""
    c2 = math.cos(q2)
    m11 = ph.a1 + 2.0 * ph.a2 * c2
    m12 = ph.a3 + ph.a2 * c2
    kinetic = 0.5 * (m11 * w1 * w1 + 2.0 * m12 * w1 * w2 + ph.a3 * w2 * w2)
    return kinetic + ph.b1 * math.sin(q1) + ph.b2 * math.sin(q1 + q2)


def _rk4(x: State4, tau1: float, tau2: float, t: float, h: float, ph: Phase) -> State4:
    """One classical RK4 step of the state ``(θ1, θ2, θ̇1, θ̇2)`` with τ held constant."""
    q1, q2, w1, w2 = x
    hh = 0.5 * h
    a1, a2 = _accel(t, q1, q2, w1, w2, tau1, tau2, ph)
    k1 = (w1, w2, a1, a2)
    y = (q1 + hh * k1[0], q2 + hh * k1[1], w1 + hh * k1[2], w2 + hh * k1[3])
    a1, a2 = _accel(t + hh, *y, tau1, tau2, ph)
    k2 = (y[2], y[3], a1, a2)
    y = (q1 + hh * k2[0], q2 + hh * k2[1], w1 + hh * k2[2], w2 + hh * k2[3])
    a1, a2 = _accel(t + hh, *y, tau1, tau2, ph)
    k3 = (y[2], y[3], a1, a2)
    y = (q1 + h * k3[0], q2 + h * k3[1], w1 + h * k3[2], w2 + h * k3[3])
    a1, a2 = _accel(t + h, *y, tau1, tau2, ph)
    k4 = (y[2], y[3], a1, a2)
    h6 = h / 6.0
    return tuple(  # type: ignore[return-value]
        x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(4)
    )


#: Largest number of sub-steps in one communication step (as PLANT_MAX_SUBSTEPS in the C FMUs).
MAX_SUBSTEPS = 1e8


def substep_count(span: float, h: float) -> int:
    """Number of RK4 sub-steps covering ``span`` with step ``h``; the last one is shortened."""
    if span / h > MAX_SUBSTEPS:
        raise ValueError(f"h_internal: {h!r} needs more than {MAX_SUBSTEPS:.0e} sub-steps")
    return max(1, math.ceil(span / h - 1e-9))


def _segment(
    x: State4, tau1: float, tau2: float, t0: float, t1: float, h: float, ph: Phase
) -> State4:
    """Integrate over ``[t0, t1]`` inside one phase; the last sub-step lands exactly on t1."""
    if t1 <= t0:
        return x
    n = substep_count(t1 - t0, h)
    for i in range(n):
        ta = t0 + i * h
        tb = t1 if i == n - 1 else t0 + (i + 1) * h
        x = _rk4(x, tau1, tau2, ta, tb - ta, ph)
        if not all(math.isfinite(value) for value in x):
            raise FloatingPointError(f"the state became non-finite at t = {tb!r}")
    return x


# --------------------------------------------------------------------------- public API


def mass_matrix(theta: ArrayLike, m: ArrayLike, l: ArrayLike, r: ArrayLike) -> np.ndarray:
    """Inertia matrix M(θ) of (79) for solid-cylinder links, shape (2, 2)."""
    a1, a2, a3, _, _ = link_coefficients(m, l, r, 0.0)
    c2 = math.cos(float(theta[1]))
    m12 = a3 + a2 * c2
    return np.array([[a1 + 2.0 * a2 * c2, m12], [m12, a3]])


def coriolis_torque(theta: ArrayLike, dtheta: ArrayLike, m: ArrayLike, l: ArrayLike) -> np.ndarray:
    """Centrifugal and Coriolis torques C(θ, θ̇)θ̇ of (79), shape (2,)."""
    _, a2, _, _, _ = link_coefficients(m, l, (0.0, 0.0), 0.0)
    h = a2 * math.sin(float(theta[1]))
    w1, w2 = float(dtheta[0]), float(dtheta[1])
    return np.array([-h * (2.0 * w1 * w2 + w2 * w2), h * w1 * w1])


def gravity_torque(theta: ArrayLike, m: ArrayLike, l: ArrayLike, g: float) -> np.ndarray:
    """Gravity torques G(θ) of (79) with gravity along −y and θ1 from the horizontal."""
    _, _, _, b1, b2 = link_coefficients(m, l, (0.0, 0.0), g)
    q1, q2 = float(theta[0]), float(theta[1])
    c12 = math.cos(q1 + q2)
    return np.array([b1 * math.cos(q1) + b2 * c12, b2 * c12])


def friction_torque(dtheta: ArrayLike, v: ArrayLike, k: ArrayLike, eps: float) -> np.ndarray:
    """Friction F(θ̇) of (79): viscous v·θ̇ plus Coulomb k·sign(θ̇) smoothed as k·tanh(θ̇/ε)."""
    w = np.asarray(dtheta, dtype=float)
    return np.asarray(v, dtype=float) * w + np.asarray(k, dtype=float) * np.tanh(w / eps)


def disturbance_torque(t: float, D: float) -> float:
    """Disturbance D·sin(πt/3) applied to each joint from ``t_change`` on (Section 4)."""
    return D * math.sin(math.pi * t / 3.0)


def forward_dynamics(
    theta: ArrayLike, dtheta: ArrayLike, tau: ArrayLike, t: float, params: RobotParameters
) -> np.ndarray:
    """Joint accelerations θ̈ of (79)/(81) at time ``t``, with the change at ``t_change``.

    Parameters
    ----------
    theta, dtheta : array_like, shape (2,)
        Joint angles (rad) and rates (rad/s).
    tau : array_like, shape (2,)
        Applied joint torques (N·m), clipped to ``params.torque_limit`` when it is active.
    t : float
        Time (s); for ``t >= params.t_change`` the changed links and the disturbance apply.
    params : RobotParameters
        The robot.

    Returns
    -------
    numpy.ndarray, shape (2,)
        θ̈ (rad/s²).
    """
    tau1, tau2 = limit_torque(float(tau[0]), float(tau[1]), params.torque_limit)
    ph = phase_at(t, params)
    a = _accel(
        t, float(theta[0]), float(theta[1]), float(dtheta[0]), float(dtheta[1]), tau1, tau2, ph
    )
    return np.array(a)


def mechanical_energy(
    theta: ArrayLike, dtheta: ArrayLike, m: ArrayLike, l: ArrayLike, r: ArrayLike, g: float
) -> float:
    """Kinetic plus potential energy (J); the potential is zero with both links horizontal."""
    a1, a2, a3, b1, b2 = link_coefficients(m, l, r, g)
    ph = Phase(a1, a2, a3, b1, b2, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, False)
    return _energy(float(theta[0]), float(theta[1]), float(dtheta[0]), float(dtheta[1]), ph)


def rk4_step(
    state4: ArrayLike, tau: ArrayLike, t: float, h: float, params: RobotParameters
) -> np.ndarray:
    """One classical RK4 step of ``[θ1, θ2, θ̇1, θ̇2]`` over ``[t, t + h]`` with τ held.

    The phase (before/after ``t_change``) is the one at ``t``; a step must not straddle
    ``t_change`` (:func:`advance` splits such steps).
    """
    tau1, tau2 = limit_torque(float(tau[0]), float(tau[1]), params.torque_limit)
    x = tuple(float(value) for value in state4)
    return np.array(_rk4(x, tau1, tau2, t, h, phase_at(t, params)))  # type: ignore[arg-type]


def advance(
    state4: ArrayLike, tau: ArrayLike, t: float, h_comm: float, params: RobotParameters
) -> np.ndarray:
    """One communication step of the plant FMU: ``[t, t + h_comm]`` with τ held.

    Sub-steps of ``params.h_internal`` (the last one shortened to land on ``t + h_comm``); a
    step that straddles ``t_change`` is split there, so the change happens exactly at
    ``t_change``. Raises ``FloatingPointError`` naming the time if the state becomes non-finite.
    """
    tau1, tau2 = limit_torque(float(tau[0]), float(tau[1]), params.torque_limit)
    x: State4 = tuple(float(value) for value in state4)  # type: ignore[assignment]
    t_end = t + h_comm
    h = params.h_internal
    if t < params.t_change < t_end:
        x = _segment(x, tau1, tau2, t, params.t_change, h, phase_before(params))
        x = _segment(x, tau1, tau2, params.t_change, t_end, h, phase_after(params))
    else:
        x = _segment(x, tau1, tau2, t, t_end, h, phase_at(t, params))
    return np.array(x)


@dataclass
class SimulationResult:
    """Outputs of :func:`simulate` at the communication points, as the FMU reports them."""

    time: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    energy: np.ndarray
    tau: np.ndarray


TorqueFunction = Callable[[float, np.ndarray, np.ndarray], ArrayLike]


def outputs(
    x: ArrayLike, tau: ArrayLike, t: float, params: RobotParameters, sample: Sequence[float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The FMU's outputs ``(θ, θ̇, θ̈, energy)`` at a communication point.

    ``sample`` holds the six noise values added to θ, θ̇ and θ̈; the energy is noise-free.
    """
    theta = np.array([x[0], x[1]], dtype=float)
    dtheta = np.array([x[2], x[3]], dtype=float)
    ddtheta = forward_dynamics(theta, dtheta, tau, t, params)
    ph = phase_at(t, params)
    energy = _energy(float(x[0]), float(x[1]), float(x[2]), float(x[3]), ph)
    s = np.asarray(sample, dtype=float)
    return theta + s[0:2], dtheta + s[2:4], ddtheta + s[4:6], energy


def simulate(
    params: RobotParameters,
    torque_fn: TorqueFunction,
    t_end: float,
    h_comm: float,
    start_time: float = 0.0,
) -> SimulationResult:
    """Reference run of the plant with the FMU's master-side semantics.

    At each communication point ``t_k = start_time + k·h_comm`` the measured outputs are
    passed to ``torque_fn(t_k, theta, dtheta)``, the returned torque is applied and held over
    ``[t_k, t_k + h_comm]`` (:func:`advance`), and the outputs at ``t_k`` (θ̈ with that torque)
    are recorded. Noise is drawn as in the FMU (six samples per communication point).

    Returns
    -------
    SimulationResult
        Arrays of length ``round((t_end − start_time)/h_comm) + 1``.
    """
    steps = round((t_end - start_time) / h_comm)
    rng, sample = noise.draw(noise.seed_state(params.noise_seed), params.noise_std)
    x = np.array([*params.theta0, *params.dtheta0])
    rows: dict[str, list] = {key: [] for key in ("time", "theta", "dtheta", "ddtheta", "energy")}
    taus = []
    tau_prev = np.zeros(2)
    for k in range(steps + 1):
        t = start_time + k * h_comm
        theta, dtheta, _, _ = outputs(x, tau_prev, t, params, sample)
        tau = np.asarray(torque_fn(t, theta, dtheta), dtype=float)
        theta, dtheta, ddtheta, energy = outputs(x, tau, t, params, sample)
        for key, value in zip(rows, (t, theta, dtheta, ddtheta, energy), strict=True):
            rows[key].append(value)
        taus.append(tau)
        if k < steps:
            x = advance(x, tau, t, h_comm, params)
            rng, sample = noise.draw(rng, params.noise_std)
            tau_prev = tau
    return SimulationResult(
        time=np.array(rows["time"]),
        theta=np.array(rows["theta"]),
        dtheta=np.array(rows["dtheta"]),
        ddtheta=np.array(rows["ddtheta"]),
        energy=np.array(rows["energy"]),
        tau=np.array(taus),
    )
