"""The serial-arm plant FMU built from a URDF: its dynamics, its integration, its FMI behaviour.

The FMU's θ̈ is held against the C dynamics' binding (itself held against Pinocchio in
test_serial_arm.py) and against Pinocchio directly; its RK4 steps against the same RK4 written
here; the two-link URDF's FMU against the hand-written TwoLinkRobot.fmu over a closed loop.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

import build_fmu
from plant_models.serial_arm import ROBOTS, SerialArm
from plant_models.urdf import read_urdf

ARMS = ("ur5", "panda", "two_link")


@pytest.fixture(scope="module")
def arm_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``build_fmu.py --plant`` for the three shipped URDFs (as a user runs it)."""
    dist = tmp_path_factory.mktemp("dist-arms")
    argv = ["--dist", str(dist)]
    for name in ARMS:
        argv += ["--plant", str(ROBOTS / f"{name}.urdf")]
    assert build_fmu.main(argv) == 0
    return {name: dist / f"{name}.fmu" for name in ARMS}


class Arm:
    """One instance of an arm FMU through fmpy, by variable name."""

    def __init__(self, fmu: Path) -> None:
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.n = sum(1 for v in self.md.modelVariables if v.name.startswith("tau["))
        self.messages: list[str] = []
        self.slave = FMU2Slave(
            guid=self.md.guid, unzipDirectory=extract(str(fmu)),
            modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="arm",
        )  # fmt: skip
        self.slave.instantiate(loggingOn=False)

    def names(self, base: str) -> list[str]:
        return [f"{base}[{i + 1}]" for i in range(self.n)]

    def vector(self, base: str) -> np.ndarray:
        return np.array(self.slave.getReal([self.vr[k] for k in self.names(base)]))

    def set(self, values: dict[str, float]) -> None:
        self.slave.setReal([self.vr[k] for k in values], [float(v) for v in values.values()])

    def start(self, q, qd, tau, parameters: dict[str, float] | None = None) -> None:
        self.slave.setupExperiment(startTime=0.0)
        self.set(dict(zip(self.names("theta0"), q, strict=True)))
        self.set(dict(zip(self.names("dtheta0"), qd, strict=True)))
        self.set(dict(zip(self.names("tau"), tau, strict=True)) | (parameters or {}))
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def no_limits(arm: Arm) -> dict[str, float]:
    return dict.fromkeys(arm.names("torque_limit"), 0.0)


@pytest.mark.parametrize("name", ARMS)
def test_fmu_acceleration_matches_pinocchio_at_random_states(arm_fmus, name):
    chain = read_urdf(ROBOTS / f"{name}.urdf")
    binding = SerialArm(chain)
    model = pin.buildModelFromUrdf(str(ROBOTS / f"{name}.urdf"))
    data = model.createData()
    rng = np.random.default_rng(7)
    for _ in range(10):
        q, qd = rng.uniform(-math.pi, math.pi, chain.n), rng.uniform(-2, 2, chain.n)
        tau = rng.uniform(-10, 10, chain.n)
        arm = Arm(arm_fmus[name])
        arm.start(q, qd, tau, no_limits(arm))
        got = arm.vector("ddtheta")
        pq = np.concatenate([[math.cos(a), math.sin(a)] for a in q]) if model.nq > model.nv else q
        expected = pin.aba(model, data, pq, qd, tau - binding.friction(qd))
        assert np.max(np.abs(got - expected)) <= 1e-10 * np.max(np.abs(expected))
        np.testing.assert_array_equal(arm.vector("theta"), q)
        assert arm.slave.getReal([arm.vr["energy"]])[0] == pytest.approx(
            binding.energy(q, qd), rel=1e-13
        )
        arm.close()


