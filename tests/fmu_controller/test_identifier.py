"""The identifier (2)/(84), learning law (15), dead zone (17) and projection (16)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import scipy.linalg

from fmu_controller.activations import ActivationParameters
from fmu_controller.identifier import (
    IdentifierState,
    advance,
    dead_zone_active,
    identification_error,
    neural_model_rhs,
)
from fmu_controller.identifier_config import IdentifierConfig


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


@pytest.mark.parametrize("fast_path", [True, False])
@pytest.mark.parametrize("substeps", [1, 3])
def test_frozen_weights_follow_the_exact_linear_solution(fast_path, substeps) -> None:
    # learning off and z = x held: dx̂/dt = A x̂ + c is linear with the exact solution
    # x̂(h) = e^{Ah} x̂ + A⁻¹(e^{Ah} − I) c; RK4's local error is O(h⁵)
    config = make_config(learning=False, substeps=substeps)
    x, u, dt = np.array([0.3, -0.8]), np.array([1.5, -2.0]), 0.05
    state = IdentifierState(np.array([1.0, -1.0]), config.w1_0.copy(), config.w2_0.copy())
    new, _ = advance(config, state, x, u, dt, fast_path=fast_path)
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
    for fast_path in (True, False):
        with pytest.raises(ValueError, match="must"):
            advance(config, state, np.array(x), np.array(u), dt, dx=dx, fast_path=fast_path)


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


def test_two_channel_fast_path_equals_general_path() -> None:
    rng = np.random.default_rng(2012)
    for _ in range(300):
        config, state, x, u, dt, dx = random_case(rng)
        fast, fast_info = advance(config, state, x, u, dt, dx=dx)
        general, general_info = advance(config, state, x, u, dt, dx=dx, fast_path=False)
        for name in ("x_hat", "w1", "w2"):
            a, b = getattr(fast, name), getattr(general, name)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-14 * max(1.0, np.max(np.abs(b))))
        assert fast_info.dead_zone_active == general_info.dead_zone_active
        assert fast_info.identification_error == pytest.approx(
            general_info.identification_error, rel=1e-14
        )
