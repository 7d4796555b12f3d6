"""Tests of the compensators (43), (46)–(47), (59)–(64), (66)–(78), from their equations."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from fmu_controller.compensators import (
    approximate_compensation,
    delayed_sample,
    exact_compensation,
    finite_difference,
    local_optimal_constrained,
    local_optimal_design,
    local_optimal_riccati_residual,
    local_optimal_unconstrained,
    minimal_sliding_gain,
    sliding_gain_sufficient,
    sliding_lyapunov_matrix,
    sliding_mode_compensation,
)
from fmu_controller.errors import InfeasibleDesignError

RNG = np.random.default_rng(867178)
A_PAPER = np.diag([-1.5, -1.0])


# ----------------------------------------------------------------------------- (A), (B)


def test_exact_compensation_is_minus_the_unmodelled_dynamics_42():
    """Plant ẋ = Ax + W1σ + W2φu + d and model dx̂/dt = Ax̂ + W1σ + W2φu: U2 = −d."""
    a = np.array([[-1.5, 0.3], [0.2, -1.0]])
    x, x_hat = RNG.normal(size=2), RNG.normal(size=2)
    common = RNG.normal(size=2)  # W1σ + W2φγ(u), shared by plant and model
    d = RNG.normal(size=2)
    dx = a @ x + common + d
    dx_hat = a @ x_hat + common
    assert np.allclose(exact_compensation(a, x, x_hat, dx, dx_hat), -d, atol=1e-14)


def test_finite_difference_46_is_exact_for_lines_and_first_order_for_parabolas():
    t, tau = 2.0, 1e-3
    line = lambda s: np.array([3.0 * s + 1.0, -s])  # noqa: E731
    assert np.allclose(finite_difference(line(t), line(t - tau), tau), [3.0, -1.0], atol=1e-9)
    par = lambda s: np.array([s * s, 0.0])  # noqa: E731
    # (x(t) − x(t−τ))/τ = ẋ(t) − τ/2·ẍ: the difference error δ of (46)
    assert finite_difference(par(t), par(t - tau), tau)[0] == pytest.approx(2 * t - tau, abs=1e-9)


def test_approximate_compensation_47_is_43_with_the_difference_quotient():
    a = A_PAPER
    x, x_past, x_hat, dx_hat = (RNG.normal(size=2) for _ in range(4))
    tau = 0.01
    expected = exact_compensation(a, x, x_hat, (x - x_past) / tau, dx_hat)
    assert np.allclose(approximate_compensation(a, x, x_hat, x_past, tau, dx_hat), expected)


def test_delayed_sample_interpolates_linearly_and_falls_back_to_the_oldest_sample():
    times = [0.0, 0.1, 0.2]
    samples = [np.array([0.0, 1.0]), np.array([1.0, 1.0]), np.array([4.0, 1.0])]
    x, t = delayed_sample(times, samples, 0.125)
    assert t == 0.125
    assert np.allclose(x, [1.75, 1.0])
    x, t = delayed_sample(times, samples, -1.0)  # history too short (start-up)
    assert t == 0.0
    assert np.array_equal(x, samples[0])
    x, t = delayed_sample(times, samples, 0.2)
    assert t == 0.2
    assert np.array_equal(x, samples[2])


# ----------------------------------------------------------------------------- (C)


def test_p3_solves_the_lyapunov_equation_59():
    a = np.array([[-1.5, 0.7], [-0.2, -1.0]])
    p3 = sliding_lyapunov_matrix(a)
    assert np.allclose(a.T @ p3 + p3 @ a, -np.eye(2), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(p3) > 0)
    # diagonal A: P3 = diag(1/(2a_i))
    assert np.allclose(sliding_lyapunov_matrix(A_PAPER), np.diag([1 / 3, 1 / 2]))


def test_gain_rule_64():
    p3 = np.diag([1 / 3, 1 / 2])
    assert minimal_sliding_gain(p3, 2.0) == pytest.approx(1.0)
    assert sliding_gain_sufficient(1.01, p3, 2.0)
    assert not sliding_gain_sufficient(1.0, p3, 2.0)


def test_sliding_mode_61_uses_sgn_of_62_with_sgn_zero_equal_zero():
    gain = 2.0 * np.eye(2)
    u2 = sliding_mode_compensation(np.array([0.3, 0.0]), gain, 0.0)
    assert np.array_equal(u2, [-2.0, 0.0])
    u2 = sliding_mode_compensation(np.array([-1e-12, 5.0]), gain, 0.0)
    assert np.array_equal(u2, [2.0, -2.0])


def test_boundary_layer_is_continuous_linear_inside_and_sgn_outside():
    gain = np.array([[3.0, 1.0], [0.0, 2.0]])
    eps = 0.1
    grid = np.linspace(-0.5, 0.5, 10001)
    outs = np.array([sliding_mode_compensation(np.array([s, -s]), gain, eps) for s in grid])
    assert np.max(np.abs(np.diff(outs, axis=0))) <= (4.0 / eps) * (grid[1] - grid[0]) * 1.0001
    inside = np.array([0.05, -0.02])
    assert np.allclose(sliding_mode_compensation(inside, gain, eps), -gain @ (inside / eps))
    outside = np.array([0.2, -0.7])
    assert np.allclose(
        sliding_mode_compensation(outside, gain, eps), sliding_mode_compensation(outside, gain, 0)
    )


# ----------------------------------------------------------------------------- (D)


def test_minimal_lambda4_design_solves_70_with_p4_equal_q4_over_a():
    """Per channel (70) with Λ4 = a²/q of (76) has the double root p = q/a."""
    design = local_optimal_design(A_PAPER, 0.5 * np.eye(2), np.eye(2) / 20)
    assert np.allclose(design.lambda4, np.diag([4.5, 2.0]))
    assert np.allclose(design.p4, np.diag([1 / 3, 1 / 2]))
    assert (
        local_optimal_riccati_residual(A_PAPER, 0.5 * np.eye(2), design.lambda4, design.p4) < 1e-12
    )
    assert np.allclose(design.gain, np.diag([20 / 3, 10.0]))  # K = R4⁻¹P4, not −2R4⁻¹P4 of (78)


def test_given_lambda4_inside_the_frequency_condition_solves_70():
    a = np.array([[-2.0, 0.5], [0.0, -1.5]])
    q4 = np.array([[1.0, 0.2], [0.2, 0.5]])
    lam = 0.2 * np.eye(2)
    design = local_optimal_design(a, q4, np.eye(2), lam)
    assert local_optimal_riccati_residual(a, q4, lam, design.p4) < 1e-10
    assert np.all(np.linalg.eigvalsh(design.p4) > 0)


def test_paper_91_lambda4_is_an_infeasible_design():
    """Λ = 4.5 with a = 1, Q = 1/2: 4.5p² − 2p + 0.5 = 0 has no real root."""
    with pytest.raises(InfeasibleDesignError, match="70"):
        local_optimal_design(A_PAPER, 0.5 * np.eye(2), np.eye(2) / 20, 4.5 * np.eye(2))


def test_minimal_lambda4_with_a_non_normal_a_is_reported_infeasible():
    """With (76), P4 = −Q4A⁻¹ is the only solution; for this A it is not symmetric."""
    a = np.array([[-1.0, 3.0], [0.0, -2.0]])
    with pytest.raises(InfeasibleDesignError):
        local_optimal_design(a, np.eye(2), np.eye(2))


def psi(u, delta, p, r4):
    """Ψ of (72)."""
    return 2.0 * delta @ p @ u + u @ r4 @ u


def test_lq_gain_is_the_minimiser_of_psi_72():
    design = local_optimal_design(A_PAPER, 0.5 * np.eye(2), np.array([[0.1, 0.02], [0.02, 0.05]]))
    r4 = np.array([[0.1, 0.02], [0.02, 0.05]])
    delta = np.array([0.4, -1.1])
    u_star = local_optimal_unconstrained(delta, design.gain)
    best = psi(u_star, delta, design.p4, r4)
    for _ in range(200):
        assert psi(u_star + RNG.normal(scale=0.3, size=2), delta, design.p4, r4) >= best
    # the paper's factor 2 of (78) is not the minimiser
    assert psi(2.0 * u_star, delta, design.p4, r4) > best


def brute_force_qp(p, r4, delta, u1, a0, b0):
    """Minimise Ψ over A0(U1 + U) ≤ B0 by enumerating active sets (independent of daqp)."""
    h, f = 2.0 * r4, 2.0 * p @ delta
    rhs = b0 - a0 @ u1
    best, best_u = math.inf, None
    m = a0.shape[0]
    for k in range(min(m, 2) + 1):
        for active in itertools.combinations(range(m), k):
            ae = a0[list(active)]
            kkt = np.block([[h, ae.T], [ae, np.zeros((k, k))]])
            try:
                sol = np.linalg.solve(kkt, np.concatenate([-f, rhs[list(active)]]))
            except np.linalg.LinAlgError:
                continue
            u = sol[:2]
            if np.all(a0 @ u <= rhs + 1e-9):
                val = 0.5 * u @ h @ u + f @ u
                if val < best - 1e-12:
                    best, best_u = val, u
    return best_u


def test_qp_77_satisfies_the_constraints_and_is_optimal():
    p = np.diag([1 / 3, 1 / 2])
    r4 = np.eye(2) / 20
    a0 = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [1.0, 1.0]])
    active_seen = 0
    for _ in range(100):
        delta = RNG.normal(scale=2.0, size=2)
        u1 = RNG.normal(size=2)
        b0 = np.array([2.0, 2.0, 1.5, 1.5, 2.5])
        qp = local_optimal_constrained(delta, p, r4, u1, a0, b0)
        assert qp.exitflag == 1
        assert np.all(a0 @ (u1 + qp.u2) <= b0 + 1e-6)
        assert np.allclose(qp.u2, brute_force_qp(p, r4, delta, u1, a0, b0), atol=1e-6)
        unconstrained = local_optimal_unconstrained(delta, np.linalg.solve(r4, p))
        if np.all(a0 @ (u1 + unconstrained) < b0):
            assert np.allclose(qp.u2, unconstrained, atol=1e-9)
        else:
            active_seen += 1
    assert active_seen > 10  # the test exercised active constraints


def test_qp_77_without_constraints_is_the_unconstrained_law():
    p = np.diag([1 / 3, 1 / 2])
    r4 = np.eye(2) / 20
    delta = np.array([0.3, -0.2])
    qp = local_optimal_constrained(delta, p, r4, np.zeros(2), np.zeros((0, 2)), np.zeros(0))
    assert np.allclose(qp.u2, -np.linalg.solve(r4, p @ delta))


def test_infeasible_qp_is_reported_and_falls_back_to_the_unconstrained_law():
    p = np.eye(2)
    r4 = np.eye(2)
    a0 = np.array([[1.0, 0.0], [-1.0, 0.0]])
    b0 = np.array([-1.0, -1.0])  # U ≤ −1 and U ≥ 1
    delta = np.array([0.5, 0.5])
    qp = local_optimal_constrained(delta, p, r4, np.zeros(2), a0, b0)
    assert qp.exitflag < 0
    assert np.allclose(qp.u2, -delta)
