"""Feedback-linearizing neurocontrol (39)–(40), the robust inverse of W2φ, and the PD baseline (87).

The control law of Section 3 of Rodríguez & Yu (2012) cancels the identified dynamics of the
neural model (34) and imposes the linear error dynamics (41)::

    γ(u) = U1 + [W2 φ]⁻¹ U2                              (39)
    U1   = [W2 φ]⁻¹ [ϕ(x*, t) − A x* − W1 σ]              (40)
    dΔ*/dt = A Δ* + U2 + d_t                              (41)

The paper takes ``[W2 φ]⁻¹`` as the pseudo-inverse in (88). Here it is a *robust inverse*
(:func:`robust_inverse`): a spectral function of the singular values that equals the exact
inverse while ``W2 φ`` is well conditioned, stays bounded near singularity, is continuous through
an exactly singular matrix and never produces non-finite values for finite input.

All functions are pure and take NumPy arrays (the native core, ``fmu_controller/csrc``, is held
equal to them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

__all__ = [
    "InverseMethod",
    "Linearization",
    "apply_input_limits",
    "condition_number",
    "feedback_linearization",
    "outer_loop_reference",
    "pd_control",
    "robust_inverse",
    "singular_value_gain",
]


_EPS = float(np.finfo(float).eps)


class InverseMethod(StrEnum):
    """How the robust inverse treats small singular values s of ``W2 φ``.

    ``CUTOFF``: ``g(s) = s / max(s, ε)²`` — exactly ``1/s`` for ``s ≥ ε``, then falls linearly to 0
    (continuous at ``s = ε`` and at ``s = 0``; gain bounded by ``1/ε``).
    ``DAMPED``: damped least squares, ``g(s) = s / (s² + ε²)`` (gain bounded by ``1/(2ε)``; biased
    by the factor ``s²/(s² + ε²)`` everywhere).
    ``PSEUDO``: the Moore–Penrose pseudo-inverse of (88) with a relative rank cut-off ``ε·s_max``;
    discontinuous where a singular value crosses the cut-off — kept for reproducing the paper only.
    """

    CUTOFF = "cutoff"
    DAMPED = "damped"
    PSEUDO = "pseudo"


def singular_value_gain(
    s: np.ndarray, threshold: float, method: InverseMethod, scale: float = 1.0
) -> np.ndarray:
    """Gain ``g(σ)`` applied to each singular value ``σ = scale·s`` by :func:`robust_inverse`.

    Parameters
    ----------
    s : numpy.ndarray
        Singular values (≥ 0) of the matrix divided by ``scale``.
    threshold : float
        ε of the chosen method (> 0), in the units of σ (relative to σ_max for ``PSEUDO``).
    method : InverseMethod
        See :class:`InverseMethod`.
    scale : float
        ``scale > 0`` with ``σ = scale·s`` (lets matrices near the float limits be handled
        without overflow: σ itself is never formed where it could overflow).

    Returns
    -------
    numpy.ndarray
        ``g(σ)`` (``cutoff``: ``σ/max(σ, ε)²``; ``damped``: ``σ/(σ² + ε²)``; ``pseudo``: ``1/σ``
        above the cut-off), finite and ≥ 0.
    """
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        sigma = scale * s  # may overflow to inf: used in comparisons only
        inv_sigma = (1.0 / scale) / s  # 1/σ, used only where σ is not small
        if method is InverseMethod.PSEUDO:
            cut = threshold * (float(np.max(s)) if s.size else 0.0)
            return np.where(s > cut, inv_sigma, 0.0)
        large = sigma >= threshold
        rel = np.where(large, threshold * inv_sigma, sigma / threshold)  # ≤ 1
        below = sigma / threshold / threshold  # σ/ε², used only where σ < ε
        if method is InverseMethod.CUTOFF:
            return np.where(large, inv_sigma, below)
        return np.where(large, inv_sigma, below) / (1.0 + rel * rel)


def condition_number(s_max: float, s_min: float, n: int = 1) -> float:
    """2-norm condition number ``s_max / s_min`` of the n×n ``W2 φ`` (never NaN).

    ``inf`` when the matrix is numerically singular: ``s_min ≤ n·eps·s_max``, the rank rule of
    :func:`numpy.linalg.matrix_rank` (two SVDs of a singular matrix give different rounding-level
    ``s_min``; this makes the result independent of which one computed it).
    """
    if s_min > n * _EPS * s_max:
        return s_max / s_min
    return math.inf


def robust_inverse(
    matrix: np.ndarray, threshold: float, method: InverseMethod = InverseMethod.CUTOFF
) -> tuple[np.ndarray, float]:
    """Robust inverse ``V g(Σ) Uᵀ`` of ``matrix = U Σ Vᵀ`` (the ``[W2 φ]⁻¹`` of (39), (40), (88)).

    For ``CUTOFF`` and ``DAMPED`` the result can be written ``Mᵀ h(M Mᵀ)`` with a continuous ``h``,
    so it is a continuous function of the matrix, also through an exactly singular one; for a
    matrix whose smallest singular value is at least ε, ``CUTOFF`` returns the exact inverse.

    Parameters
    ----------
    matrix : numpy.ndarray
        Square ``(n, n)`` matrix, here ``W2 φ(x)``.
    threshold : float
        ε (> 0), in the units of the matrix's singular values (relative to ``s_max`` for
        ``PSEUDO``).
    method : InverseMethod
        See :class:`InverseMethod`.

    Returns
    -------
    inverse : numpy.ndarray
        ``(n, n)``; finite whenever ``matrix`` is finite.
    condition : float
        ``s_max / s_min`` of ``matrix`` (``inf`` when singular).
    """
    scale = float(np.max(np.abs(matrix))) if matrix.size else 0.0
    if scale == 0.0:
        return np.zeros_like(matrix, dtype=float), math.inf
    u, s, vt = np.linalg.svd(matrix / scale)  # entries ≤ 1: the SVD cannot overflow
    gain = singular_value_gain(s, threshold, method, scale)
    inverse = (vt.T * gain) @ u.T
    return inverse, condition_number(float(s[0]), float(s[-1]), matrix.shape[0])


@dataclass(frozen=True)
class Linearization:
    """Result of :func:`feedback_linearization`.

    Attributes
    ----------
    u1 : numpy.ndarray
        Direct control part U1 of (40).
    w2phi_inverse : numpy.ndarray
        The robust inverse of ``W2 φ`` used in (39)–(40).
    condition : float
        Condition number of ``W2 φ``.
    """

    u1: np.ndarray
    w2phi_inverse: np.ndarray
    condition: float


def feedback_linearization(
    a_matrix: np.ndarray,
    w1: np.ndarray,
    w2: np.ndarray,
    sigma: np.ndarray,
    phi: np.ndarray,
    x_ref: np.ndarray,
    phi_ref: np.ndarray,
    threshold: float,
    method: InverseMethod = InverseMethod.CUTOFF,
) -> Linearization:
    """Direct control part ``U1 = [W2 φ]⁻¹ [ϕ(x*, t) − A x* − W1 σ]`` of (40).

    Parameters
    ----------
    a_matrix, w1, w2 : numpy.ndarray
        ``A``, ``W1``, ``W2`` of the neural model (34), ``(n, n)``.
    sigma : numpy.ndarray
        ``σ`` evaluated at the activation argument, ``(n,)`` (eq. 4).
    phi : numpy.ndarray
        Diagonal of ``φ`` at the activation argument, ``(n,)`` (eq. 5).
    x_ref : numpy.ndarray
        Reference state ``x*`` of the neural state (position level: θ*; velocity level: v*).
    phi_ref : numpy.ndarray
        ``ϕ(x*, t) = dx*/dt`` of the reference model (36).
    threshold, method
        Robust-inverse settings, see :func:`robust_inverse`.

    Returns
    -------
    Linearization
    """
    w2phi = w2 * phi[np.newaxis, :]
    inverse, condition = robust_inverse(w2phi, threshold, method)
    u1 = inverse @ (phi_ref - a_matrix @ x_ref - w1 @ sigma)
    return Linearization(u1=u1, w2phi_inverse=inverse, condition=condition)


def apply_input_limits(
    gamma_u: np.ndarray, input_bound: np.ndarray, torque_limit: np.ndarray
) -> np.ndarray:
    """The applied input ``u`` for a desired ``γ(u)`` of (39): saturation (3), then actuator limit.

    Inside ``|γ_i| < b_i`` the saturation (3) is the identity, so ``u = γ(u)``; outside, no
    ``u`` realises the desired value and the closest realisable one, ``b_i·sign``, is applied.
    The actuator limit ``torque_limit_i`` clips the result. Both are per joint (vectors of n);
    ``inf`` entries mean none.
    """
    bound = np.minimum(input_bound, torque_limit)
    return np.clip(gamma_u, -bound, bound)


def outer_loop_reference(
    q: np.ndarray,
    q_ref: np.ndarray,
    x: np.ndarray,
    x_ref: np.ndarray,
    dx_ref: np.ndarray,
    lambda_outer: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity-level kinematic outer loop: reference ``v*`` and ``ϕ = dv*/dt`` for (39)–(40).

    ``v* = θ̇* − Λ(θ − θ*)`` and ``ϕ = θ̈* − Λ(θ̇ − θ̇*)``, with the neural state ``x = θ̇``,
    ``q = θ``. The inner tracking error ``Δ* = θ̇ − v* = ė + Λe`` (``e = θ − θ*``) is a sliding
    variable: ``Δ* → 0`` gives ``e → 0`` with the rates of ``−Λ``.

    Returns
    -------
    v_star, phi_ref : numpy.ndarray
    """
    v_star = x_ref - lambda_outer @ (q - q_ref)
    phi_ref = dx_ref - lambda_outer @ (x - x_ref)
    return v_star, phi_ref


def pd_control(
    error: np.ndarray, error_rate: np.ndarray, kp: np.ndarray, kd: np.ndarray
) -> np.ndarray:
    """PD baseline (87): ``τ = −Kp (θ − θ*) − Kd (θ̇ − θ̇*)``.

    Parameters
    ----------
    error : numpy.ndarray
        ``θ − θ*``.
    error_rate : numpy.ndarray
        ``θ̇ − θ̇*``.
    kp, kd : numpy.ndarray
        ``(n, n)`` gains (the paper: 10·I and 5·I).
    """
    return -(kp @ error) - kd @ error_rate
