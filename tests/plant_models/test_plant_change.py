"""The robot change of Section 4 happens exactly at ``t_change``, also inside a step.

At ``t_change`` the masses and lengths switch to ``m_after``, ``l_after`` and the friction is
replaced by the disturbance D·sin(πt/3). The state (θ, θ̇) is continuous across the change.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_models import dynamics
from plant_models.parameters import RobotParameters

T_CHANGE = 0.105  # inside the 10-ms step [0.10, 0.11]


def identification_input(t, outputs):
    """τ1 = 7 sin t sampled and held on the 10-ms grid, so every run sees the same torque."""
    return (7.0 * math.sin(0.01 * math.floor(t / 0.01 + 1e-6)), 0.0)


def run(plant, t_change: float, h_comm: float, t_end: float = 0.5) -> np.ndarray:
    plant.initialize(RobotParameters(t_change=t_change, D=3.0, theta0=(0.2, 0.4)))
    times, outputs = plant.run(identification_input, t_end, h_comm)
    on_10ms_grid = np.isclose(np.round(times / 0.01) * 0.01, times, atol=1e-12, rtol=0)
    return outputs[on_10ms_grid]


def test_a_step_straddling_t_change_equals_a_grid_that_hits_it(plant):
    straddled = run(plant, T_CHANGE, 0.01)
    exact_grid = run(plant, T_CHANGE, 0.005)
    assert straddled.shape == exact_grid.shape == (51, 7)
    np.testing.assert_allclose(straddled[:, 0:4], exact_grid[:, 0:4], rtol=0, atol=1e-12)


@pytest.mark.parametrize("wrong_time", [0.10, 0.11])
def test_applying_the_change_at_a_step_boundary_instead_differs(plant, wrong_time):
    """The straddle test is sharp: moving the change by half a step changes the run."""
    straddled = run(plant, T_CHANGE, 0.01)
    moved = run(plant, wrong_time, 0.01)
    assert np.max(np.abs(straddled[:, 0:4] - moved[:, 0:4])) > 1e-4


def test_outputs_use_the_changed_robot_from_t_change_on(plant):
    params = RobotParameters(t_change=T_CHANGE, D=3.0, theta0=(0.2, 0.4))
    plant.initialize(params)
    times, outputs = plant.run(identification_input, 0.2, 0.005)
    before, after = phase_models(params)
    for t, y in zip(times, outputs, strict=True):
        tau = identification_input(t, y)
        model = after if t >= T_CHANGE else before
        np.testing.assert_allclose(y[4:6], model(y[0:2], y[2:4], tau, t), rtol=1e-12, atol=1e-12)


def phase_models(params: RobotParameters):
    """θ̈ with the nominal robot plus friction, and with the changed robot plus disturbance,
    written out from (79) independently of the switching logic under test."""

    def solve(m, l, theta, dtheta, tau_total):  # noqa: E741
        mass = dynamics.mass_matrix(theta, m, l, params.r)
        rhs = (
            np.asarray(tau_total)
            - dynamics.coriolis_torque(theta, dtheta, m, l)
            - dynamics.gravity_torque(theta, m, l, params.g)
        )
        return np.linalg.solve(mass, rhs)

    def before(theta, dtheta, tau, t):
        friction = dynamics.friction_torque(dtheta, params.v, params.k, params.eps)
        return solve(params.m, params.l, theta, dtheta, np.asarray(tau) - friction)

    def after(theta, dtheta, tau, t):
        return solve(
            params.m_after,
            params.l_after,
            theta,
            dtheta,
            np.asarray(tau) + 3.0 * math.sin(math.pi * t / 3.0),
        )

    return before, after


def test_state_is_continuous_and_energy_jumps_at_the_change(plant):
    params = RobotParameters(t_change=0.1, theta0=(0.2, 0.4))
    plant.initialize(params)
    plant.slave.doStep(0.0, 0.1)  # lands exactly on t_change: outputs already "after"
    at_change = plant.outputs()
    x = dynamics.advance([0.2, 0.4, 0.0, 0.0], (0.0, 0.0), 0.0, 0.1, params)
    np.testing.assert_allclose(at_change[0:4], x, rtol=0, atol=1e-13)
    expected_energy = dynamics.mechanical_energy(
        x[0:2], x[2:4], params.m_after, params.l_after, params.r, params.g
    )
    assert at_change[6] == pytest.approx(expected_energy, rel=1e-13)


def test_t_change_beyond_the_run_means_no_change(plant):
    never = run(plant, math.inf, 0.01)
    late = run(plant, 1e9, 0.01)
    np.testing.assert_array_equal(never, late)