def rk4_reference(binding: SerialArm, x: np.ndarray, tau: np.ndarray, h: float) -> np.ndarray:
    n = binding.n

    def f(y):
        return np.concatenate([y[n:], binding.forward_dynamics(y[:n], y[n:], tau)])

    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_fmu_steps_are_rk4_of_the_dynamics_with_the_payload_change(arm_fmus):
    """10 ms steps, h_internal = 1 ms, a 3 kg payload picked up at t = 0.05 s (mid-step)."""
    chain = read_urdf(ROBOTS / "ur5.urdf")
    payload = {"payload_mass_after": 3.0, "payload_com_after[3]": 0.1, "t_change": 0.05}
    before, after = SerialArm(chain), SerialArm(chain, payload_mass=3.0, payload_com=(0, 0, 0.1))
    arm = Arm(arm_fmus["ur5"])
    q0, tau = np.array([0.2, -1.0, 1.2, 0.3, -0.4, 0.5]), np.array([5.0, 60.0, 20.0, 1.0, 0, 0])
    arm.start(q0, np.zeros(6), tau, payload)
    x, t = np.concatenate([q0, np.zeros(6)]), 0.0
    for _ in range(10):
        arm.slave.doStep(t, 0.01)
        for _ in range(10):
            x = rk4_reference(before if t < 0.05 - 1e-12 else after, x, tau, 1e-3)
            t += 1e-3
        got = np.concatenate([arm.vector("theta"), arm.vector("dtheta")])
        np.testing.assert_allclose(got, x, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(x))))
    # after the change the FMU's θ̈ is the heavier arm's
    expected = after.forward_dynamics(x[:6], x[6:], tau)
    np.testing.assert_allclose(arm.vector("ddtheta"), expected, rtol=1e-12, atol=1e-12)
    arm.close()


def test_the_two_link_urdf_fmu_follows_twolinkrobot_fmu_in_a_closed_loop(arm_fmus, plant_fmu):
    """PD 10/5 at 5 ms for 5 s on both plants (no change, no disturbance): the same run."""
    generic = Arm(arm_fmus["two_link"])
    generic.start([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], no_limits(generic))
    md = read_model_description(str(plant_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    robot = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(plant_fmu)),
                      modelIdentifier="TwoLinkRobot", instanceName="robot")  # fmt: skip
    robot.instantiate(loggingOn=False)
    robot.setupExperiment(startTime=0.0)
    robot.setReal([vr["t_change"], vr["D"]], [math.inf, 0.0])
    robot.enterInitializationMode()
    robot.exitInitializationMode()
    names = ["theta[1]", "theta[2]", "dtheta[1]", "dtheta[2]"]
    reference, h = np.array([1.0, -0.5]), 0.005
    worst = 0.0
    for k in range(1000):
        states = []
        for slave, refs in ((generic.slave, generic.vr), (robot, vr)):
            y = np.array(slave.getReal([refs[n] for n in names]))
            tau = -10.0 * (y[:2] - reference) - 5.0 * y[2:]
            slave.setReal([refs["tau[1]"], refs["tau[2]"]], list(tau))
            slave.doStep(k * h, h)
            states.append(np.array(slave.getReal([refs[n] for n in names])))
        worst = max(worst, float(np.max(np.abs(states[0] - states[1]))))
    assert worst < 1e-9, worst
    assert np.max(np.abs(states[1][:2])) > 0.1  # the loop moved the arm (PD leaves its sag)
    generic.close()
    robot.terminate()
    robot.freeInstance()


def test_the_torque_is_clipped_at_each_joints_urdf_effort_by_default(arm_fmus):
    arm = Arm(arm_fmus["ur5"])
    limits = arm.vector("torque_limit")
    np.testing.assert_array_equal(limits, [150, 150, 150, 28, 28, 28])
    q = np.zeros(6)
    arm.start(q, q, np.full(6, 1000.0))
    clipped = arm.vector("ddtheta")
    arm.close()
    binding = SerialArm(read_urdf(ROBOTS / "ur5.urdf"))
    np.testing.assert_allclose(clipped, binding.forward_dynamics(q, q, limits), rtol=1e-12)


def test_inconsistent_parameters_are_an_fmi_error_naming_them(arm_fmus):
    arm = Arm(arm_fmus["ur5"])
    arm.slave.setupExperiment(startTime=0.0)
    arm.set({"inertia[2,1]": -1.0})  # ixx < 0: finite, but not a physical inertia
    arm.slave.enterInitializationMode()
    with pytest.raises(FMICallException):
        arm.slave.exitInitializationMode()
    arm.slave.freeInstance()


def test_an_arm_fmu_runs_in_plain_fmpy(arm_fmus, tmp_path):
    from fmpy import simulate_fmu

    fmu = tmp_path / "panda.fmu"
    shutil.copy(arm_fmus["panda"], fmu)
    result = simulate_fmu(str(fmu), stop_time=0.5, output_interval=0.001)
    assert np.all(np.isfinite(result["theta[7]"]))
    assert abs(result["theta[2]"][-1]) > 1e-3  # the unheld arm falls under gravity


@pytest.mark.timeout(600)
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_the_arm_fmu_passes_the_strict_gate(arm_fmus, name):
    from cosim.validation import Options, validate_fmu

    report = validate_fmu(arm_fmus[name], options=Options(policy="strict"), jobs=2)
    assert [f"{r.name}: {r.detail}" for r in report.results if not r.passed] == []
