"""Matrix equations of the design: Riccati (14), (70), Lyapunov (59), Λ4 (76), condition (13).

The Riccati equations of the paper carry a **plus** sign on the quadratic term,

.. math::  AᵀP + PA + PRP + Q = 0 ,  \\qquad R = Rᵀ > 0,\\; Q = Qᵀ > 0,

so they are not the control CARE (whose quadratic term is −PBR⁻¹BᵀP). With the Hamiltonian

.. math::  H = \\begin{bmatrix} A & R \\\\ -Q & -Aᵀ \\end{bmatrix},

a solution P gives H [I; P] = [I; P](A + RP). When H has no eigenvalue on the imaginary axis,
its n-dimensional stable invariant subspace span[U1; U2] (ordered real Schur form) yields the
stabilising solution P = U2 U1⁻¹ (A + RP Hurwitz), which is the smallest positive solution.
Eigenvalues on the imaginary axis mean that no stabilising solution exists; for diagonal
designs this is exactly a violation of the frequency condition (13) (per channel
aᵢ² > rᵢ qᵢ).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from fmu_controller.errors import InfeasibleDesignError

__all__ = [
    "frequency_condition",
    "minimal_lambda4",
    "solve_identifier_riccati",
    "solve_local_optimal_riccati",
    "solve_lyapunov",
]

_SYMMETRY_TOLERANCE = 1e-8
_RESIDUAL_TOLERANCE = 1e-8


def _square(name: str, value: np.ndarray, n: int | None = None) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim != 2 or array.shape[0] != array.shape[1]:
        raise ValueError(f"{name} must be a square matrix, got shape {array.shape}")
    if n is not None and array.shape[0] != n:
        raise ValueError(f"{name} must be {n}x{n}, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


def _symmetric_positive_definite(
    equation: str, name: str, matrix: np.ndarray, *, check_only: bool = False
) -> np.ndarray:
    """Symmetrise ``matrix`` after checking it is symmetric and positive definite."""
    scale = max(1.0, float(np.max(np.abs(matrix))))
    if np.max(np.abs(matrix - matrix.T)) > _SYMMETRY_TOLERANCE * scale:
        raise InfeasibleDesignError(equation, f"{name} is not symmetric")
    symmetric = 0.5 * (matrix + matrix.T)
    smallest = float(np.linalg.eigvalsh(symmetric)[0])
    if not smallest > 0.0:
        raise InfeasibleDesignError(
            equation, f"{name} is not positive definite (smallest eigenvalue {smallest:.3g})"
        )
    return matrix if check_only else symmetric


def _check_residual(equation: str, residual: np.ndarray, scale: float) -> None:
    size = float(np.max(np.abs(residual)))
    if not size <= _RESIDUAL_TOLERANCE * scale:
        raise InfeasibleDesignError(
            equation, f"the computed solution is inaccurate (residual {size:.3g})"
        )


def _solve_plus_riccati(equation: str, a: np.ndarray, r: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Stabilising solution of AᵀP + PA + PRP + Q = 0 from the Hamiltonian's stable subspace."""
    n = a.shape[0]
    r = _symmetric_positive_definite(equation, "R", r)
    q = _symmetric_positive_definite(equation, "Q", q)
    hamiltonian = np.block([[a, r], [-q, -a.T]])
    norm = float(np.linalg.norm(hamiltonian, 1))
    eigenvalues = np.linalg.eigvals(hamiltonian)
    closest = float(np.min(np.abs(eigenvalues.real)))
    if closest <= 1e-9 * norm:
        raise InfeasibleDesignError(
            equation,
            "the Hamiltonian [[A, R], [-Q, -A^T]] has eigenvalues on the imaginary axis "
            f"(|Re λ| = {closest:.3g}): the frequency condition (13) is violated, "
            "there is no stabilising solution",
        )
    _, vectors, stable = scipy.linalg.schur(hamiltonian, output="real", sort="lhp")
    if stable != n:
        raise InfeasibleDesignError(
            equation, f"the Hamiltonian has {stable} stable eigenvalues instead of {n}"
        )
    u1, u2 = vectors[:n, :n], vectors[n:, :n]
    if np.linalg.cond(u1) > 1e12:
        raise InfeasibleDesignError(equation, "the stable invariant subspace is not a graph")
    p = np.linalg.solve(u1.T, u2.T).T  # P = U2 U1⁻¹
    p = _symmetric_positive_definite(equation, "P", p)
    residual = a.T @ p + p @ a + p @ r @ p + q
    _check_residual(equation, residual, float(np.max(np.abs(q))) + 1.0)
    return p


