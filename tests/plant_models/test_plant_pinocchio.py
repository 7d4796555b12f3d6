# ruff: noqa: E741  (``l`` is the paper's symbol for the link lengths)
"""The FMU's forward dynamics (79) agree with Pinocchio, an independent rigid-body library.

Pinocchio gets the same robot built from first principles: two revolute joints about z, the
second at (l1, 0, 0) in link 1's frame, each link a solid cylinder along its x axis with mass m,
centre of mass at (l/2, 0, 0) and inertia diag(m r²/2, m(3r² + l²)/12, m(3r² + l²)/12) about
it, gravity (0, −g, 0). Friction and the disturbance are not rigid-body terms: they are added
to the torque handed to Pinocchio's ABA from their definitions (Section 4 of the paper).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from plant_models import dynamics
from plant_models.parameters import RobotParameters

N_STATES = 50
TOLERANCE = 1e-9


def pinocchio_arm(m, l, r, g):
    """A fresh Pinocchio model of the planar arm with solid-cylinder links."""
    model = pin.Model()
    parent = 0
    placement = pin.SE3.Identity()
    for i in range(2):
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        transverse = m[i] * (3.0 * r[i] ** 2 + l[i] ** 2) / 12.0
        inertia = np.diag([m[i] * r[i] ** 2 / 2.0, transverse, transverse])
        model.appendBodyToJoint(
            joint, pin.Inertia(m[i], np.array([l[i] / 2.0, 0.0, 0.0]), inertia), pin.SE3.Identity()
        )
        parent = joint
        placement = pin.SE3(np.eye(3), np.array([l[i], 0.0, 0.0]))
    model.gravity.linear = np.array([0.0, -g, 0.0])
    return model


def random_states(seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(N_STATES):
        yield (
            rng.uniform(-math.pi, math.pi, 2),
            rng.uniform(-3.0, 3.0, 2),
            rng.uniform(-20.0, 20.0, 2),
            rng.uniform(0.0, 10.0),
        )


PARAMETER_SETS = {
    # before the change: paper's robot, friction on, no disturbance
    "before": RobotParameters(),
    # after the change (t_change = 0 <= t): m = 3.5, l = 0.5, no friction, D sin(πt/3), D = 1
    "after": RobotParameters(t_change=0.0),
    # the paper's links are identical: an asymmetric robot catches swapped link indices
    "asymmetric": RobotParameters(
        m=(0.7, 2.3),
        l=(0.25, 0.9),
        r=(0.05, 0.02),
        v=(0.1, 0.6),
        k=(0.3, 1.1),
        eps=0.2,
        g=9.5,
        t_change=1e9,
    ),
}


def reference_ddtheta(params: RobotParameters, theta, dtheta, tau, t) -> np.ndarray:
    after = t >= params.t_change
    m, l = (params.m_after, params.l_after) if after else (params.m, params.l)
    model = pinocchio_arm(m, l, params.r, params.g)
    if after:
        external = tau + params.D * math.sin(math.pi * t / 3.0)
    else:
        v, k = np.array(params.v), np.array(params.k)
        external = tau - v * dtheta - k * np.tanh(dtheta / params.eps)
    return pin.aba(model, model.createData(), theta, dtheta, external)


@pytest.mark.parametrize("phase", sorted(PARAMETER_SETS))
def test_fmu_ddtheta_matches_pinocchio_at_random_states(plant, phase):
    params = PARAMETER_SETS[phase]
    worst = 0.0
    for theta, dtheta, tau, t in random_states(seed=3 if phase == "before" else 4):
        start = t if phase == "after" else 0.0
        state = {f"theta0[{i + 1}]": theta[i] for i in range(2)}
        state |= {f"dtheta0[{i + 1}]": dtheta[i] for i in range(2)}
        outputs = plant.initialize(dict(params.scalar_items()) | state, start, tau)
        expected = reference_ddtheta(params, theta, dtheta, tau, start)
        worst = max(worst, float(np.max(np.abs(outputs[4:6] - expected))))
        np.testing.assert_allclose(outputs[0:2], theta, rtol=0, atol=0)
        np.testing.assert_allclose(outputs[2:4], dtheta, rtol=0, atol=0)
    assert worst < TOLERANCE


@pytest.mark.parametrize("phase", sorted(PARAMETER_SETS))
def test_twin_dynamics_matches_pinocchio(phase):
    params = PARAMETER_SETS[phase]
    for theta, dtheta, tau, t in random_states(seed=5):
        t = t if phase == "after" else 0.0
        expected = reference_ddtheta(params, theta, dtheta, tau, t)
        actual = dynamics.forward_dynamics(theta, dtheta, tau, t, params)
        np.testing.assert_allclose(actual, expected, rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize("phase", sorted(PARAMETER_SETS))
def test_mass_gravity_and_energy_match_pinocchio(plant, phase):
    params = PARAMETER_SETS[phase]
    m, l = (params.m_after, params.l_after) if phase == "after" else (params.m, params.l)
    model = pinocchio_arm(m, l, params.r, params.g)
    data = model.createData()
    for theta, dtheta, _, _ in random_states(seed=6):
        np.testing.assert_allclose(
            dynamics.mass_matrix(theta, m, l, params.r), pin.crba(model, data, theta), atol=1e-12
        )
        np.testing.assert_allclose(
            dynamics.gravity_torque(theta, m, l, params.g),
            pin.computeGeneralizedGravity(model, data, theta),
            atol=1e-12,
        )
        nle = pin.nonLinearEffects(model, data, theta, dtheta)
        coriolis = nle - pin.computeGeneralizedGravity(model, data, theta)
        np.testing.assert_allclose(
            dynamics.coriolis_torque(theta, dtheta, m, l), coriolis, atol=1e-12
        )
        energy = pin.computeKineticEnergy(model, data, theta, dtheta) + pin.computePotentialEnergy(
            model, data, theta
        )
        assert dynamics.mechanical_energy(theta, dtheta, m, l, params.r, params.g) == (
            pytest.approx(energy, abs=1e-12)
        )
    # and the FMU's energy output at one state
    state = {"theta0[1]": 0.3, "theta0[2]": -1.1, "dtheta0[1]": 0.7, "dtheta0[2]": -2.0}
    outputs = plant.initialize(dict(params.scalar_items()) | state)
    q, v = np.array([0.3, -1.1]), np.array([0.7, -2.0])
    energy = pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(
        model, data, q
    )
    assert outputs[6] == pytest.approx(energy, abs=1e-12)
