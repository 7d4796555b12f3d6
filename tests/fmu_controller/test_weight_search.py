"""Remark 4: offline search of the initial weights over repeated windows."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from fmu_controller.activations import ActivationParameters, phi, sigma
from fmu_controller.errors import ConfigurationError
from fmu_controller.identifier_config import IdentifierConfig
from fmu_controller.weight_search import (
    ADMISSIBLE_MARGIN,
    admissible_w2,
    search_initial_weights,
    window_rms_error,
)

W1_STAR = np.array([[0.5, 1.0], [-1.0, 0.8]])
W2_STAR = np.array([[2.5, 0.3], [-0.2, 1.8]])
DT = 0.01


def config_from(w1_0: np.ndarray, w2_0: np.ndarray, **changes: object) -> IdentifierConfig:
    base = IdentifierConfig(
        a_matrix=np.diag([-1.5, -1.0]),
        activation=ActivationParameters.paper(2),
        k1p=np.diag([5.0, 2.0]),
        k2p=np.diag([5.0, 2.0]),
        eta=0.0,
        q0=np.eye(2),
        r=1.5,
        w1_0=w1_0,
        w2_0=w2_0,
        input_bound=math.inf,
        series_parallel=True,
        substeps=1,
    )
    return dataclasses.replace(base, **changes)


def record_network_plant(t0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, u, ẋ of the sampled network plant with W1*, W2* (exact ZOH solution via expm)."""
    a, p = np.diag([-1.5, -1.0]), ActivationParameters.paper(2)
    transition = scipy.linalg.expm(a * DT)
    gain = np.linalg.solve(a, transition - np.eye(2))
    steps = round(t0 / DT)
    xs, us, dxs = [np.array([0.5, -0.5])], [], []
    for k in range(steps):
        t = k * DT
        u = np.array([7.0 * math.sin(t), 3.0 * math.cos(1.7 * t)])
        x = xs[-1]
        forcing = W1_STAR @ sigma(x, p) + W2_STAR @ (phi(x, p) * u)
        us.append(u)
        dxs.append(a @ x + forcing)
        xs.append(transition @ x + gain @ forcing)
    return np.array(xs), np.array(us), np.array(dxs)


@pytest.fixture(scope="module")
def record() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return record_network_plant(20.0)


def test_search_improves_and_stops_when_the_error_stops_decreasing(record) -> None:
    x, u, dx = record
    config = config_from(np.zeros((2, 2)), np.diag([3.0, 2.0]), r=1.7)
    result = search_initial_weights(config, x, u, DT, dx=dx, max_windows=40)
    errors = np.array(result.window_errors)
    accepted = errors[: result.accepted + 1]
    assert np.all(np.diff(accepted) < 0.0)  # kept while decreasing
    assert result.accepted >= 2
    assert errors[result.accepted] < 0.5 * errors[0]
    if result.stop_reason == "error stopped decreasing":
        assert len(errors) == result.accepted + 2
        assert errors[-1] >= errors[-2]
    else:
        assert result.stop_reason == "max_windows reached"
        assert len(errors) == 40
    # the returned weights reproduce the accepted window's error, and are closer to W*
    replay, _ = window_rms_error(result.apply(config), x, u, DT, dx=dx)
    assert replay == errors[result.accepted]
    assert np.linalg.norm(result.w1 - W1_STAR) < np.linalg.norm(config.w1_0 - W1_STAR)


def test_search_started_at_the_true_weights_stays_there(record) -> None:
    # starting at W*, Δ stays at the O(dt²) floor of the sampled learning law (first-order hold
    # of x): every window error is tiny and the returned weights stay at W*
    x, u, dx = record
    config = config_from(W1_STAR, W2_STAR)
    result = search_initial_weights(config, x, u, DT, dx=dx)
    assert max(result.window_errors) < 1e-3
    assert result.stop_reason == "error stopped decreasing"
    np.testing.assert_allclose(result.w1, W1_STAR, atol=1e-2)
    np.testing.assert_allclose(result.w2, W2_STAR, atol=1e-2)


def test_search_respects_max_windows(record) -> None:
    x, u, dx = record
    config = config_from(np.zeros((2, 2)), np.diag([3.0, 2.0]), r=1.7)
    result = search_initial_weights(config, x[:201], u[:200], DT, dx=dx[:200], max_windows=2)
    assert len(result.window_errors) <= 2


def test_search_needs_learning(record) -> None:
    x, u, _ = record
    config = config_from(np.zeros((2, 2)), np.diag([3.0, 2.0]), learning=False)
    with pytest.raises(ConfigurationError, match="learning"):
        search_initial_weights(config, x, u, DT)


def test_record_shapes_are_checked(record) -> None:
    x, u, _ = record
    config = config_from(np.zeros((2, 2)), np.diag([3.0, 2.0]))
    with pytest.raises(ValueError, match="u must have shape"):
        search_initial_weights(config, x, u[:-1], DT)


def test_inadmissible_end_weights_are_projected_radially_out_of_the_excluded_ball() -> None:
    r = 5.0
    inside = np.array([[3.0, -1.0], [0.5, 2.0]])  # ‖·‖_F ≈ 3.8 ≤ r: not a valid W2⁰ for (16)
    projected, norm = admissible_w2(inside, r)
    assert norm == pytest.approx(np.linalg.norm(inside))
    assert np.linalg.norm(projected) == pytest.approx(ADMISSIBLE_MARGIN * r)
    assert np.linalg.norm(projected) > r  # admissible: r < ‖W2⁰‖_F
    # same direction (a positive multiple): the nearest admissible point up to the margin
    np.testing.assert_allclose(projected / np.linalg.norm(projected), inside / norm)
    outside = 4.0 * inside
    same, none = admissible_w2(outside, r)
    assert none is None
    assert same is outside
    with pytest.raises(ConfigurationError):
        admissible_w2(np.zeros((2, 2)), r)
