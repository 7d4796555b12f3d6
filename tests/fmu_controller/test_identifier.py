"""The identifier (2)/(84), learning law (15), dead zone (17) and projection (16)."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from fmu_controller.activations import ActivationParameters, phi, sigma
from fmu_controller.errors import NumericalDivergenceError
from fmu_controller.identifier import (
    IdentifierState,
    advance,
    dead_zone_active,
    identification_error,
    neural_model_rhs,
)
from fmu_controller.identifier_config import IdentifierConfig
from fmu_controller.matrix_equations import solve_identifier_riccati


def make_config(**changes: object) -> IdentifierConfig:
    """A two-channel configuration with r < σmin(W2⁰) (no singular-weight warning)."""
    base = IdentifierConfig(
        a_matrix=np.diag([-1.5, -1.0]),
        activation=ActivationParameters.paper(2),
        k1p=np.diag([5.0, 2.0]),
        k2p=np.diag([5.0, 2.0]),
        eta=0.1,
        q0=np.eye(2),
        r=1.0,
        w1_0=np.array([[0.51, 3.8], [-2.3, 1.51]]),
        w2_0=np.array([[3.0, 0.5], [-0.4, 2.0]]),
        input_bound=math.inf,
        series_parallel=True,
        substeps=1,
    )
    return dataclasses.replace(base, **changes)


def logistic(z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-z))


def test_rhs_is_equation_84_in_series_parallel_form() -> None:
    config = make_config(input_bound=2.0)
    state = IdentifierState(np.array([0.2, -0.7]), config.w1_0.copy(), config.w2_0.copy())
    x, u = np.array([1.1, -0.3]), np.array([5.0, -0.5])
    sig = 2.0 * logistic(2.0 * x) - 0.5
    phi_diag = np.diag(2.0 * logistic(2.0 * x) + 0.5)
    gamma = np.array([2.0, -0.5])
    expected = config.a_matrix @ state.x_hat + config.w1_0 @ sig + config.w2_0 @ phi_diag @ gamma
    np.testing.assert_allclose(neural_model_rhs(config, state, x, u), expected, rtol=1e-14)


def test_rhs_parallel_form_uses_the_neural_state() -> None:
    config = make_config(series_parallel=False)
    state = IdentifierState(np.array([0.2, -0.7]), config.w1_0.copy(), config.w2_0.copy())
    u = np.array([1.0, 2.0])
    a = neural_model_rhs(config, state, np.array([5.0, 5.0]), u)
    b = neural_model_rhs(config, state, np.array([-3.0, 0.0]), u)
    np.testing.assert_array_equal(a, b)  # x does not enter the parallel model (2)


def test_state_round_trip_through_json_is_exact() -> None:
    rng = np.random.default_rng(0)
    state = IdentifierState(rng.normal(size=3), rng.normal(size=(3, 3)), rng.normal(size=(3, 3)))
    restored = IdentifierState.from_dict(json.loads(json.dumps(state.to_dict())), 3)
    for name in ("x_hat", "w1", "w2"):
        np.testing.assert_array_equal(getattr(restored, name), getattr(state, name))


@pytest.mark.parametrize(
    "data",
    [
        None,
        [],
        {"x_hat": [0.0, 0.0], "w1": [[0.0] * 2] * 2},
        {"x_hat": [0.0, 0.0], "w1": [[0.0] * 2] * 2, "w2": [[0.0] * 2] * 2, "extra": 1},
        {"x_hat": [0.0], "w1": [[0.0] * 2] * 2, "w2": [[0.0] * 2] * 2},
        {"x_hat": [0.0, "1"], "w1": [[0.0] * 2] * 2, "w2": [[0.0] * 2] * 2},
        {"x_hat": [0.0, True], "w1": [[0.0] * 2] * 2, "w2": [[0.0] * 2] * 2},
        {"x_hat": [0.0, math.nan], "w1": [[0.0] * 2] * 2, "w2": [[0.0] * 2] * 2},
        {"x_hat": [0.0, 10**400], "w1": [[0.0] * 2] * 2, "w2": [[0.0] * 2] * 2},
        {"x_hat": [0.0, 0.0], "w1": [[0.0] * 2] * 2, "w2": [[0.0, math.inf], [0.0, 0.0]]},
        {"x_hat": [0.0, 0.0], "w1": [[0.0] * 3] * 2, "w2": [[0.0] * 2] * 2},
        {"x_hat": [0.0, 0.0], "w1": "[[0, 0], [0, 0]]", "w2": [[0.0] * 2] * 2},
        {"x_hat": [0.0, 0.0], "w1": [[0.0] * 2] * 2, "w2": [[None, 0.0], [0.0, 0.0]]},
    ],
)
def test_hostile_state_data_is_rejected(data: object) -> None:
    with pytest.raises(ValueError, match=r"identifier state|x_hat|w1|w2"):
        IdentifierState.from_dict(data, 2)


def test_copy_is_independent() -> None:
    config = make_config()
    state = IdentifierState.initial(config, np.array([1.0, 2.0]))
    copy = state.copy()
    copy.w1[0, 0] += 1.0
    copy.x_hat[0] += 1.0
    assert state.w1[0, 0] == config.w1_0[0, 0]
    assert state.x_hat[0] == 1.0


def test_initial_state() -> None:
    config = make_config()
    state = IdentifierState.initial(config, [0.5, -0.5])
    np.testing.assert_array_equal(state.x_hat, [0.5, -0.5])
    np.testing.assert_array_equal(state.w1, config.w1_0)
    np.testing.assert_array_equal(state.w2, config.w2_0)
    with pytest.raises(ValueError, match="x0"):
        IdentifierState.initial(config, [0.5, math.nan])


def test_identification_error_is_euclidean_norm() -> None:
    state = IdentifierState(np.array([3.0, 4.0]), np.zeros((2, 2)), np.eye(2))
    assert identification_error(state, np.zeros(2)) == 5.0


def test_dead_zone_boundary() -> None:
    config = make_config(eta=0.5, q0=np.diag([2.0, 1.0]))  # threshold 0.5
    assert dead_zone_active(config, np.array([0.5, 0.5]))  # ‖Δ‖² = 0.5 ≤ 0.5
    assert not dead_zone_active(config, np.array([0.5, 0.5 + 1e-9]))


@pytest.mark.parametrize("substeps", [1, 3])
def test_frozen_weights_follow_the_exact_linear_solution(substeps) -> None:
    # learning off and z = x held: dx̂/dt = A x̂ + c is linear with the exact solution
    # x̂(h) = e^{Ah} x̂ + A⁻¹(e^{Ah} − I) c; RK4's local error is O(h⁵)
    config = make_config(learning=False, substeps=substeps)
    x, u, dt = np.array([0.3, -0.8]), np.array([1.5, -2.0]), 0.05
    state = IdentifierState(np.array([1.0, -1.0]), config.w1_0.copy(), config.w2_0.copy())
    new, _ = advance(config, state, x, u, dt)
    c = neural_model_rhs(config, state, x, u) - config.a_matrix @ state.x_hat
    e = scipy.linalg.expm(config.a_matrix * dt)
    exact = e @ state.x_hat + np.linalg.solve(config.a_matrix, (e - np.eye(2)) @ c)
    np.testing.assert_allclose(new.x_hat, exact, atol=2e-9 / substeps**4)
    np.testing.assert_array_equal(new.w1, state.w1)
    np.testing.assert_array_equal(new.w2, state.w2)


def test_advance_does_not_modify_its_input() -> None:
    config = make_config()
    state = IdentifierState.initial(config, [1.0, 1.0])
    before = state.copy()
    advance(config, state, np.array([0.0, 0.0]), np.array([1.0, 1.0]), 0.1)
    for name in ("x_hat", "w1", "w2"):
        np.testing.assert_array_equal(getattr(state, name), getattr(before, name))


@pytest.mark.parametrize(
    ("x", "u", "dt", "dx"),
    [
        ([0.0, 0.0], [0.0, 0.0], 0.01, [math.nan, 0.0]),
        ([0.0, 0.0], [0.0, 0.0], 0.01, [0.0]),
        ([0.0, math.nan], [0.0, 0.0], 0.01, None),
        ([0.0, 0.0], [math.inf, 0.0], 0.01, None),
        ([0.0, 0.0], [0.0, 0.0], 0.0, None),
        ([0.0, 0.0], [0.0, 0.0], math.nan, None),
        ([0.0, 0.0, 0.0], [0.0, 0.0], 0.01, None),
    ],
)
def test_advance_rejects_bad_inputs(x, u, dt, dx) -> None:
    config = make_config()
    state = IdentifierState.initial(config, [0.0, 0.0])
    with pytest.raises(ValueError, match="must"):
        advance(config, state, np.array(x), np.array(u), dt, dx=dx)


def random_case(rng: np.random.Generator):
    config = make_config(
        a_matrix=np.array([[-1.5, rng.normal()], [rng.normal(), -2.0]]) - 2.0 * np.eye(2),
        k1p=np.diag(rng.uniform(0.1, 10.0, 2)),
        k2p=np.array([[3.0, 1.0], [0.5, 2.0]]) * rng.uniform(0.1, 3.0),
        activation=ActivationParameters(
            a=rng.uniform(0.5, 3, 2), b=rng.uniform(0.5, 3, 2), c=rng.uniform(0.1, 1, 2)
        ),
        eta=float(rng.choice([0.0, rng.uniform(0.0, 1.0)])),
        r=float(rng.uniform(0.05, 1.9)),
        input_bound=float(rng.choice([math.inf, rng.uniform(0.5, 5.0)])),
        substeps=int(rng.integers(1, 4)),
        learning=bool(rng.random() < 0.8),
    )
    state = IdentifierState(
        rng.normal(size=2), rng.normal(size=(2, 2)), config.w2_0 + 0.5 * rng.normal(size=(2, 2))
    )
    x, u, dt = 2.0 * rng.normal(size=2), 5.0 * rng.normal(size=2), float(rng.uniform(1e-3, 0.1))
    dx = None if rng.random() < 0.3 else 3.0 * rng.normal(size=2)
    return config, state, x, u, dt, dx


def test_native_core_identifier_equals_advance() -> None:
    """The native core in identify mode (u = u_excitation) advances x̂, W1, W2 as
    :func:`advance` does, over random configurations, states and inputs (both forms)."""
    from fmu_controller.controller_config import Compensator, ControllerConfig, Mode
    from fmu_controller.native_core import NativeCore

    rng = np.random.default_rng(2012)
    for _ in range(150):
        config, state, x, u, dt, dx = random_case(rng)
        config = dataclasses.replace(config, series_parallel=bool(rng.random() < 0.7))
        general, general_info = advance(config, state, x, u, dt, dx=dx)
        controller = ControllerConfig(
            config, Compensator.NONE, mode=Mode.IDENTIFY, identifier_uses_dx=dx is not None
        )
        core = NativeCore(controller)
        core.load_state_dict(
            {"identifier": state.to_dict(), "u_prev": [0.0, 0.0], "time": 0.0,
             "history_t": [], "history_x": []}
        )  # fmt: skip
        zeros = [0.0, 0.0]
        inputs = [*x, *(zeros if dx is None else dx), *zeros, *zeros, *u, *zeros, *zeros]
        out = core.step(inputs, dt)
        layout = core.layout
        got = core.state_dict()["identifier"]
        for name in ("x_hat", "w1", "w2"):
            b = getattr(general, name)
            np.testing.assert_allclose(
                got[name], b, rtol=0, atol=1e-13 * max(1.0, np.max(np.abs(b)))
            )
        assert bool(out[layout.dead_zone_active]) == general_info.dead_zone_active
        assert out[layout.identification_error] == pytest.approx(
            general_info.identification_error, rel=1e-14
        )


# --- theory: Remark 6, dead zone (17), projection (16), performance bound (19) -----------------


class SampledNetworkPlant:
    """The plant "is the network itself": ẋ = A x + W1* σ(x_k) + W2* φ(x_k) u_k + d_k.

    Activations, input and disturbance are held over each sample (the same zero-order hold the
    identifier assumes), so the exact solution over a step is x_{k+1} = e^{A dt} x_k +
    A⁻¹(e^{A dt} − I) c_k, computed independently of the identifier with scipy's expm.
    """

    def __init__(self, config: IdentifierConfig, w1: np.ndarray, w2: np.ndarray, dt: float):
        self.a, self.p, self.w1, self.w2 = config.a_matrix, config.activation, w1, w2
        self.transition = scipy.linalg.expm(self.a * dt)
        self.input_gain = np.linalg.solve(self.a, self.transition - np.eye(len(w1)))

    def derivative(self, x: np.ndarray, u: np.ndarray, d: np.ndarray) -> np.ndarray:
        forcing = self.w1 @ sigma(x, self.p) + self.w2 @ (phi(x, self.p) * u) + d
        return self.a @ x + forcing

    def step(self, x: np.ndarray, u: np.ndarray, d: np.ndarray) -> np.ndarray:
        forcing = self.derivative(x, u, d) - self.a @ x
        return self.transition @ x + self.input_gain @ forcing


def exciting_input(t: float) -> np.ndarray:
    """Persistently exciting input: both channels, incommensurate frequencies."""
    return np.array([7.0 * math.sin(t), 3.0 * math.cos(1.7 * t)])


W1_STAR = np.array([[0.5, 1.0], [-1.0, 0.8]])
W2_STAR = np.array([[2.5, 0.3], [-0.2, 1.8]])


def exact_matching_run(
    dt: float, t_end: float, *, measured_derivative: bool = True
) -> tuple[np.ndarray, IdentifierState]:
    """Identify the sampled network plant with W1*, W2* (η = 0, W2* inside the ball)."""
    config = make_config(eta=0.0, w1_0=np.zeros((2, 2)), w2_0=np.diag([3.0, 2.0]), r=1.95)
    assert np.linalg.norm(W2_STAR - config.w2_0) < config.r
    plant = SampledNetworkPlant(config, W1_STAR, W2_STAR, dt)
    x, no_disturbance = np.array([0.5, -0.5]), np.zeros(2)
    state = IdentifierState.initial(config, np.zeros(2))
    steps = round(t_end / dt)
    errors = np.empty(steps)
    for k in range(steps):
        u = exciting_input(k * dt)
        dx = plant.derivative(x, u, no_disturbance) if measured_derivative else None
        state, info = advance(config, state, x, u, dt, dx=dx)
        errors[k] = info.identification_error
        x = plant.step(x, u, no_disturbance)
    return errors, state


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))


def test_remark_6_exact_matching_identification_error_vanishes() -> None:
    # η = 0 (no dead zone), the plant is the network itself: by (32) Δ → 0, and with
    # persistent excitation the weights converge to W1*, W2*.
    dt = 0.01
    errors, state = exact_matching_run(dt, 300.0)
    first, last = errors[: round(50 / dt)], errors[-round(10 / dt) :]
    assert rms(last) < 1e-3
    assert rms(last) < 1e-2 * rms(first)
    assert np.linalg.norm(state.w1 - W1_STAR) < 1e-2
    assert np.linalg.norm(state.w2 - W2_STAR) < 1e-2


@pytest.mark.parametrize(("measured_derivative", "order"), [(True, 2), (False, 1)])
def test_remaining_error_is_the_hold_error_of_order_dt(measured_derivative, order) -> None:
    # what remains of Δ in the exact-matching case is the sampling error of the learning signal:
    # O(dt²) with the first-order hold x + τ·ẋ, O(dt) with the held x — halving dt divides it
    # by 2^order
    coarse, _ = exact_matching_run(0.01, 300.0, measured_derivative=measured_derivative)
    fine, _ = exact_matching_run(0.005, 300.0, measured_derivative=measured_derivative)
    ratio = rms(coarse[-1000:]) / rms(fine[-2000:])
    assert ratio == pytest.approx(2.0**order, rel=0.15)


def test_weights_do_not_move_inside_the_dead_zone() -> None:
    # (17): s = 0 while ‖Δ‖² ≤ η/λmin(Q0); Δ wanders in and out of the zone here
    config = make_config(eta=0.3, q0=np.diag([2.0, 0.5]))  # threshold 0.6
    rng = np.random.default_rng(17)
    state = IdentifierState.initial(config, np.zeros(2))
    inside = outside = 0
    for k in range(400):
        x = 0.6 * np.array([math.sin(0.05 * k), math.cos(0.03 * k)]) + 0.05 * rng.normal(size=2)
        u = 3.0 * rng.normal(size=2)
        delta = state.x_hat - x
        new, info = advance(config, state, x, u, 0.02)
        assert info.dead_zone_active == (delta @ delta <= 0.6)
        if info.dead_zone_active:
            inside += 1
            np.testing.assert_array_equal(new.w1, state.w1)
            np.testing.assert_array_equal(new.w2, state.w2)
        else:
            outside += 1
            assert not np.array_equal(new.w1, state.w1)
        state = new
    assert inside > 50
    assert outside > 50


finite_float = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False)
vector = st.tuples(finite_float, finite_float).map(np.array)


@settings(max_examples=60, deadline=None)
@given(
    steps=st.lists(st.tuples(vector, vector, vector), min_size=1, max_size=25),
    learning_rate=st.floats(min_value=1e-3, max_value=1e8),
    dt=st.floats(min_value=1e-4, max_value=2.0),
    r=st.floats(min_value=1e-3, max_value=1.99),
    substeps=st.integers(min_value=1, max_value=3),
)
def test_projection_keeps_w2_in_the_ball_after_every_step(
    steps, learning_rate, dt, r, substeps
) -> None:
    # (16): ‖W2 − W2⁰‖_F ≤ r after every discrete step, hence ‖W2‖_F ≥ ‖W2⁰‖_F − r > 0
    config = make_config(
        k1p=learning_rate * np.eye(2),
        k2p=learning_rate * np.array([[2.0, 0.5], [0.5, 1.0]]),
        eta=0.0,
        r=r,
        substeps=substeps,
    )
    state = IdentifierState.initial(config, np.zeros(2))
    for x, u, dx in steps:
        # a divergence is reported and the previous (valid) state is kept
        with contextlib.suppress(NumericalDivergenceError):
            state, _ = advance(config, state, x, u, dt, dx=dx)
        assert np.linalg.norm(state.w2 - config.w2_0) <= config.r
        assert np.linalg.norm(state.w2) >= np.linalg.norm(config.w2_0) - config.r > 0.0


def test_performance_bound_19_on_a_long_run() -> None:
    # Series-parallel form: σ̃ = σ(x) − σ(x̂) vanishes, so in (12) R = Λf and Q = Q0. With
    # K1P = k1·P, K2P = k2·P (K1, K2 scalar, so the Euclidean projection (16) does not
    # increase V) the proof of Theorem 2 gives, for every T > 0,
    #   (1/T) ∫₀ᵀ ‖Δ‖²_Q0 dt ≤ κ η + Δ₀ᵀ P Δ₀ / T.
    dt, t_end = 0.01, 400.0
    a = np.diag([-1.5, -2.0])
    q0 = np.diag([1.0, 2.0])  # κ = 2
    lambda_f = 0.5 * np.eye(2)
    p = solve_identifier_riccati(a, lambda_f, q0)
    w1_0, w2_0 = np.array([[0.5, 1.0], [-1.0, 0.8]]), np.diag([3.0, 2.0])
    # unmodelled dynamics f̃ = (W1* − W1⁰) σ + d with ‖f̃‖ ≤ ‖W1* − W1⁰‖₂ ‖σ‖_max + ‖d‖_max
    w1_star = w1_0 + np.array([[0.2, -0.1], [0.0, 0.15]])
    sigma_max = math.sqrt(2.0) * 1.5  # |σ_i| ≤ max(c, a − c) = 1.5
    d_amplitude = 0.3
    f_max = np.linalg.norm(w1_star - w1_0, 2) * sigma_max + d_amplitude * math.sqrt(2.0)
    eta = f_max**2 / np.linalg.eigvalsh(lambda_f)[0]  # (11): f̃ᵀ Λf⁻¹ f̃ ≤ η
    config = make_config(
        a_matrix=a, k1p=3.0 * p, k2p=3.0 * p, eta=eta, q0=q0, w1_0=w1_0, w2_0=w2_0, r=1.9
    )
    plant = SampledNetworkPlant(config, w1_star, w2_0, dt)
    x = np.array([1.0, -1.0])
    state = IdentifierState.initial(config, np.array([-1.0, 1.5]))
    delta_0 = state.x_hat - x
    kappa = 2.0
    steps = round(t_end / dt)
    integral = 0.0
    worst_ratio = 0.0
    for k in range(steps):
        t = k * dt
        u = exciting_input(t)
        d = d_amplitude * np.array([math.sin(3.0 * t), math.cos(2.3 * t)])
        delta = state.x_hat - x
        integral += (delta @ q0 @ delta) * dt
        state, _ = advance(config, state, x, u, dt, dx=plant.derivative(x, u, d))
        x = plant.step(x, u, d)
        horizon = (k + 1) * dt
        bound = kappa * eta + (delta_0 @ p @ delta_0) / horizon
        worst_ratio = max(worst_ratio, (integral / horizon) / bound)
    assert worst_ratio <= 1.0


# --- general n: the NumPy path against an independent integrator -------------------------------


def three_channel_config(**changes: object) -> IdentifierConfig:
    rng = np.random.default_rng(3)
    w2_0 = np.diag([3.0, 2.5, 2.0]) + 0.2 * rng.normal(size=(3, 3))
    base = IdentifierConfig(
        a_matrix=np.array([[-2.0, 0.5, 0.0], [-0.3, -1.5, 0.2], [0.0, 0.4, -1.0]]),
        activation=ActivationParameters(a=[2.0, 1.5, 3.0], b=[2.0, 1.0, 0.5], c=[0.5, 0.3, 1.0]),
        k1p=np.diag([3.0, 2.0, 1.0]),
        k2p=np.array([[2.0, 0.3, 0.0], [0.3, 1.5, 0.1], [0.0, 0.1, 1.0]]),
        eta=0.0,
        q0=np.eye(3),
        r=1.0,
        w1_0=rng.normal(size=(3, 3)),
        w2_0=w2_0,
        input_bound=2.5,
        series_parallel=True,
        substeps=8,
    )
    return dataclasses.replace(base, **changes)


@pytest.mark.parametrize("series_parallel", [True, False])
def test_general_path_matches_an_independent_ode_solution(series_parallel: bool) -> None:
    # (2)/(84) + (15) over one step, x and u held, Δ(τ) = x̂(τ) − (x + τ ẋ), no dead zone and
    # the projection inactive: compare with scipy's adaptive solver at tight tolerance
    config = three_channel_config(series_parallel=series_parallel)
    p = config.activation
    x, u, dx, dt = (
        np.array([0.3, -0.2, 0.5]),
        np.array([1.0, -3.0, 0.5]),
        np.array([0.4, 0.1, -0.2]),
        0.05,
    )
    state = IdentifierState(np.array([0.1, 0.2, -0.1]), config.w1_0.copy(), config.w2_0.copy())

    def full_system(tau: float, y: np.ndarray) -> np.ndarray:
        x_hat, w1, w2 = y[:3], y[3:12].reshape(3, 3), y[12:].reshape(3, 3)
        z = x if series_parallel else x_hat
        s = np.clip(u, -2.5, 2.5)  # γ(u), (3)
        sig = p.a / (1.0 + np.exp(-p.b * z)) - p.c
        v = (p.a / (1.0 + np.exp(-p.b * z)) + p.c) * s
        delta = x_hat - (x + tau * dx)
        return np.concatenate(
            [
                config.a_matrix @ x_hat + w1 @ sig + w2 @ v,
                (-np.outer(config.k1p @ delta, sig)).ravel(),
                (-np.outer(config.k2p @ delta, v)).ravel(),
            ]
        )

    y0 = np.concatenate([state.x_hat, state.w1.ravel(), state.w2.ravel()])
    reference = scipy.integrate.solve_ivp(
        full_system, (0.0, dt), y0, method="DOP853", rtol=1e-13, atol=1e-14
    ).y[:, -1]
    errors = []
    for substeps in (2, 4):  # RK4: the error falls by 2⁴ when the sub-step is halved
        new, _ = advance(dataclasses.replace(config, substeps=substeps), state, x, u, dt, dx=dx)
        assert np.linalg.norm(new.w2 - config.w2_0) < config.r  # projection not involved
        computed = np.concatenate([new.x_hat, new.w1.ravel(), new.w2.ravel()])
        errors.append(np.max(np.abs(computed - reference)))
    assert errors[1] < 1e-6
    assert errors[0] / errors[1] == pytest.approx(16.0, rel=0.25)


def test_general_path_keeps_the_ball_for_three_channels() -> None:
    config = three_channel_config(k1p=1e3 * np.eye(3), k2p=1e3 * np.eye(3), substeps=1)
    rng = np.random.default_rng(16)
    state = IdentifierState.initial(config, np.zeros(3))
    for _ in range(50):
        state, _ = advance(config, state, 3.0 * rng.normal(size=3), 10.0 * rng.normal(size=3), 0.01)
        assert np.linalg.norm(state.w2 - config.w2_0) <= config.r


json_like = st.recursive(
    st.none()
    | st.booleans()
    | st.floats()
    | st.integers()
    | st.just(10**400)
    | st.text(max_size=3),
    lambda children: (
        st.lists(children, max_size=3)
        | st.dictionaries(st.sampled_from(["x_hat", "w1", "w2", "w3"]), children, max_size=4)
    ),
    max_leaves=12,
)


@settings(max_examples=300, deadline=None)
@given(data=json_like)
def test_from_dict_accepts_only_valid_states(data) -> None:
    try:
        state = IdentifierState.from_dict(data, 2)
    except ValueError:
        return
    assert state.x_hat.shape == (2,)
    assert state.w1.shape == state.w2.shape == (2, 2)
    assert all(np.all(np.isfinite(a)) for a in (state.x_hat, state.w1, state.w2))
