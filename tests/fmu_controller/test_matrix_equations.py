"""Riccati (14), (70), Lyapunov (59), Λ4 (76) and the frequency condition (13), from theory."""

from __future__ import annotations

import numpy as np
import pytest

from fmu_controller.errors import InfeasibleDesignError
from fmu_controller.matrix_equations import (
    frequency_condition,
    minimal_lambda4,
    solve_identifier_riccati,
    solve_local_optimal_riccati,
    solve_lyapunov,
)

RESIDUAL = 1e-10


def random_spd(rng: np.random.Generator, n: int, scale: float = 1.0) -> np.ndarray:
    m = rng.normal(size=(n, n))
    return scale * (m @ m.T + 0.1 * np.eye(n))


def random_hurwitz(rng: np.random.Generator, n: int) -> np.ndarray:
    a = rng.normal(size=(n, n))
    return a - (np.max(np.linalg.eigvals(a).real) + rng.uniform(0.1, 2.0)) * np.eye(n)


def designs_with_known_solution(count: int) -> list[tuple[np.ndarray, ...]]:
    """(A, R, Q, P_known): P_known > 0 solves (14) by construction, Q = −(AᵀP + PA + PRP) > 0."""
    rng = np.random.default_rng(14)
    designs = []
    while len(designs) < count:
        n = int(rng.integers(1, 6))
        a = random_hurwitz(rng, n) - 3.0 * np.eye(n)
        r = random_spd(rng, n, 0.2)
        p = random_spd(rng, n, 0.2)
        q = -(a.T @ p + p @ a + p @ r @ p)
        q = 0.5 * (q + q.T)
        if np.linalg.eigvalsh(q)[0] > 1e-3:
            designs.append((a, r, q, p))
    return designs


def assert_symmetric_positive_definite(p: np.ndarray) -> None:
    np.testing.assert_array_equal(p, p.T)
    assert np.linalg.eigvalsh(p)[0] > 0.0


@pytest.mark.parametrize(("a", "r", "q", "p_known"), designs_with_known_solution(40))
def test_identifier_riccati_residual_on_random_designs(a, r, q, p_known) -> None:
    p = solve_identifier_riccati(a, r, q)
    residual = a.T @ p + p @ a + p @ r @ p + q
    assert np.max(np.abs(residual)) <= RESIDUAL * max(1.0, np.max(np.abs(q)))
    assert_symmetric_positive_definite(p)
    # stabilising solution: A + RP Hurwitz, and it is the smallest solution (P_known − P ≥ 0)
    assert np.max(np.linalg.eigvals(a + r @ p).real) < 0.0
    assert np.linalg.eigvalsh(p_known - p)[0] >= -1e-9


@pytest.mark.parametrize(("a", "r", "q"), [(-1.5, 0.5, 1.0), (-1.0, 2.0, 0.4), (-3.0, 1.0, 8.9)])
def test_scalar_riccati_is_the_smaller_root(a: float, r: float, q: float) -> None:
    # r p² + 2 a p + q = 0: roots (−a ± √(a² − rq)) / r; the stabilising one has the minus sign
    p = solve_identifier_riccati([[a]], [[r]], [[q]])
    assert p[0, 0] == pytest.approx((-a - np.sqrt(a * a - r * q)) / r, rel=1e-12)


@pytest.mark.parametrize(("a", "r", "q"), [(-1.0, 2.0, 1.0), (-1.5, 1.0, 2.26), (-1.0, 1.0, 1.0)])
def test_scalar_riccati_without_real_root_is_infeasible(a: float, r: float, q: float) -> None:
    # a² ≤ rq: no stabilising root (a² = rq is the double root on the imaginary axis boundary)
    assert frequency_condition([[a]], [[r]], [[q]]) == (a * a >= r * q)
    with pytest.raises(InfeasibleDesignError, match=r"Riccati \(14\).*\(13\)"):
        solve_identifier_riccati([[a]], [[r]], [[q]])


def test_infeasible_two_channel_design_reported() -> None:
    # channel 2: a² = 1 < r q = 2 × 1
    a, r, q = np.diag([-1.5, -1.0]), np.diag([0.5, 2.0]), np.eye(2)
    assert not frequency_condition(a, r, q)
    with pytest.raises(InfeasibleDesignError) as info:
        solve_identifier_riccati(a, r, q)
    assert info.value.equation == "Riccati (14)"


def test_non_positive_definite_r_or_q_is_reported() -> None:
    a = -np.eye(2)
    with pytest.raises(InfeasibleDesignError, match="R is not positive definite"):
        solve_identifier_riccati(a, np.diag([1.0, -1.0]), np.eye(2))
    with pytest.raises(InfeasibleDesignError, match="Q is not symmetric"):
        solve_identifier_riccati(a, np.eye(2), np.array([[1.0, 0.2], [0.0, 1.0]]))


