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