def solve_identifier_riccati(a: np.ndarray, r: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Solve the identifier's Riccati equation (14): AᵀP + PA + PRP + Q = 0.

    Parameters
    ----------
    a : np.ndarray
        A of (2), shape (n, n), Hurwitz.
    r : np.ndarray
        R = W̄1 + W̄2 + Λf of (12), symmetric positive definite.
    q : np.ndarray
        Q = Dσ + ū Dφ + Q0 of (12), symmetric positive definite.

    Returns
    -------
    np.ndarray
        The stabilising (smallest) solution P = Pᵀ > 0 (assumption A2); A + RP is Hurwitz.

    Raises
    ------
    InfeasibleDesignError
        When the Hamiltonian has eigenvalues on the imaginary axis (frequency condition (13)
        fails), R or Q is not symmetric positive definite, or P is not positive definite.
    """
    a = _square("A", a)
    n = a.shape[0]
    return _solve_plus_riccati("Riccati (14)", a, _square("R", r, n), _square("Q", q, n))


def solve_lyapunov(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Solve the Lyapunov equation AᵀP + PA = −Q ((59) with Q = I).

    Returns
    -------
    np.ndarray
        P = Pᵀ > 0 (exists and is unique when A is Hurwitz and Q > 0).

    Raises
    ------
    InfeasibleDesignError
        When A is not Hurwitz, Q is not symmetric positive definite, or P is not positive
        definite.
    """
    equation = "Lyapunov (59)"
    a = _square("A", a)
    q = _symmetric_positive_definite(equation, "Q", _square("Q", q, a.shape[0]))
    spectral_abscissa = float(np.max(np.linalg.eigvals(a).real))
    if not spectral_abscissa < 0.0:
        raise InfeasibleDesignError(
            equation, f"A is not Hurwitz (max Re λ = {spectral_abscissa:.3g})"
        )
    p = scipy.linalg.solve_continuous_lyapunov(a.T, -q)
    p = _symmetric_positive_definite(equation, "P", p)
    _check_residual(equation, a.T @ p + p @ a + q, float(np.max(np.abs(q))) + 1.0)
    return p


def minimal_lambda4(a: np.ndarray, q4: np.ndarray) -> np.ndarray:
    """Λ4 of (76): Λ4⁻¹ = A⁻ᵀ Q4 A⁻¹, i.e. Λ4 = A Q4⁻¹ Aᵀ.

    This is the smallest Λ4⁻¹ (largest Λ4) for which (70) still has a solution: it puts the
    design on the boundary of the frequency condition (13).

    Raises
    ------
    InfeasibleDesignError
        When A is singular or Q4 is not symmetric positive definite.
    """
    equation = "Λ4 (76)"
    a = _square("A", a)
    q4 = _symmetric_positive_definite(equation, "Q4", _square("Q4", q4, a.shape[0]))
    if np.linalg.cond(a) > 1e12:
        raise InfeasibleDesignError(equation, "A is singular")
    lambda4 = a @ np.linalg.solve(q4, a.T)
    return 0.5 * (lambda4 + lambda4.T)


def solve_local_optimal_riccati(
    a: np.ndarray, q4: np.ndarray, lambda4: np.ndarray | None = None
) -> np.ndarray:
    """Solve the local-optimal Riccati equation (70): AᵀP4 + P4A + P4Λ4P4 + Q4 = 0.

    Parameters
    ----------
    a : np.ndarray
        Hurwitz A, shape (n, n).
    q4 : np.ndarray
        Q4 = Q4ᵀ > 0.
    lambda4 : np.ndarray, optional
        Λ4 = Λ4ᵀ > 0. Default: the minimal Λ4⁻¹ of (76).

    Returns
    -------
    np.ndarray
        P4 = P4ᵀ > 0. With the default Λ4 of (76) the design sits on the boundary of (13):
        writing X = P4 A, (70) becomes (X + Q4) Q4⁻¹ (X + Q4)ᵀ = 0, so the unique solution is
        P4 = −Q4 A⁻¹ (for A = diag(−1.5, −1), Q4 = I/2: P4 = diag(1/3, 1/2)). For a given Λ4 the
        stabilising solution from the Hamiltonian is returned (as for (14)).

    Raises
    ------
    InfeasibleDesignError
        When no symmetric positive-definite solution exists; e.g. the paper's (91) with
        A = diag(−1.5, −1), Q4 = I/2, Λ4 = 4.5 I (channel 2: 4.5p² − 2p + 0.5 = 0 has no
        real root).
    """
    equation = "Riccati (70)"
    a = _square("A", a)
    q4 = _square("Q4", q4, a.shape[0])
    if lambda4 is None:
        minimal_lambda4(a, q4)  # validates A and Q4
        p4 = -q4 @ np.linalg.inv(a)
        return _symmetric_positive_definite(equation, "P4 = -Q4 A^-1 (boundary of (13))", p4)
    return _solve_plus_riccati(equation, a, _square("Λ4", lambda4, a.shape[0]), q4)


def frequency_condition(a: np.ndarray, r: np.ndarray, q: np.ndarray) -> bool:
    """Check the local frequency condition (13).

    .. math::  AᵀR⁻¹A − Q ≥ ¼ [AᵀR⁻¹ − R⁻¹A] R [AᵀR⁻¹ − R⁻¹A]ᵀ

    Returns
    -------
    bool
        True when the left side minus the right side is positive semi-definite (to a relative
        tolerance of 1e-12). For diagonal A, R, Q it reads aᵢ² ≥ rᵢqᵢ per channel.

    Raises
    ------
    InfeasibleDesignError
        When R is not symmetric positive definite.
    """
    a = _square("A", a)
    n = a.shape[0]
    r = _symmetric_positive_definite("Frequency condition (13)", "R", _square("R", r, n))
    q = _square("Q", q, n)
    r_inv = np.linalg.inv(r)
    skew = a.T @ r_inv - r_inv @ a
    margin = a.T @ r_inv @ a - q - 0.25 * skew @ r @ skew.T
    margin = 0.5 * (margin + margin.T)
    scale = max(1.0, float(np.max(np.abs(a.T @ r_inv @ a))), float(np.max(np.abs(q))))
    return bool(np.linalg.eigvalsh(margin)[0] >= -1e-12 * scale)
