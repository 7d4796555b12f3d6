"""The four robust compensators U2 of Section 3: (A) exact (43), (B) approximate (46)–(47),
(C) sliding mode (59)–(64) with the boundary layer of Remark 7, (D) local optimal (66)–(78).

Each compensator produces the U2 of (39) that acts on the closed-loop error equation (41)
``dΔ*/dt = A Δ* + U2 + d_t``. The functions here are pure; the controller
(:mod:`fmu_controller.controller`) decides which inputs (previous control, history) they get.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fmu_controller.errors import InfeasibleDesignError
from fmu_controller.matrix_equations import (
    minimal_lambda4,
    solve_local_optimal_riccati,
    solve_lyapunov,
)

__all__ = [
    "LocalOptimalDesign",
    "QPResult",
    "approximate_compensation",
    "delayed_sample",
    "exact_compensation",
    "finite_difference",
    "local_optimal_constrained",
    "local_optimal_design",
    "local_optimal_riccati_residual",
    "local_optimal_unconstrained",
    "minimal_sliding_gain",
    "sliding_gain_sufficient",
    "sliding_lyapunov_matrix",
    "sliding_mode_compensation",
]


# --------------------------------------------------------------------------------------------
# (A) exact compensation, (B) finite-difference approximation
# --------------------------------------------------------------------------------------------


def exact_compensation(
    a_matrix: np.ndarray,
    x: np.ndarray,
    x_hat: np.ndarray,
    dx: np.ndarray,
    dx_hat: np.ndarray,
) -> np.ndarray:
    """(A) exact compensation (43): ``U2 = A (x − x̂) − (ẋ − dx̂/dt)`` = ``−d_t`` of (42).

    Parameters
    ----------
    a_matrix : numpy.ndarray
        ``A`` of the neural model.
    x, x_hat : numpy.ndarray
        Measured state and neural state.
    dx : numpy.ndarray
        Measured ``ẋ`` (case A) or its finite-difference estimate (case B, eq. 46).
    dx_hat : numpy.ndarray
        ``dx̂/dt`` of the neural model (2)/(84). It depends on ``γ(u)`` of the same instant, an
        algebraic loop; the controller evaluates it with the control of the previous sample.
    """
    return a_matrix @ (x - x_hat) - (dx - dx_hat)


def finite_difference(x: np.ndarray, x_past: np.ndarray, tau: float) -> np.ndarray:
    """Difference quotient ``(x_t − x_{t−τ}) / τ`` of (46)."""
    return (x - x_past) / tau


def approximate_compensation(
    a_matrix: np.ndarray,
    x: np.ndarray,
    x_hat: np.ndarray,
    x_past: np.ndarray,
    tau: float,
    dx_hat: np.ndarray,
) -> np.ndarray:
    """(B) approximate compensation (47): (43) with ``ẋ ≈ (x_t − x_{t−τ}) / τ`` (46)."""
    return exact_compensation(a_matrix, x, x_hat, finite_difference(x, x_past, tau), dx_hat)


def delayed_sample(
    times: list[float], samples: list[np.ndarray], t_query: float
) -> tuple[np.ndarray, float]:
    """``x(t_query)`` from a sample history, linear between samples (for ``x_{t−τ}`` of (46)).

    Parameters
    ----------
    times : list of float
        Sample times, increasing (at least one).
    samples : list of numpy.ndarray
        ``x`` at those times.
    t_query : float
        ``t − τ``.

    Returns
    -------
    x_past : numpy.ndarray
        Interpolated sample; before the first sample, the first sample itself.
    t_used : float
        The time the returned sample stands for (``t_query``, or the first sample's time when
        the history does not reach back to ``t_query`` yet, at start-up).
    """
    if t_query <= times[0]:
        return samples[0], times[0]
    for i in range(len(times) - 1, -1, -1):
        if times[i] <= t_query:
            if i == len(times) - 1:
                return samples[i], times[i]
            t0, t1 = times[i], times[i + 1]
            w = (t_query - t0) / (t1 - t0)
            return samples[i] + w * (samples[i + 1] - samples[i]), t_query
    return samples[0], times[0]  # pragma: no cover - unreachable


# --------------------------------------------------------------------------------------------
# (C) sliding mode
# --------------------------------------------------------------------------------------------


def sliding_lyapunov_matrix(a_matrix: np.ndarray) -> np.ndarray:
    """P3 of the Lyapunov equation (59) ``AᵀP3 + P3A = −I``."""
    n = a_matrix.shape[0]
    return solve_lyapunov(a_matrix, np.eye(n))


def minimal_sliding_gain(p3: np.ndarray, disturbance_bound: float) -> float:
    """``λmax(P3)·d̄``: the sliding gain must exceed it (64)."""
    return float(np.max(np.linalg.eigvalsh(0.5 * (p3 + p3.T)))) * disturbance_bound


def sliding_gain_sufficient(k: float, p3: np.ndarray, disturbance_bound: float) -> bool:
    """The gain rule (64) ``k > λmax(P3)·d̄`` that makes ``dV/dt < 0`` in (63)."""
    return k > minimal_sliding_gain(p3, disturbance_bound)


def sliding_mode_compensation(
    delta_star: np.ndarray, gain_matrix: np.ndarray, boundary_layer: float
) -> np.ndarray:
    """(C) sliding-mode compensation (61): ``U2 = −k P3⁻¹ sgn(Δ*)``.

    Parameters
    ----------
    delta_star : numpy.ndarray
        Tracking error ``Δ* = x − x*`` (37).
    gain_matrix : numpy.ndarray
        ``k P3⁻¹`` (or ``k I`` to reproduce the paper's (90) ``−10 sgn(θ − θ*)``).
    boundary_layer : float
        ε of Remark 7: ``0`` uses ``sgn`` of (62) (``sgn(0) = 0``); ``ε > 0`` the continuous
        ``sat(Δ*/ε)`` — linear with slope ``1/ε`` inside ``|Δ*_i| ≤ ε``.
    """
    if boundary_layer > 0.0:
        switching = np.clip(delta_star / boundary_layer, -1.0, 1.0)
    else:
        switching = np.sign(delta_star)
    return -(gain_matrix @ switching)


# --------------------------------------------------------------------------------------------
# (D) local optimal control
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LocalOptimalDesign:
    """Design of the local optimal compensator (66)–(78).

    Attributes
    ----------
    p4 : numpy.ndarray
        Solution of (70) ``AᵀP4 + P4A + P4Λ4P4 + Q4 = 0``.
    lambda4 : numpy.ndarray
        Λ4 used in (70) (the minimal one of (76) unless given).
    gain : numpy.ndarray
        ``K = R4⁻¹P4``: ``U2 = −K Δ*`` is the exact minimiser of Ψ (72).
    """

    p4: np.ndarray
    lambda4: np.ndarray
    gain: np.ndarray


def local_optimal_riccati_residual(
    a_matrix: np.ndarray, q4: np.ndarray, lambda4: np.ndarray, p4: np.ndarray
) -> float:
    """Max-abs residual of (70): ``‖AᵀP4 + P4A + P4Λ4P4 + Q4‖_max``."""
    res = a_matrix.T @ p4 + p4 @ a_matrix + p4 @ lambda4 @ p4 + q4
    return float(np.max(np.abs(res)))


def local_optimal_design(
    a_matrix: np.ndarray,
    q4: np.ndarray,
    r4: np.ndarray,
    lambda4: np.ndarray | None = None,
) -> LocalOptimalDesign:
    """P4 of (70) with Λ4 of (76), and the LQ gain ``K = R4⁻¹ P4``.

    The minimiser of ``Ψ(U) = 2Δ*ᵀP4U + UᵀR4U`` (72) is ``U = −R4⁻¹P4Δ*``; the paper prints
    ``−2R4⁻¹P4Δ*`` (78). This function returns the exact minimiser's gain.

    With the minimal Λ4 of (76), (70) reads ``(AᵀP4 + Q4)ᵀ Q4⁻¹ (AᵀP4 + Q4) = 0``, whose only
    solution is ``P4 = −A⁻ᵀ Q4`` (a double root: the Hamiltonian has eigenvalues at 0); it is
    admissible only when that matrix is symmetric positive definite
    (:func:`fmu_controller.matrix_equations.solve_local_optimal_riccati` uses this closed form;
    the residual of (70) is checked here again).

    Raises
    ------
    InfeasibleDesignError
        When (70) has no symmetric positive-definite solution.
    """
    q4 = np.asarray(q4, dtype=float)
    lam = minimal_lambda4(a_matrix, q4) if lambda4 is None else np.asarray(lambda4, dtype=float)
    p4 = _solve_p4(a_matrix, q4, lam, minimal=lambda4 is None)
    gain = np.linalg.solve(r4, p4)
    return LocalOptimalDesign(p4=p4, lambda4=lam, gain=gain)


def _solve_p4(a_matrix: np.ndarray, q4: np.ndarray, lam: np.ndarray, minimal: bool) -> np.ndarray:
    p4 = solve_local_optimal_riccati(a_matrix, q4, None if minimal else lam)
    scale = max(1.0, float(np.max(np.abs(q4))))
    residual = local_optimal_riccati_residual(a_matrix, q4, lam, p4)
    if not (residual <= 1e-8 * scale and _is_spd(p4)):
        raise InfeasibleDesignError(
            "Riccati (70)", f"the solution is not positive definite or inaccurate ({residual:.3g})"
        )
    return 0.5 * (p4 + p4.T)


def _is_spd(p: np.ndarray) -> bool:
    sym = 0.5 * (p + p.T)
    return bool(np.all(np.isfinite(sym))) and float(np.min(np.linalg.eigvalsh(sym))) > 0.0


def local_optimal_unconstrained(delta_star: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """Unconstrained local optimal law (78): ``U2 = −K Δ*`` (``K = R4⁻¹P4`` or a given gain)."""
    return -(gain @ delta_star)


@dataclass(frozen=True)
class QPResult:
    """Solution of the constrained local optimal problem (77).

    Attributes
    ----------
    u2 : numpy.ndarray
        The minimiser (or the unconstrained law when the QP is infeasible).
    exitflag : int
        daqp's exit flag (1 = optimal, 2 = soft optimal, −1 = infeasible, ...).
    iterations : int
        Active-set iterations.
    """

    u2: np.ndarray
    exitflag: int
    iterations: int


def local_optimal_constrained(
    delta_star: np.ndarray,
    weight: np.ndarray,
    r4: np.ndarray,
    u1: np.ndarray,
    a0: np.ndarray,
    b0: np.ndarray,
    input_map: np.ndarray | None = None,
) -> QPResult:
    """Constrained local optimal law (77), solved by daqp every step.

    ``min_U Ψ(U) = 2Δ*ᵀ P U + Uᵀ R4 U`` subject to ``A0 (U1 + U) ≤ B0``, i.e. the daqp problem
    ``min ½ Uᵀ(2R4)U + (2PΔ*)ᵀU`` s.t. ``A0 U ≤ B0 − A0 U1``. Without active constraints the
    solution is ``−R4⁻¹ P Δ*``.

    Parameters
    ----------
    delta_star : numpy.ndarray
        Tracking error Δ*.
    weight : numpy.ndarray
        ``P`` of Ψ: P4 of (70), or ``R4 K`` for a directly given gain K (so that the unconstrained
        solution is ``−K Δ*``).
    r4 : numpy.ndarray
        ``R4 = R4ᵀ > 0``.
    u1 : numpy.ndarray
        U1 of (40).
    a0, b0 : numpy.ndarray
        ``(m, n)`` and ``(m,)``.
    input_map : numpy.ndarray, optional
        ``B`` of the variant ``A0 (U1 + B U) ≤ B0``; with ``B = [W2φ]⁻¹`` the constraint acts on
        the applied ``γ(u)`` of (39) instead of the printed ``U1 + U``. None = as printed.

    Returns
    -------
    QPResult
        When daqp reports infeasibility (exitflag < 0 with no usable solution), the unconstrained
        law is returned with that flag, so the caller can report it.
    """
    import daqp

    h = np.array(2.0 * r4, order="C")
    f = np.ascontiguousarray(2.0 * (weight @ delta_star))
    a = np.array(a0 if input_map is None else a0 @ input_map, dtype=float, order="C")
    # (np.array copies: daqp needs writable buffers)
    bupper = np.ascontiguousarray(b0 - a0 @ u1, dtype=float)
    blower = np.full_like(bupper, -1e30)
    sense = np.zeros(bupper.shape[0], dtype=np.int32)
    x, _fval, exitflag, info = daqp.solve(h, f, a, bupper, blower, sense)
    exitflag = int(exitflag)
    iterations = int(info["iterations"]) if isinstance(info, dict) else 0
    x = np.asarray(x, dtype=float)
    if exitflag < 0 or not np.all(np.isfinite(x)):
        return QPResult(
            u2=-np.linalg.solve(r4, weight @ delta_star), exitflag=exitflag, iterations=iterations
        )
    return QPResult(u2=x, exitflag=exitflag, iterations=iterations)
