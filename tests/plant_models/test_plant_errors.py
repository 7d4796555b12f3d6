"""Bad input never crashes the host: fmi2Error plus a log message that names the variable."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from plant_fmu_harness import TAU_VRS, Plant

from plant_models.parameters import RobotParameters
from plant_models.variables import VR

ERROR = 3


def expect_error(plant: Plant, call, *fragments: str) -> str:
    """Run ``call``; it must fail with fmi2Error and log a message containing ``fragments``."""
    before = len(plant.errors())
    with pytest.raises(FMICallException) as raised:
        call()
    assert raised.value.status == ERROR
    new = plant.errors()[before:]
    assert new, "no error message was logged"
    for fragment in fragments:
        assert fragment in new[-1], new[-1]
    return new[-1]


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("joint", [1, 2])
def test_non_finite_torque_fails_the_step_and_names_the_input(plant, joint, value):
    plant.initialize(RobotParameters())
    plant.slave.doStep(0.0, 0.01)
    before = plant.outputs()
    plant.set_tau((value, 0.0) if joint == 1 else (0.0, value))
    expect_error(plant, lambda: plant.slave.doStep(0.01, 0.01), f"tau[{joint}]", "t = 0.01")
    np.testing.assert_array_equal(plant.outputs()[0:4], before[0:4])  # state not advanced


BAD_PARAMETERS = [
    ("m[1]", -1.0), ("m[2]", 0.0), ("l[1]", 0.0), ("l[2]", -0.3), ("h_internal", 0.0),
    ("h_internal", -1e-3), ("h_internal", math.nan), ("eps", 0.0), ("eps", -1.0),
    ("m_after[1]", 0.0), ("l_after[2]", math.nan), ("l_after[1]", math.inf), ("r[1]", -0.1),
    ("v[2]", -1.0), ("k[1]", math.nan), ("g", math.inf), ("noise_std", -1.0),
    ("torque_limit", -2.0), ("t_change", math.nan), ("theta0[2]", math.inf), ("D", math.nan),
]  # fmt: skip


@pytest.mark.parametrize(("name", "value"), BAD_PARAMETERS)
def test_inadmissible_parameter_is_rejected_by_name_and_not_applied(plant, name, value):
    plant.slave.reset()
    default = plant.slave.getReal([VR[name]])[0]
    expect_error(plant, lambda: plant.slave.setReal([VR[name]], [value]), name, "invalid")
    assert plant.slave.getReal([VR[name]]) == [default]
    plant.slave.enterInitializationMode()
    plant.slave.exitInitializationMode()  # the defaults are still in place
    plant.slave.doStep(0.0, 0.01)


def test_state_becoming_non_finite_fails_with_the_time(plant):
    plant.initialize(RobotParameters())
    plant.slave.doStep(0.0, 0.01)
    before = plant.outputs()
    plant.set_tau((1e300, 0.0))  # finite, but the state overflows within the step
    message = expect_error(plant, lambda: plant.slave.doStep(0.01, 0.01), "non-finite", "t = ")
    bad_time = float(message.split("t = ")[1].split()[0])
    assert 0.01 < bad_time <= 0.02
    np.testing.assert_array_equal(plant.outputs()[0:4], before[0:4])
    assert plant.slave.getRealStatus(2) == 0.01


def test_parameters_are_fixed_after_initialization(plant):
    plant.initialize(RobotParameters())
    expect_error(plant, lambda: plant.slave.setReal([VR["m[1]"]], [2.0]), "m[1]", "fixed")
    expect_error(plant, lambda: plant.slave.setInteger([VR["noise_seed"]], [3]), "noise_seed")
    expect_error(plant, lambda: plant.slave.setReal([VR["theta[1]"]], [0.0]), "theta[1]", "output")


def test_protocol_errors_are_reported(plant):
    plant.slave.reset()
    expect_error(plant, lambda: plant.slave.doStep(0.0, 0.01), "not initialized")
    plant.initialize(RobotParameters())
    expect_error(plant, lambda: plant.slave.doStep(5.0, 0.01), "does not match")
    expect_error(plant, lambda: plant.slave.doStep(0.0, -0.01), "invalid communication step")
    expect_error(plant, lambda: plant.slave.getReal([999]), "999")
    expect_error(plant, lambda: plant.slave.setReal([TAU_VRS[0], 999], [1.0, 1.0]), "999")


def test_absurdly_small_internal_step_is_refused_instead_of_hanging(plant):
    plant.initialize(RobotParameters(h_internal=1e-15))
    expect_error(plant, lambda: plant.slave.doStep(0.0, 0.01), "h_internal", "sub-steps")


def test_wrong_guid_is_refused_with_a_message(plant_unzipped):
    directory, _ = plant_unzipped
    messages: list[tuple[int, str]] = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        Plant(directory, "{00000000-0000-0000-0000-000000000000}", messages=messages)
    assert messages[-1][0] == ERROR
    assert "GUID" in messages[-1][1]


def test_the_process_survives_and_instances_recover(make_plant):
    plant = make_plant()
    plant.initialize(RobotParameters())
    plant.set_tau((math.nan, 0.0))
    with pytest.raises(FMICallException):
        plant.slave.doStep(0.0, 0.01)
    plant.initialize(RobotParameters())  # reset and use again
    _, outputs = plant.run(lambda t, y: (1.0, 0.0), 0.1, 0.01)
    assert np.all(np.isfinite(outputs))
    fresh = make_plant("fresh")
    assert np.all(np.isfinite(fresh.initialize(RobotParameters())))
