"""The model-description rules on hand-made model descriptions (no FMU, no worker)."""

from __future__ import annotations

from pathlib import Path

import pytest
from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, ModelVariable

from cosim.validation.checks import CheckContext, Options
from cosim.validation.harness import CallTracker, CheckFailure
from cosim.validation.model_checks import capability_flags, default_experiment, start_values, units


def _context(variables: list[ModelVariable], **md: object) -> CheckContext:
    description = ModelDescription(fmiVersion="2.0", modelVariables=variables, **md)
    return CheckContext(Path("m.fmu"), Path("."), description, CallTracker(None), Options())


def _real(name: str, unit: str | None = None, description: str | None = None) -> ModelVariable:
    return ModelVariable(name=name, type="Real", unit=unit, description=description)


@pytest.mark.parametrize(
    "variable",
    [
        _real("theta", unit="rad"),
        _real("gain", description="proportional gain, dimensionless"),
        _real("x", description="state (unit: rad at position level, rad/s at velocity level)"),
    ],
)
def test_a_unit_or_documented_unit_passes(variable):
    assert units(_context([variable])).verdict == "pass"


def test_a_real_without_any_unit_fails_and_is_listed():
    with pytest.raises(CheckFailure, match="1 of 2 Reals") as failure:
        units(_context([_real("theta", unit="rad"), _real("noise_std", description="std")]))
    assert failure.value.data["missing"] == ["noise_std"]


def test_inputs_and_parameters_need_start_values():
    good = ModelVariable(name="u", type="Real", causality="input", start="0.0")
    bad = ModelVariable(name="k", type="Real", causality="parameter")
    output = ModelVariable(name="y", type="Real", causality="output")
    assert start_values(_context([good, output])).verdict == "pass"
    with pytest.raises(CheckFailure, match="1 without a start value: k"):
        start_values(_context([good, bad]))


@pytest.mark.parametrize(
    ("experiment", "message"),
    [
        (None, "no <DefaultExperiment>"),
        (DefaultExperiment(startTime="0"), "no stopTime"),
        (DefaultExperiment(startTime="2", stopTime="1"), "is not before"),
        (DefaultExperiment(stopTime="1", stepSize="2"), "stepSize=2.0 is not in"),
    ],
)
def test_inconsistent_default_experiments_fail(experiment, message):
    with pytest.raises(CheckFailure, match=message):
        default_experiment(_context([], defaultExperiment=experiment))


def test_serialize_without_get_set_is_inconsistent():
    cs = CoSimulation(modelIdentifier="m", canSerializeFMUstate=True)
    with pytest.raises(CheckFailure, match="requires canGetAndSetFMUstate"):
        capability_flags(_context([], coSimulation=cs))
