"""The serial-arm dynamics in C (RNEA, CRBA, Cholesky) against Pinocchio, and the URDF reader.

Pinocchio reads the same URDF files itself (its own parser and its own merging of fixed joints)
and computes M (CRBA), G and q̈ (ABA); friction and the payload are not in its model, so they are
added from their definitions (the friction to the torque, the payload to the last link's
inertia). The paper's two-link arm as a URDF must reproduce the hand-written TwoLinkRobot's
dynamics (plant_models.dynamics, its Python twin).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from plant_models import dynamics
from plant_models.parameters import RobotParameters
from plant_models.serial_arm import ROBOTS, SerialArm, SerialArmError
from plant_models.urdf import UrdfError, parse_urdf, read_urdf, rpy_from_matrix, rpy_matrix

ARMS = ("ur5", "panda", "two_link")
TOLERANCE = 1e-10  # relative to the largest entry, as the issue asks
PAYLOAD = (3.0, np.array([0.02, -0.01, 0.08]))  # kg, m in the last link's frame


def pinocchio_model(name: str, payload: tuple[float, np.ndarray] | None = None):
    model = pin.buildModelFromUrdf(str(ROBOTS / f"{name}.urdf"))
    if payload is not None:
        mass, com = payload
        last = model.njoints - 1
        model.inertias[last] = model.inertias[last] + pin.Inertia(mass, com, np.zeros((3, 3)))
    return model


def configuration(model, q: np.ndarray) -> np.ndarray:
    """Pinocchio's q: continuous joints take (cos, sin)."""
    parts = []
    for joint, angle in zip(list(model.joints)[1:], q, strict=True):
        parts += [math.cos(angle), math.sin(angle)] if joint.nq == 2 else [angle]
    return np.array(parts)


def random_states(n: int, seed: int, count: int = 50):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-math.pi, math.pi, n), rng.uniform(-3, 3, n), rng.uniform(-40, 40, n)


def relative(actual: np.ndarray, expected: np.ndarray) -> float:
    return float(np.max(np.abs(actual - expected)) / np.max(np.abs(expected)))


@pytest.mark.parametrize("payload", [None, PAYLOAD], ids=["no payload", "payload"])
@pytest.mark.parametrize("name", ARMS)
def test_mass_matrix_gravity_and_forward_dynamics_match_pinocchio(name, payload):
    chain = read_urdf(ROBOTS / f"{name}.urdf")
    arm = SerialArm(chain, **({} if payload is None else {"payload_mass": payload[0],
                                                          "payload_com": payload[1]}))  # fmt: skip
    model = pinocchio_model(name, payload)
    data = model.createData()
    assert model.nv == chain.n
    worst = {"M": 0.0, "G": 0.0, "qdd": 0.0, "energy": 0.0}
    for q, qd, tau in random_states(chain.n, seed=len(name)):
        pq = configuration(model, q)
        mass = pin.crba(model, data, pq)
        mass = np.triu(mass) + np.triu(mass, 1).T
        worst["M"] = max(worst["M"], relative(arm.mass_matrix(q), mass))
        gravity = pin.computeGeneralizedGravity(model, data, pq)
        worst["G"] = max(worst["G"], relative(arm.gravity_torque(q), gravity))
        expected = pin.aba(model, data, pq, qd, tau - arm.friction(qd))
        worst["qdd"] = max(worst["qdd"], relative(arm.forward_dynamics(q, qd, tau), expected))
        energy = pin.computeKineticEnergy(model, data, pq, qd) + pin.computePotentialEnergy(
            model, data, pq
        )
        worst["energy"] = max(worst["energy"], abs(arm.energy(q, qd) - energy) / abs(energy))
    assert max(worst.values()) < TOLERANCE, worst


def test_the_ur5_has_the_numbers_that_make_it_hard():
    """The figures the arm issue quotes, measured here with our own code."""
    chain = read_urdf(ROBOTS / "ur5.urdf")
    arm = SerialArm(chain)
    eigenvalues = np.linalg.eigvalsh(arm.mass_matrix(np.zeros(6)))
    assert eigenvalues[0] == pytest.approx(0.016, abs=1e-3)
    assert eigenvalues[-1] == pytest.approx(4.6, abs=0.05)
    assert abs(arm.gravity_torque(np.zeros(6))[1]) == pytest.approx(59.2, abs=0.1)
    assert chain.effort.tolist() == [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    panda = read_urdf(ROBOTS / "panda.urdf")
    assert panda.n == 7
    assert panda.effort.tolist() == [87.0] * 4 + [12.0] * 3


def test_the_two_link_urdf_is_the_papers_robot():
    """The generic code on the two-link URDF gives TwoLinkRobot's θ̈ (before the change)."""
    chain = read_urdf(ROBOTS / "two_link.urdf")
    params = RobotParameters(t_change=math.inf)
    arm = SerialArm(chain, gravity=params.g, friction_smoothing=params.eps)
    for q, qd, tau in random_states(2, seed=12):
        expected = dynamics.forward_dynamics(q, qd, tau, 0.0, params)
        np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), expected, rtol=1e-12,
                                   atol=1e-12 * np.max(np.abs(expected)))  # fmt: skip
        np.testing.assert_allclose(
            arm.mass_matrix(q), dynamics.mass_matrix(q, params.m, params.l, params.r), atol=1e-14
        )


