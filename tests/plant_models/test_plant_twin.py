"""The Python twin (plant_models.dynamics) and the C FMU are the same model.

Both are hand-written from (79) with the same expressions in the same order, so a closed-loop
run through every feature (change inside a step, disturbance, torque limit, sensor noise)
must agree to rounding; on one machine they agree bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_models import dynamics, noise
from plant_models.parameters import RobotParameters

CASES = {
    "paper defaults": RobotParameters(),
    "change inside a step, D = 3": RobotParameters(t_change=0.905, D=3.0, theta0=(0.5, -0.5)),
    "torque limit and noise": RobotParameters(
        torque_limit=4.0, noise_std=2e-3, noise_seed=-7, t_change=1.25, dtheta0=(1.0, -1.0)
    ),
}


def pd(theta, dtheta):
    return (-10.0 * (theta[0] - 1.0) - 5.0 * dtheta[0], -10.0 * (theta[1] + 0.5) - 5.0 * dtheta[1])


@pytest.mark.parametrize("case", sorted(CASES))
def test_fmu_equals_twin_in_closed_loop(plant, case):
    params = CASES[case]
    plant.initialize(params)
    times, outputs = plant.run(lambda t, y: pd(y[0:2], y[2:4]), 2.0, 0.01)
    twin = dynamics.simulate(params, lambda t, q, w: pd(q, w), 2.0, 0.01)
    np.testing.assert_array_equal(times, twin.time)
    expected = np.column_stack([twin.theta, twin.dtheta, twin.ddtheta, twin.energy])
    np.testing.assert_allclose(outputs, expected, rtol=1e-12, atol=1e-12)


def test_torque_limit_clips_the_applied_torque(plant):
    params = RobotParameters(torque_limit=2.5)
    limited = plant.initialize(params, tau=(100.0, -100.0))
    unlimited = plant.initialize(RobotParameters(), tau=(2.5, -2.5))
    np.testing.assert_array_equal(limited, unlimited)
    for off in (0.0, math.inf):
        big = plant.initialize(RobotParameters(torque_limit=off), tau=(100.0, -100.0))
        np.testing.assert_array_equal(big, plant.initialize(RobotParameters(), tau=(100.0, -100.0)))


def test_noise_is_seeded_zero_mean_with_the_given_std_and_leaves_the_state_alone(make_plant):
    clean, noisy, again, other = (make_plant(name) for name in "abcd")
    std = 0.01
    runs = {}
    for plant, params in (
        (clean, RobotParameters()),
        (noisy, RobotParameters(noise_std=std, noise_seed=1)),
        (again, RobotParameters(noise_std=std, noise_seed=1)),
        (other, RobotParameters(noise_std=std, noise_seed=2)),
    ):
        plant.initialize(params)
        # open loop: the torque does not see the noise, so the true states coincide
        runs[plant] = plant.run(lambda t, y: (7.0 * math.sin(t), 0.0), 5.0, 0.01)[1]
    np.testing.assert_array_equal(runs[noisy], runs[again])
    assert not np.array_equal(runs[noisy][:, 0:6], runs[other][:, 0:6])
    error = runs[noisy][:, 0:6] - runs[clean][:, 0:6]
    n = error.shape[0]
    assert np.all(np.abs(error.mean(axis=0)) < 4.0 * std / math.sqrt(n))
    assert np.all(np.abs(error.std(axis=0) / std - 1.0) < 0.1)
    np.testing.assert_array_equal(runs[noisy][:, 6], runs[clean][:, 6])  # energy is noise-free


def test_noise_generator_is_standard_normal():
    state = noise.seed_state(123)
    samples = []
    for _ in range(20000):
        state, z = noise.normal(state)
        samples.append(z)
    z = np.array(samples)
    assert abs(z.mean()) < 0.03
    assert abs(z.std() - 1.0) < 0.02
    assert abs(np.mean(z**4) - 3.0) < 0.15  # Gaussian kurtosis
