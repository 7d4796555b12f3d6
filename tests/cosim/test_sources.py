"""Signal sources: the paper's reference, its smoothed form and derivatives, the excitation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.errors import ScenarioError
from cosim.sources import Reference, Sine, make_source, square_wave


def test_square_wave_starts_at_plus_amplitude_and_switches_every_half_period():
    ref = Reference()  # θ1* = 3, ±1 rad, period 100 s
    assert ref.values(0.0)[:2] == (3.0, 1.0)
    assert ref.values(49.999)[1] == 1.0
    assert ref.values(50.0)[1] == -1.0
    assert ref.values(99.999)[1] == -1.0
    assert ref.values(100.0)[1] == 1.0
    assert ref.values(250.0)[1] == -1.0
    assert ref.values(37.0)[2:] == (0.0, 0.0, 0.0, 0.0)  # ϕ = θ̇* = 0 (Section 4)


@pytest.mark.parametrize("t0", [50.0, 100.0, 150.0])
def test_smoothed_switch_is_c2_and_its_derivatives_match_the_value(t0):
    transition, dt = 2.0, 1e-5
    ts = np.linspace(t0 - 0.5, t0 + transition + 0.5, 301)
    v, dv, ddv = np.array([square_wave(t, 1.0, 100.0, transition) for t in ts]).T
    numeric = np.array(
        [
            (
                square_wave(t + dt, 1.0, 100.0, transition)[0]
                - square_wave(t - dt, 1.0, 100.0, transition)[0]
            )
            / (2 * dt)
            for t in ts
        ]
    )
    np.testing.assert_allclose(dv, numeric, atol=1e-5)
    numeric2 = np.array(
        [
            (
                square_wave(t + dt, 1.0, 100.0, transition)[1]
                - square_wave(t - dt, 1.0, 100.0, transition)[1]
            )
            / (2 * dt)
            for t in ts
        ]
    )
    np.testing.assert_allclose(ddv, numeric2, atol=1e-4)
    sign = 1.0 if round(t0 / 50.0) % 2 == 0 else -1.0
    assert v[0] == -sign
    assert v[-1] == sign
    assert np.all(np.abs(v) <= 1.0 + 1e-12)


def test_identification_input_is_seven_sin_t():
    source = Sine(amplitude=(7.0, 0.0), omega=1.0)
    for t in (0.0, 0.3, 2.0, 100.0):
        assert source.values(t) == pytest.approx((7.0 * math.sin(t), 0.0), abs=1e-15)
    assert source.names == ("value[1]", "value[2]")


def test_make_source_names_bad_keys():
    with pytest.raises(ScenarioError, match=r"sources.ref.perod: unknown key"):
        make_source({"type": "reference", "perod": 3}, "sources.ref")
    with pytest.raises(ScenarioError, match=r"sources.ref.type"):
        make_source({"type": "triangle"}, "sources.ref")
    with pytest.raises(ScenarioError, match=r"sources.ref.period: must be > 0"):
        make_source({"type": "reference", "period": -1.0}, "sources.ref")


def test_joint_trajectory_starts_at_rest_on_its_centre_and_has_exact_derivatives():
    from cosim.sources import JointTrajectory, make_source

    source = make_source(
        {"type": "joint_trajectory", "centre": [0.1, -1.2, 1.4], "amplitude": [0.6, 0.4, 0.5],
         "omega": [0.5, 0.4, 0.6], "phase": 0.3, "ramp": 2.0}, "sources.reference"
    )  # fmt: skip
    assert isinstance(source, JointTrajectory)
    assert source.names[:3] == ("theta[1]", "theta[2]", "theta[3]")
    start = source.values(0.0)
    assert start[:3] == (0.1, -1.2, 1.4)
    assert start[3:] == (0.0,) * 6  # at rest, no acceleration
    h = 1e-5
    for t in (0.7, 1.9, 2.3, 5.3):  # inside the ramp and after it
        before, now, after = (np.array(source.values(t + d)) for d in (-h, 0.0, h))
        np.testing.assert_allclose(now[3:6], (after[:3] - before[:3]) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(now[6:], (after[3:6] - before[3:6]) / (2 * h), atol=1e-6)
    # θ̈* stays continuous where the ramp ends (the quintic step's second derivative is 0 there)
    end = [np.array(source.values(2.0 + d)) for d in (-1e-9, 1e-9)]
    np.testing.assert_allclose(end[0], end[1], atol=1e-7)


def test_joint_trajectory_settings_are_checked_by_name():
    from cosim.errors import ScenarioError
    from cosim.sources import make_source

    with pytest.raises(ScenarioError, match=r"sources\.reference\.amplitude"):
        make_source({"type": "joint_trajectory", "centre": [0, 0], "amplitude": [1, 2, 3]},
                    "sources.reference")  # fmt: skip
    with pytest.raises(ScenarioError, match=r"sources\.reference\.ramp"):
        make_source({"type": "joint_trajectory", "ramp": -1.0}, "sources.reference")