def energy_drift(arm: SerialArm, h: float, t_end: float = 1.0) -> float:
    """Relative energy change over ``t_end`` of RK4 at step ``h``, no torque (UR5 state)."""
    zero = np.zeros(arm.n)
    q, qd = np.array([0.3, -1.2, 1.5, -0.4, 0.9, 0.1]), np.array([0.5, -0.3, 0.8, 1.0, -1.2, 2.0])

    def f(y):
        return np.concatenate([y[6:], arm.forward_dynamics(y[:6], y[6:], zero)])

    y = np.concatenate([q, qd])
    for _ in range(round(t_end / h)):
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.max(np.abs(y[6:] - qd)) > 0.1  # it really moved
    e0 = arm.energy(q, qd)
    return abs(arm.energy(y[:6], y[6:]) - e0) / abs(e0)


def test_energy_is_conserved_without_friction_or_torque():
    """dE/dt = q̇ᵀ(τ − F) = 0: what RK4 loses is its own O(h⁴) error, not the dynamics'.

    Measured on the UR5 over 1 s: 2.6e-9 of E at 1 ms; halving h divides it by about 2⁴."""
    chain = read_urdf(ROBOTS / "ur5.urdf")
    assert not np.any(chain.damping)
    assert not np.any(chain.friction)
    arm = SerialArm(chain)
    coarse, fine = energy_drift(arm, 1e-3), energy_drift(arm, 5e-4)
    assert coarse < 1e-8
    assert 10.0 < coarse / fine < 24.0, (coarse, fine)


# ------------------------------------------------------------------------------- the reader


def test_fixed_joints_are_merged_exactly():
    """Link 2 cut in two halves joined by a turned fixed joint is the same body."""
    base = (ROBOTS / "two_link.urdf").read_text()
    half = 1.53 / 2.0
    cut = base.replace(
        "</robot>",
        f"""  <joint name="cut" type="fixed">
    <parent link="link2"/>
    <child link="link2b"/>
    <origin xyz="0.2 0.01 0" rpy="0.3 -0.2 1.1"/>
  </joint>
  <link name="link2b">
    <inertial>
      <origin xyz="0.05 0 0.02" rpy="0.1 0.2 0.3"/>
      <mass value="{half}"/>
      <inertia ixx="0.002" ixy="0.0001" ixz="0" iyy="0.003" iyz="0" izz="0.004"/>
    </inertial>
  </link>
</robot>""",
    )
    chain = parse_urdf(cut)
    assert chain.n == 2
    assert chain.mass[1] == pytest.approx(1.53 + half)
    model = pin.buildModelFromXML(cut)
    data = model.createData()
    arm = SerialArm(chain)
    for q, qd, tau in random_states(2, seed=3, count=10):
        pq = configuration(model, q)
        expected = pin.aba(model, data, pq, qd, tau - arm.friction(qd))
        assert relative(arm.forward_dynamics(q, qd, tau), expected) < TOLERANCE


def test_rpy_round_trips_including_gimbal_lock():
    rng = np.random.default_rng(0)
    for rpy in [*rng.uniform(-3, 3, (50, 3)), [0.4, math.pi / 2, 0.0], [0.0, -math.pi / 2, 0.0]]:
        rotation = rpy_matrix(np.array(rpy))
        np.testing.assert_allclose(rpy_matrix(rpy_from_matrix(rotation)), rotation, atol=1e-14)


ONE_LINK = """<robot name="r">
  <link name="base"/>
  <joint name="j1" type="{kind}">
    <parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit effort="1" lower="-1" upper="1" velocity="1"/>
  </joint>
  <link name="l1">{inertial}</link>
  {extra}
</robot>"""
INERTIAL = '<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1"/></inertial>'
MOVING_CHILD = (
    """<joint name="j{i}" type="revolute">
    <parent link="{parent}"/><child link="{child}"/>
    <axis xyz="0 0 1"/><limit effort="1" lower="-1" upper="1" velocity="1"/>
  </joint>
  <link name="{child}">"""
    + INERTIAL
    + "</link>"
)


def one_link(kind: str = "revolute", inertial: str = INERTIAL, extra: str = "") -> str:
    return ONE_LINK.format(kind=kind, inertial=inertial, extra=extra)


