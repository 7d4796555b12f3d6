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

All functions are pure and take NumPy arrays; :func:`robust_inverse_2x2` is a plain-float version
of the same inverse for the n = 2 fast path.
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
    "robust_inverse_2x2",
    "singular_value_gain",
]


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


def condition_number(s_max: float, s_min: float) -> float:
    """2-norm condition number ``s_max / s_min`` of ``W2 φ`` (``inf`` when singular, never NaN)."""
    if s_min > 0.0:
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
    return inverse, condition_number(float(s[0]), float(s[-1]))


# Enum members as module constants: an attribute look-up on an Enum class costs ~70 ns.
_CUTOFF, _PSEUDO = InverseMethod.CUTOFF, InverseMethod.PSEUDO


def robust_inverse_2x2(
    m11: float, m12: float, m21: float, m22: float, threshold: float, method: InverseMethod
) -> tuple[float, float, float, float, float]:
    """Plain-float :func:`robust_inverse` of a 2×2 matrix (same mathematics, no NumPy).

    Uses ``Mᵀ h(M Mᵀ)`` with the closed-form spectrum of the symmetric 2×2 ``S = M Mᵀ``:
    for ``CUTOFF`` with ``s_min ≥ ε`` it is the adjugate formula of the exact inverse.

    Returns
    -------
    tuple of float
        ``(i11, i12, i21, i22, condition)``.
    """
    if max(abs(m11), abs(m12), abs(m21), abs(m22)) > 1e150 or threshold < 1e-150:
        return _via_svd_2x2(m11, m12, m21, m22, threshold, method)  # squares would overflow
    det = m11 * m22 - m12 * m21
    s11 = m11 * m11 + m12 * m12
    s22 = m21 * m21 + m22 * m22
    s12 = m11 * m21 + m12 * m22
    half_trace = 0.5 * (s11 + s22)
    radius = math.hypot(0.5 * (s11 - s22), s12)
    lam_max = half_trace + radius
    # λmin = det² / λmax is exact and free of cancellation.
    lam_min = det * det / lam_max if lam_max > 0.0 else 0.0
    s_max = math.sqrt(lam_max)
    s_min = math.sqrt(lam_min)
    cond = s_max / s_min if s_min > 0.0 else math.inf  # condition_number, inlined
    eps2 = threshold * threshold
    if method is _CUTOFF and lam_min >= eps2 and det != 0.0:
        inv_det = 1.0 / det
        return m22 * inv_det, -m12 * inv_det, -m21 * inv_det, m11 * inv_det, cond
    if method is _PSEUDO:
        return _via_svd_2x2(m11, m12, m21, m22, threshold, method)
    # h(S) for the symmetric S = Q diag(λmax, λmin) Qᵀ, then M⁺ = Mᵀ h(S).
    if method is _CUTOFF:
        h_max = 1.0 / max(lam_max, eps2)
        h_min = 1.0 / max(lam_min, eps2)
    else:
        h_max = 1.0 / (lam_max + eps2)
        h_min = 1.0 / (lam_min + eps2)
    # Eigenvector of λmax: (s12, λmax − s11) or (λmax − s22, s12), the better conditioned one.
    if s11 >= s22:
        e1, e2 = lam_max - s22, s12
    else:
        e1, e2 = s12, lam_max - s11
    norm = math.hypot(e1, e2)
    if norm > 0.0:
        e1, e2 = e1 / norm, e2 / norm
    else:
        e1, e2 = 1.0, 0.0
    dh = h_max - h_min
    h11 = h_min + dh * e1 * e1
    h12 = dh * e1 * e2
    h22 = h_min + dh * e2 * e2
    return (
        m11 * h11 + m21 * h12,
        m11 * h12 + m21 * h22,
        m12 * h11 + m22 * h12,
        m12 * h12 + m22 * h22,
        cond,
    )


def _via_svd_2x2(
    m11: float, m12: float, m21: float, m22: float, threshold: float, method: InverseMethod
) -> tuple[float, float, float, float, float]:
    inverse, cond = robust_inverse(np.array([[m11, m12], [m21, m22]]), threshold, method)
    (i11, i12), (i21, i22) = inverse.tolist()
    return i11, i12, i21, i22, cond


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


def apply_input_limits(gamma_u: np.ndarray, input_bound: float, torque_limit: float) -> np.ndarray:
    """The applied input ``u`` for a desired ``γ(u)`` of (39): saturation (3), then actuator limit.

    Inside ``|γ| < b`` the saturation (3) is the identity, so ``u = γ(u)``; outside, no ``u``
    realises the desired value and the closest realisable one, ``b·sign``, is applied. The
    actuator limit ``torque_limit`` clips the result (``inf`` = none).
    """
    bound = min(input_bound, torque_limit)
    if math.isinf(bound):
        return gamma_u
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
