# ruff: noqa: E741  (``l`` is the paper's symbol for the link lengths)
"""RobotParameters validation and properties of the twin's model derived from theory."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from plant_models import dynamics
from plant_models.parameters import RobotParameters


def test_defaults_are_the_papers_values():
    p = RobotParameters()
    assert p.m == (1.53, 1.53)
    assert p.l == (0.365, 0.365)
    assert p.r == (0.1, 0.1)
    assert p.v == (0.4, 0.4)
    assert p.k == (0.8, 0.8)
    assert p.t_change == 480.0
    assert p.m_after == (3.5, 3.5)
    assert p.l_after == (0.5, 0.5)
    assert p.torque_limit == 0.0  # no limit (0 or inf mean none; 0 is the finite default)
    assert p.noise_std == 0.0


@pytest.mark.parametrize(
    ("field", "value", "name"),
    [("m", (1.0, -1.0), "m[2]"), ("l", (0.0, 1.0), "l[1]"), ("eps", 0.0, "eps"),
     ("h_internal", -1e-3, "h_internal"), ("torque_limit", math.nan, "torque_limit"),
     ("m_after", (math.inf, 1.0), "m_after[1]"), ("noise_std", -0.1, "noise_std")],
)  # fmt: skip
def test_invalid_values_raise_naming_the_field(field, value, name):
    with pytest.raises(ValueError, match="^" + re.escape(name) + ":"):
        RobotParameters(**{field: value})
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(RobotParameters(), **{field: value})


def test_pairs_must_have_two_values():
    with pytest.raises(ValueError, match=r"^r: expected two values"):
        RobotParameters(r=(0.1, 0.1, 0.1))


def test_cylinder_inertia_reduces_to_textbook_cases():
    """M22 is link 2's inertia about joint 2: m(3r² + l²)/12 + m(l/2)² = m(r²/4 + l²/3);
    a thin rod (r = 0) gives m l²/3. A single link (m1 → 0 elsewhere) checks M11 likewise."""
    m, l, r = (2.0, 3.0), (0.5, 0.8), (0.1, 0.05)
    mass = dynamics.mass_matrix((0.3, 0.0), m, l, r)
    assert mass[1, 1] == pytest.approx(m[1] * (r[1] ** 2 / 4 + l[1] ** 2 / 3))
    rod = dynamics.mass_matrix((0.0, math.pi / 2), (1.0, 1e-12), (2.0, 1.0), (0.0, 0.0))
    assert rod[0, 0] == pytest.approx(4.0 / 3.0)


def test_mass_matrix_is_symmetric_positive_definite():
    rng = np.random.default_rng(1)
    for _ in range(20):
        mass = dynamics.mass_matrix(rng.uniform(-4, 4, 2), (1.53, 1.53), (0.365, 0.365), (0.1, 0.1))
        assert mass[0, 1] == mass[1, 0]
        assert np.all(np.linalg.eigvalsh(mass) > 0)


def test_gravity_is_the_gradient_of_the_potential_energy():
    m, l, r, g = (1.53, 2.0), (0.365, 0.4), (0.1, 0.1), 9.81
    theta = np.array([0.4, -1.2])
    step = 1e-6
    for i in range(2):
        e = np.zeros(2)
        e[i] = step
        gradient = (
            dynamics.mechanical_energy(theta + e, (0, 0), m, l, r, g)
            - dynamics.mechanical_energy(theta - e, (0, 0), m, l, r, g)
        ) / (2 * step)
        assert dynamics.gravity_torque(theta, m, l, g)[i] == pytest.approx(gradient, rel=1e-8)


def test_friction_is_viscous_plus_smoothed_coulomb():
    f = dynamics.friction_torque((0.3, -5.0), (0.4, 0.4), (0.8, 0.8), 0.05)
    assert f[0] == pytest.approx(0.4 * 0.3 + 0.8 * math.tanh(6.0))
    assert f[1] == pytest.approx(-0.4 * 5.0 - 0.8, rel=1e-12)  # tanh(-100) = -1


def test_positive_torque_accelerates_the_joint():
    """The paper's (81) prints +u inside −M⁻¹[…]; the torque must accelerate the joint."""
    p = RobotParameters(g=0.0)
    zero = dynamics.forward_dynamics((0, 0), (0, 0), (0, 0), 0.0, p)
    push = dynamics.forward_dynamics((0, 0), (0, 0), (0, 1.0), 0.0, p)
    assert push[1] - zero[1] > 0