BRANCH = MOVING_CHILD.format(i=2, parent="l1", child="a") + MOVING_CHILD.format(
    i=3, parent="l1", child="b"
)
LOOP = (  # a second joint whose child is l1 again
    MOVING_CHILD.format(i=2, parent="l1", child="a")
    .replace('<link name="a">' + INERTIAL + "</link>", "")
    .replace('child link="a"', 'child link="l1"')
)
UNHONOURED = [
    (one_link("prismatic"), "joint 'j1' is a prismatic"),
    (one_link("floating"), "floating"),
    (one_link("planar"), "planar"),
    (one_link(inertial=""), "link 'l1' (moved by 'j1') has no <inertial>"),
    (one_link(extra=BRANCH), "branching"),
    (one_link(extra=LOOP), "closed loop"),
    (one_link(extra='<link name="other"/>'), "one root link"),
    (one_link("fixed"), "nothing moves"),
    ("<robot name='r'><link name='a'>", "not readable XML"),
    ("<sdf/>", "not <robot>"),
]


@pytest.mark.parametrize(("text", "named"), UNHONOURED, ids=[n for _, n in UNHONOURED])
def test_what_the_plant_cannot_honour_is_a_one_line_error_naming_it(text, named):
    with pytest.raises(UrdfError) as info:
        parse_urdf(text)
    assert named in str(info.value)
    assert "\n" not in str(info.value)


def test_bad_numbers_are_refused_by_the_c_code_naming_the_link():
    chain = read_urdf(ROBOTS / "two_link.urdf")
    bad = np.array(chain.inertia)
    bad[1, 0] = -1.0  # ixx < 0
    import dataclasses

    with pytest.raises(SerialArmError, match="link 2: inertia is not positive semi-definite"):
        SerialArm(dataclasses.replace(chain, inertia=bad))
    with pytest.raises(SerialArmError, match="payload_mass"):
        SerialArm(chain, payload_mass=-1.0)


SANITIZER_DRIVER = r"""
#include <math.h>
#include <stdio.h>
#include "serial_arm.h"
#define N %(n)d
%(arrays)s
int main(void) {
    serial_arm_parameters p = {N, xyz, rpy, axis, mass, com, inertia, damping, friction,
                               0.05, 9.81, 2.0, payload};
    serial_arm_model model;
    char message[128];
    double q[N], qd[N], qdd[N], tau[N], m[N * N], work[N * N + 2 * N];
    int i, k;
    if (serial_arm_configure(&model, &p, message, sizeof message)) return 1;
    for (k = 0; k < 100; ++k) {
        for (i = 0; i < N; ++i) q[i] = sin(k + i), qd[i] = cos(2 * k + i), tau[i] = sin(k * i);
        if (serial_arm_forward_dynamics(&model, q, qd, tau, qdd, work)) return 2;
        serial_arm_mass_matrix(&model, q, m);
        serial_arm_inverse_dynamics(&model, q, qd, qdd, 1.0, tau);
        if (!isfinite(serial_arm_energy(&model, q, qd))) return 3;
    }
    p.n = 0;
    if (serial_arm_configure(&model, &p, message, sizeof message) == 0) return 4;
    p.n = 33;
    if (serial_arm_configure(&model, &p, message, sizeof message) == 0) return 5;
    if (serial_arm_configure(NULL, &p, message, sizeof message) == 0) return 6;
    return 0;
}
"""


@pytest.mark.timeout(300)
def test_the_c_dynamics_are_clean_under_address_and_undefined_behaviour_sanitizers(tmp_path):
    import shutil
    import subprocess

    from plant_models.serial_arm import CSRC

    chain = read_urdf(ROBOTS / "panda.urdf")

    def c_array(name: str, values: np.ndarray) -> str:
        numbers = ", ".join(repr(float(v)) for v in values.ravel())
        return f"static const double {name}[] = {{{numbers}}};"

    fields = {
        "xyz": chain.origin_xyz, "rpy": chain.origin_rpy, "axis": chain.axis, "mass": chain.mass,
        "com": chain.com, "inertia": chain.inertia, "damping": chain.damping,
        "friction": chain.friction, "payload": np.array([0.0, 0.0, 0.1]),
    }  # fmt: skip
    arrays = "\n".join(c_array(name, values) for name, values in fields.items())
    (tmp_path / "driver.c").write_text(SANITIZER_DRIVER % {"arrays": arrays, "n": chain.n})
    for name in ("serial_arm.c", "serial_arm.h"):
        shutil.copy(CSRC / name, tmp_path / name)
    compiler = shutil.which("cc") or shutil.which("gcc")
    flags = ["-std=c99", "-g", "-O1", "-Wall", "-Wextra", "-Werror", "-fsanitize=address,undefined",
             "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]  # fmt: skip
    built = subprocess.run(
        [compiler, *flags, "-o", "driver", "driver.c", "serial_arm.c", "-lm"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert built.returncode == 0, built.stderr
    done = subprocess.run(
        [str(tmp_path / "driver")], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
