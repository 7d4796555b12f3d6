"""Validation of IdentifierConfig: every bad value raises ConfigurationError naming the field."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmu_controller.activations import ActivationParameters
from fmu_controller.errors import ConfigurationError
from fmu_controller.identifier_config import IdentifierConfig, SingularWeightWarning


def well_conditioned(**changes: object) -> IdentifierConfig:
    """Paper configuration with r < σmin(W2⁰) (no warning), then ``changes``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularWeightWarning)
        base = dataclasses.replace(IdentifierConfig.paper(), w2_0=np.diag([3.0, 2.0]), r=1.0)
    return dataclasses.replace(base, **changes)


def test_paper_configuration_section_4() -> None:
    with pytest.warns(SingularWeightWarning):
        config = IdentifierConfig.paper()
    assert config.n == 2
    np.testing.assert_array_equal(config.a_matrix, np.diag([-1.5, -1.0]))
    np.testing.assert_array_equal(config.w2_0, [[3.12, -2.78], [5.52, -4.021]])
    assert config.series_parallel
    assert config.learning
    assert np.all(np.isinf(config.input_bound))
    assert config.dead_zone_threshold == pytest.approx(0.1)  # η / λmin(I)


def test_dead_zone_threshold_is_eta_over_smallest_eigenvalue_of_q0() -> None:
    config = well_conditioned(eta=0.3, q0=np.array([[2.0, 1.0], [1.0, 2.0]]))  # λmin = 1
    assert config.dead_zone_threshold == pytest.approx(0.3)


def test_replace_revalidates() -> None:
    config = well_conditioned()
    with pytest.raises(ConfigurationError, match=r"^eta: "):
        dataclasses.replace(config, eta=-1.0)


def test_arrays_are_read_only() -> None:
    config = well_conditioned()
    with pytest.raises(ValueError, match="read-only"):
        config.a_matrix[0, 0] = 1.0


def test_pickle_and_deepcopy_keep_values_and_read_only_arrays() -> None:
    config = well_conditioned(eta=0.3)
    for clone in (pickle.loads(pickle.dumps(config)), copy.deepcopy(config)):
        assert clone.dead_zone_threshold == config.dead_zone_threshold
        np.testing.assert_array_equal(clone.w2_0, config.w2_0)
        assert not clone.a_matrix.flags.writeable
        assert not clone.activation.a.flags.writeable


def test_no_warning_when_r_below_smallest_singular_value() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        well_conditioned(r=1.99)


def test_warns_when_r_only_below_frobenius_norm() -> None:
    # σmin(diag(3, 2)) = 2 <= r = 2.5 < ‖W2⁰‖_F = √13
    with pytest.warns(SingularWeightWarning, match="σmin"):
        well_conditioned(r=2.5)


NAN = math.nan
BAD_VALUES = [
    ("a_matrix", np.diag([-1.0, 0.5]), "Hurwitz"),
    ("a_matrix", np.array([[0.0, 1.0], [-1.0, 0.0]]), "Hurwitz"),  # eigenvalues ±i
    ("a_matrix", np.array([[-1.0, NAN], [0.0, -1.0]]), "finite"),
    ("a_matrix", np.array([-1.0, -1.0]), "square"),
    ("a_matrix", "diag", "real"),
    ("activation", ActivationParameters.paper(3), "channels"),
    ("activation", {"a": 1}, "ActivationParameters"),
    ("k1p", np.diag([5.0, -2.0]), "positive definite"),
    ("k1p", np.array([[1.0, -3.0], [3.0, 1.0]]), "positive definite"),  # complex eigenvalues
    ("k2p", np.zeros((2, 2)), "positive definite"),
    ("k2p", np.eye(3), "shape"),
    ("k2p", np.array([[1.0, math.inf], [0.0, 1.0]]), "finite"),
    ("eta", -0.1, ">= 0"),
    ("eta", NAN, "NaN"),
    ("eta", math.inf, "finite"),
    ("eta", "0.1", "real number"),
    ("q0", np.diag([1.0, 0.0]), "positive definite"),
    ("q0", np.array([[1.0, 0.5], [0.0, 1.0]]), "symmetric"),
    ("q0", np.diag([1.0, NAN]), "finite"),
    ("r", 0.0, "> 0"),
    ("r", -1.0, "> 0"),
    ("r", math.sqrt(13.0), "‖W2⁰‖"),  # r = ‖diag(3, 2)‖_F
    ("r", 10.0, "‖W2⁰‖"),
    ("r", NAN, "NaN"),
    ("r", math.inf, "finite"),
    ("w1_0", np.ones((2, 3)), "shape"),
    ("w1_0", np.array([[NAN, 0.0], [0.0, 0.0]]), "finite"),
    ("w2_0", np.array([[math.inf, 0.0], [0.0, 1.0]]), "finite"),
    ("input_bound", -1.0, ">= 0"),
    ("input_bound", -math.inf, ">= 0"),
    ("input_bound", NAN, ">= 0"),
    ("series_parallel", 1, "bool"),
    ("substeps", 0, "[1, 10000]"),
    ("substeps", 10**400, "[1, 10000]"),
    ("eta", 10**400, "too large"),
    ("w1_0", [[10**400, 0.0], [0.0, 0.0]], "real matrix"),
    ("substeps", 1.5, "integer"),
    ("substeps", True, "integer"),
    ("learning", "yes", "bool"),
]


@pytest.mark.parametrize(("field", "value", "reason"), BAD_VALUES)
def test_bad_value_names_the_field(field: str, value: object, reason: str) -> None:
    with pytest.raises(ConfigurationError) as info:
        well_conditioned(**{field: value})
    assert info.value.field == field
    assert str(info.value) == f"{field}: {info.value.reason}"
    assert reason in info.value.reason


def test_shape_mismatch_reported_on_the_mismatching_field() -> None:
    with pytest.raises(ConfigurationError) as info:
        well_conditioned(a_matrix=-np.eye(3))
    # A disagrees with the activation's 2 channels and W2⁰'s 2×2: A is the one named (the
    # property test above found a 1×1 A reported on the activation instead)
    assert info.value.field == "a_matrix"


def test_small_w2_0_is_reported_on_r() -> None:
    # ‖W2⁰‖_F = 0.71 <= r = 1: the ball would contain W2 = 0
    with pytest.raises(ConfigurationError) as info:
        well_conditioned(w2_0=np.diag([0.5, 0.5]))
    assert info.value.field == "r"


junk = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.just(10**400)
    | st.floats()
    | st.complex_numbers()
    | st.text(max_size=5),
    lambda children: st.lists(children, max_size=3),
    max_leaves=10,
)
FIELDS = ["a_matrix", "k1p", "k2p", "eta", "q0", "r", "w1_0", "w2_0", "input_bound"]
FIELDS += ["series_parallel", "substeps", "learning", "activation"]


@settings(max_examples=300, deadline=None)
@given(field=st.sampled_from(FIELDS), value=junk)
def test_arbitrary_values_are_accepted_or_rejected_with_the_field_named(field, value) -> None:
    # never another exception type: the FMU turns ConfigurationError into an error status
    rejected: ConfigurationError | None = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularWeightWarning)
        try:
            well_conditioned(**{field: value})
        except ConfigurationError as error:
            rejected = error
    assert rejected is None or rejected.field == field
