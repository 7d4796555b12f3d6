"""Activations (4), (5) and saturation (3), checked against their definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fmu_controller.activations import ActivationParameters, phi, saturation, sigma
from fmu_controller.errors import ConfigurationError

PAPER = ActivationParameters.paper(2)
finite = st.floats(min_value=-1e300, max_value=1e300, allow_nan=False)


def test_paper_values_match_section_4() -> None:
    # (84): σ_i = 2/(1 + e^(−2x)) − 1/2, φ_i = 2/(1 + e^(−2x)) + 1/2
    x = np.array([0.3, -1.2])
    expected_logistic = 2.0 / (1.0 + np.exp(-2.0 * x))
    np.testing.assert_allclose(sigma(x, PAPER), expected_logistic - 0.5, rtol=1e-15)
    np.testing.assert_allclose(phi(x, PAPER), expected_logistic + 0.5, rtol=1e-15)


def test_value_at_zero_is_half_a_minus_or_plus_c() -> None:
    p = ActivationParameters(a=[3.0, 1.0], b=[7.0, 0.1], c=[0.2, 0.4])
    np.testing.assert_allclose(sigma(np.zeros(2), p), [1.3, 0.1])
    np.testing.assert_allclose(phi(np.zeros(2), p), [1.7, 0.9])


@given(x1=finite, x2=finite)
def test_no_overflow_and_bounded_ranges(x1: float, x2: float) -> None:
    x = np.array([x1, x2])
    s, f = sigma(x, PAPER), phi(x, PAPER)
    assert np.all(np.isfinite(s))
    assert np.all(np.isfinite(f))
    # σ ∈ [−c, a − c], φ ∈ [c, a + c]: φ never vanishes
    assert np.all(s >= -0.5)
    assert np.all(s <= 1.5)
    assert np.all(f >= 0.5)
    assert np.all(f <= 2.5)


def test_saturation_clips_elementwise() -> None:
    np.testing.assert_array_equal(saturation(np.array([3.0, -4.0, 0.5]), 2.0), [2.0, -2.0, 0.5])
    np.testing.assert_array_equal(saturation(np.array([1e300, -7.0]), math.inf), [1e300, -7.0])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"a": [0.0, 1.0], "b": [1.0, 1.0], "c": [1.0, 1.0]}, "a"),
        ({"a": [1.0, 1.0], "b": [1.0, -1.0], "c": [1.0, 1.0]}, "b"),
        ({"a": [1.0, 1.0], "b": [1.0, 1.0], "c": [math.nan, 1.0]}, "c"),
        ({"a": [1.0, 1.0], "b": [1.0, 1.0], "c": [1.0]}, "c"),
        ({"a": [1.0, 1.0], "b": [1.0, math.inf], "c": [1.0, 1.0]}, "b"),
    ],
)
def test_bad_parameters_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigurationError) as info:
        ActivationParameters(**kwargs)
    assert info.value.field == field
