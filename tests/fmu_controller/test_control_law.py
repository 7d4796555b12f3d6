"""Tests of the control law (39)–(40), the robust inverse of W2φ, the outer loop and PD (87)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmu_controller.activations import ActivationParameters, phi, sigma
from fmu_controller.control_law import (
    InverseMethod,
    apply_input_limits,
    feedback_linearization,
    outer_loop_reference,
    pd_control,
    robust_inverse,
    singular_value_gain,
)
from fmu_controller.native_core import robust_inverse as native_robust_inverse

RNG = np.random.default_rng(20121214)


def rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def family(s: float) -> np.ndarray:
    """A 2×2 matrix with singular values 1 and |s|; exactly singular at s = 0."""
    return rotation(0.7) @ np.diag([1.0, s]) @ rotation(-1.9)


@pytest.mark.parametrize("method", [InverseMethod.CUTOFF, InverseMethod.DAMPED])
def test_robust_inverse_is_finite_and_continuous_through_a_singular_matrix(method):
    eps = 1e-2
    ds = 1e-5
    grid = np.arange(-2000, 2001) * ds  # passes through s = 0 exactly
    inverses = np.array([robust_inverse(family(s), eps, method)[0] for s in grid])
    assert np.all(np.isfinite(inverses))
    jumps = np.max(np.abs(np.diff(inverses, axis=0)))
    # |g'(s)| ≤ 1/ε² for both gains, and the rotations have unit norm.
    assert jumps <= 1.01 * ds / eps**2
    # at the singular matrix the inverse only acts on the range: gain 0 on the null direction
    inv0, cond0 = robust_inverse(family(0.0), eps, method)
    assert cond0 > 1e15  # singular up to rounding
    null_dir = rotation(-1.9).T @ np.array([0.0, 1.0])  # Vᵀ row of the zero singular value
    assert np.allclose(null_dir @ inv0, 0.0, atol=1e-12)


def test_pseudo_inverse_of_the_paper_jumps_at_its_cut_off():
    a = robust_inverse(family(1.01e-3), 1e-3, InverseMethod.PSEUDO)[0]
    b = robust_inverse(family(0.99e-3), 1e-3, InverseMethod.PSEUDO)[0]
    assert np.linalg.norm(a - b, 2) > 900.0  # 1/s dropped at once: why it is not the default


def test_cutoff_inverse_is_the_exact_inverse_of_a_well_conditioned_matrix():
    for _ in range(50):
        m = RNG.normal(size=(3, 3)) + 3.0 * np.eye(3)
        if np.linalg.svd(m, compute_uv=False)[-1] < 1e-2:
            continue
        inv, cond = robust_inverse(m, 1e-3, InverseMethod.CUTOFF)
        assert np.allclose(inv @ m, np.eye(3), atol=1e-12)
        assert cond == pytest.approx(np.linalg.cond(m), rel=1e-12)


def test_damped_inverse_is_damped_least_squares():
    m = RNG.normal(size=(2, 2))
    lam = 0.3
    inv, _ = robust_inverse(m, lam, InverseMethod.DAMPED)
    assert np.allclose(inv, m.T @ np.linalg.inv(m @ m.T + lam**2 * np.eye(2)), atol=1e-13)


def test_gain_is_bounded_by_one_over_threshold():
    s = np.linspace(0.0, 1.0, 10001)
    assert np.max(singular_value_gain(s, 0.01, InverseMethod.CUTOFF)) == pytest.approx(100.0)
    assert np.max(singular_value_gain(s, 0.01, InverseMethod.DAMPED)) <= 50.0 + 1e-9


def test_zero_matrix_gives_zero_inverse_and_infinite_condition():
    for method in InverseMethod:
        inv, cond = robust_inverse(np.zeros((2, 2)), 1e-3, method)
        assert np.all(inv == 0.0)
        assert cond == math.inf
        native, cond2 = native_robust_inverse(np.zeros((2, 2)), 1e-3, method)
        assert np.all(native == 0.0)
        assert cond2 == math.inf


@pytest.mark.parametrize("method", list(InverseMethod))
@pytest.mark.parametrize("n", [2, 3, 6])
def test_native_inverse_equals_the_svd_inverse(method, n):
    """The native core's one-sided Jacobi inverse equals NumPy's SVD one, also through the
    threshold and for rank-deficient matrices (n = 2: the family crossing singularity)."""
    cases = [RNG.normal(size=(n, n)) for _ in range(100)]
    cases += [np.outer(RNG.normal(size=n), RNG.normal(size=n)) for _ in range(10)]  # rank one
    cases += [RNG.normal(size=(n, n)) @ np.diag([*[1.0] * (n - 1), s]) for s in (1e-4, 2e-3)]
    if n == 2:
        cases += [family(s) for s in (0.0, 1e-4, 5e-4, 2e-3, -1e-3)]
    for m in cases:
        ref, cond = robust_inverse(m, 1e-3, method)
        native, cond2 = native_robust_inverse(m, 1e-3, method)
        # 1/ε bounds the gain of cutoff and damped, and below ε the gain's slope is 1/ε²: two
        # SVDs, each exact to rounding (n·eps·|M|), may differ by that much times 1/ε²
        eps = np.finfo(float).eps
        atol = 1e-12 / 1e-3 + 10 * n * eps * float(np.max(np.abs(m))) / 1e-3**2
        assert np.allclose(native, ref, rtol=0, atol=max(atol, 1e-12 * np.max(np.abs(ref))))
        if math.isfinite(cond) and cond < 1e8:
            assert cond2 == pytest.approx(cond, rel=1e-9)


finite = st.floats(allow_nan=False, allow_infinity=False) | st.floats(min_value=-1e3, max_value=1e3)


@settings(max_examples=300, deadline=None)
@given(st.tuples(finite, finite, finite, finite))
def test_robust_inverse_never_returns_non_finite_values(entries):
    m = np.reshape(entries, (2, 2))
    for method in (InverseMethod.CUTOFF, InverseMethod.DAMPED):
        inv, cond = robust_inverse(m, 1e-3, method)
        assert np.all(np.isfinite(inv))
        assert not math.isnan(cond)
        native, cond2 = native_robust_inverse(m, 1e-3, method)
        assert np.all(np.isfinite(native))
        assert not math.isnan(cond2)


def test_feedback_linearization_imposes_the_error_equation_41():
    """With γ(u) = U1 + [W2φ]⁻¹U2, the model (34) gives dx/dt − ϕ = AΔ* + U2 exactly."""
    p = ActivationParameters.paper(2)
    a = np.array([[-1.5, 0.2], [0.1, -1.0]])
    w1 = RNG.normal(size=(2, 2))
    w2 = np.array([[3.0, -1.0], [0.5, 2.0]])
    x = np.array([0.3, -0.7])
    x_ref = np.array([1.0, 0.5])
    phi_ref = np.array([0.2, -0.1])
    u2 = np.array([0.4, -1.3])
    lin = feedback_linearization(a, w1, w2, sigma(x, p), phi(x, p), x_ref, phi_ref, 1e-3)
    gamma = lin.u1 + lin.w2phi_inverse @ u2
    dx = a @ x + w1 @ sigma(x, p) + w2 @ (phi(x, p) * gamma)
    assert np.allclose(dx - phi_ref, a @ (x - x_ref) + u2, atol=1e-12)
    assert lin.condition == pytest.approx(np.linalg.cond(w2 @ np.diag(phi(x, p))))


def test_input_limits_clip_to_the_smaller_of_saturation_and_actuator_limit():
    gamma = np.array([-80.0, 3.0])
    assert np.array_equal(apply_input_limits(gamma, math.inf, math.inf), gamma)
    assert np.array_equal(apply_input_limits(gamma, 60.0, 50.0), [-50.0, 3.0])
    assert np.array_equal(apply_input_limits(gamma, 2.0, 50.0), [-2.0, 2.0])


def test_pd_is_equation_87():
    e = np.array([0.5, -1.0])
    de = np.array([2.0, 0.1])
    tau = pd_control(e, de, 10.0 * np.eye(2), 5.0 * np.eye(2))
    assert np.allclose(tau, [-10 * 0.5 - 5 * 2.0, 10.0 - 0.5])


def test_outer_loop_gives_v_star_and_its_time_derivative():
    """Along q(t) = θ, x = θ̇: ϕ is d v*/dt, and Δ* = ė + Λe."""
    lam = np.array([[2.0, 0.3], [0.0, 1.5]])

    def signals(t: float):
        q = np.array([math.sin(t), math.cos(2 * t)])
        x = np.array([math.cos(t), -2 * math.sin(2 * t)])
        q_ref = np.array([0.5 * t, t * t])
        x_ref = np.array([0.5, 2 * t])
        dx_ref = np.array([0.0, 2.0])
        return q, q_ref, x, x_ref, dx_ref

    t, h = 0.8, 1e-5
    v_plus, _ = outer_loop_reference(*signals(t + h), lam)
    v_minus, _ = outer_loop_reference(*signals(t - h), lam)
    q, q_ref, x, x_ref, dx_ref = signals(t)
    v_star, phi_ref = outer_loop_reference(q, q_ref, x, x_ref, dx_ref, lam)
    assert np.allclose(phi_ref, (v_plus - v_minus) / (2 * h), atol=1e-8)
    assert np.allclose(x - v_star, (x - x_ref) + lam @ (q - q_ref), atol=1e-14)