def test_frequency_condition_implies_a_riccati_solution() -> None:
    # (13) is the sufficient condition of (A2): whenever it holds, (14) must be solvable
    rng = np.random.default_rng(13)
    satisfied = 0
    for _ in range(400):
        n = int(rng.integers(1, 5))
        a, r, q = random_hurwitz(rng, n), random_spd(rng, n, 0.3), random_spd(rng, n, 0.3)
        if frequency_condition(a, r, q):
            satisfied += 1
            p = solve_identifier_riccati(a, r, q)
            assert np.max(np.abs(a.T @ p + p @ a + p @ r @ p + q)) <= RESIDUAL * 10
    assert satisfied > 50


def test_frequency_condition_diagonal_reads_per_channel() -> None:
    a = np.diag([-1.5, -1.0])
    assert frequency_condition(a, np.eye(2), np.diag([2.25, 1.0]))  # a² = rq: boundary holds
    assert not frequency_condition(a, np.eye(2), np.diag([2.25, 1.01]))


@pytest.mark.parametrize("seed", range(20))
def test_lyapunov_residual_on_random_designs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 7))
    a, q = random_hurwitz(rng, n), random_spd(rng, n)
    p = solve_lyapunov(a, q)
    assert np.max(np.abs(a.T @ p + p @ a + q)) <= RESIDUAL * max(1.0, np.max(np.abs(q)))
    assert_symmetric_positive_definite(p)


def test_lyapunov_of_paper_a_with_identity() -> None:
    # (59) with A = diag(−1.5, −1), Q = I: P3 = diag(1/3, 1/2)
    p = solve_lyapunov(np.diag([-1.5, -1.0]), np.eye(2))
    np.testing.assert_allclose(p, np.diag([1 / 3, 1 / 2]), rtol=1e-14)


def test_lyapunov_with_unstable_a_is_reported() -> None:
    with pytest.raises(InfeasibleDesignError, match="Hurwitz"):
        solve_lyapunov(np.diag([-1.0, 0.1]), np.eye(2))


def test_minimal_lambda4_inverse_is_a_inv_t_q4_a_inv() -> None:
    rng = np.random.default_rng(76)
    a, q4 = random_hurwitz(rng, 3), random_spd(rng, 3)
    a_inv = np.linalg.inv(a)
    np.testing.assert_allclose(
        np.linalg.inv(minimal_lambda4(a, q4)), a_inv.T @ q4 @ a_inv, rtol=1e-10, atol=1e-12
    )


def test_local_optimal_riccati_with_minimal_lambda4_paper_values() -> None:
    # A = diag(−1.5, −1), Q4 = 1/2: Λ4 = diag(4.5, 2) and P4 = −Q4 A⁻¹ = diag(1/3, 1/2)
    a, q4 = np.diag([-1.5, -1.0]), 0.5 * np.eye(2)
    lambda4 = minimal_lambda4(a, q4)
    np.testing.assert_allclose(lambda4, np.diag([4.5, 2.0]), rtol=1e-14)
    p4 = solve_local_optimal_riccati(a, q4)
    np.testing.assert_allclose(p4, np.diag([1 / 3, 1 / 2]), rtol=1e-14)
    residual = a.T @ p4 + p4 @ a + p4 @ lambda4 @ p4 + q4
    assert np.max(np.abs(residual)) <= RESIDUAL


def test_paper_equation_91_is_infeasible() -> None:
    # (91): Λ = 4.5 for both channels; channel 2: 4.5 p² − 2 p + 0.5 = 0 has no real root
    with pytest.raises(InfeasibleDesignError) as info:
        solve_local_optimal_riccati(np.diag([-1.5, -1.0]), 0.5 * np.eye(2), 4.5 * np.eye(2))
    assert info.value.equation == "Riccati (70)"


@pytest.mark.parametrize(("a", "lambda4", "q4", "p_known"), designs_with_known_solution(10))
def test_local_optimal_riccati_residual_with_given_lambda4(a, lambda4, q4, p_known) -> None:
    p4 = solve_local_optimal_riccati(a, q4, lambda4)
    residual = a.T @ p4 + p4 @ a + p4 @ lambda4 @ p4 + q4
    assert np.max(np.abs(residual)) <= RESIDUAL * max(1.0, np.max(np.abs(q4)))
    assert_symmetric_positive_definite(p4)
    assert np.linalg.eigvalsh(p_known - p4)[0] >= -1e-9


def test_minimal_lambda4_with_non_commuting_design_is_reported() -> None:
    # −Q4 A⁻¹ is the only solution with the minimal Λ4; it is not symmetric here
    a = np.array([[-1.0, 2.0], [0.0, -3.0]])
    with pytest.raises(InfeasibleDesignError, match="symmetric"):
        solve_local_optimal_riccati(a, np.eye(2))


def test_frequency_condition_needs_positive_definite_r() -> None:
    with pytest.raises(InfeasibleDesignError, match="R is not positive definite"):
        frequency_condition(-np.eye(2), np.diag([1.0, 0.0]), np.eye(2))
