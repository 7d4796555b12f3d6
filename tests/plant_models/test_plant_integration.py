"""Fixed-step RK4 of the FMU: energy conservation and convergence with the internal step.

Theory: without friction, torque and disturbance the arm (79) is conservative, so the total
energy ½θ̇ᵀMθ̇ + V(θ) is constant; RK4 makes a local error O(h⁵), so over a fixed time the drift
and the error shrink like h⁴ (halving h divides them by about 16).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_models.parameters import RobotParameters

H_COMM = 0.01
T_END = 10.0


def no_torque(t, outputs):
    return (0.0, 0.0)


def identification_input(t, outputs):
    """The paper's identification input τ1 = 7 sin t, τ2 = 0 (Section 4)."""
    return (7.0 * math.sin(t), 0.0)


def conservative(g: float, h: float = 1e-3) -> RobotParameters:
    return RobotParameters(
        v=(0.0, 0.0), k=(0.0, 0.0), g=g, theta0=(0.5, 0.5), dtheta0=(1.5, -2.0),
        t_change=math.inf, h_internal=h,
    )  # fmt: skip


def energy_drift(plant, params: RobotParameters) -> float:
    plant.initialize(params)
    _, outputs = plant.run(no_torque, T_END, H_COMM)
    energy = outputs[:, 6]
    return float(np.max(np.abs(energy - energy[0])) / abs(energy[0]))


def test_energy_is_conserved_without_friction_gravity_and_torque(plant):
    assert energy_drift(plant, conservative(g=0.0)) < 1e-8


def test_energy_is_conserved_with_gravity_and_drift_shrinks_like_h4(plant):
    coarse = energy_drift(plant, conservative(g=9.81, h=1e-3))
    fine = energy_drift(plant, conservative(g=9.81, h=5e-4))
    assert coarse < 1e-6
    assert fine < coarse / 8.0


def final_state(plant, h: float) -> np.ndarray:
    plant.initialize(RobotParameters(h_internal=h))
    _, outputs = plant.run(identification_input, T_END, H_COMM)
    return outputs[:, 0:4]


#: Stated tolerance: halving the default 1 ms internal step changes θ, θ̇ of a 10-s run with the
#: paper's robot and identification input by less than this (measured 1.2e-6).
CONVERGENCE_TOLERANCE = 3e-6


def test_halving_the_internal_step_changes_a_10s_run_by_less_than_the_tolerance(plant):
    runs = [final_state(plant, h) for h in (1e-3, 5e-4, 2.5e-4)]
    change_1 = float(np.max(np.abs(runs[0] - runs[1])))
    change_2 = float(np.max(np.abs(runs[1] - runs[2])))
    assert change_1 < CONVERGENCE_TOLERANCE
    # fourth order: the change shrinks by ~16 per halving (allow 8..32)
    assert 8.0 < change_1 / change_2 < 32.0


@pytest.mark.parametrize(("h_comm", "full_substeps"), [(0.0105, 10), (0.0037, 3), (0.0004, 0)])
def test_a_step_is_full_substeps_then_one_shortened_substep(make_plant, h_comm, full_substeps):
    """A communication step of any length is ``full_substeps`` RK4 sub-steps of h_internal
    and one shortened sub-step landing exactly on t + h_comm: the same as stepping the FMU
    through that sub-step grid one sub-step per communication step."""
    one, many = make_plant("one"), make_plant("many")
    params = RobotParameters(theta0=(0.4, -0.3), dtheta0=(0.5, 1.0))
    for plant in (one, many):
        plant.initialize(params, tau=(2.0, -1.0))
    one.slave.doStep(0.0, h_comm)
    t = 0.0
    for _ in range(full_substeps):
        many.slave.doStep(t, 1e-3)
        t = t + 1e-3
    many.slave.doStep(t, h_comm - t)
    np.testing.assert_allclose(one.outputs(), many.outputs(), rtol=1e-13, atol=1e-15)
    assert one.slave.getRealStatus(2) == h_comm  # fmi2LastSuccessfulTime
