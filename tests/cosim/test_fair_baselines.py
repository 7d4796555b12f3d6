"""The fair baselines of the velocity-level ablation: the model-based PD (PD 10/5 + gravity
compensation from the nominal arm) at the neurocontroller's step and torque limit, and the
noisy-sensor twins of (43) and (47)."""

from __future__ import annotations

import json
import math
import shutil

import pytest

from cosim.cli import DEMO_SCENARIOS, main
from cosim.scenario import load_scenario
from cosim.study.ablation import MODEL_BASED, NOISY


def _parameters(name: str) -> dict:
    return {c.name: dict(c.parameters) for c in load_scenario(name).system.components}


def _per_joint(value, n: int = 2) -> list[float]:
    return [float(v) for v in value] if isinstance(value, list) else [float(value)] * n


def test_the_model_based_pd_runs_at_the_neurocontrollers_step_and_torque_limit():
    model, neuro = load_scenario("pd_gravity_velocity"), load_scenario("velocity")
    assert model.simulation.step_size == neuro.simulation.step_size == 0.001
    assert model.simulation.stop_time == neuro.simulation.stop_time
    mine, theirs = _parameters("pd_gravity_velocity"), _parameters("velocity")
    assert _per_joint(mine["controller"]["torque_limit"]) == [50.0, 50.0]
    assert _per_joint(theirs["controller"]["torque_limit"]) == [50.0, 50.0]
    controller = next(c for c in model.system.components if c.name == "controller")
    assert controller.fmu.name == "two_link_baseline.fmu"
    assert mine["controller"]["law"] == 0  # PD with gravity compensation
    # the gains of PD 10/5 (87): the gravity term is the only difference
    gains = _parameters("pd_b")["controller"]
    assert mine["controller"]["kp"] == [gains["kp"][i][i] for i in range(2)] == [10.0, 10.0]
    assert mine["controller"]["kd"] == [gains["kd"][i][i] for i in range(2)] == [5.0, 5.0]
    assert mine["plant"] == theirs["plant"]  # the same robot, change and disturbance
    assert model.data["sources"] == neuro.data["sources"]  # the same smoothed reference
    assert model.report["variant"] == MODEL_BASED
    assert "pd_gravity_velocity" in DEMO_SCENARIOS


@pytest.mark.parametrize(("noisy", "clean"), [("velocity_noisy", "velocity"),
                                              ("velocity_b_noisy", "velocity_b")])  # fmt: skip
def test_a_noisy_variant_differs_from_its_clean_twin_only_in_the_sensor_noise(noisy, clean):
    mine, theirs = _parameters(noisy), _parameters(clean)
    assert mine["plant"].pop("noise_std") == 0.001
    assert "noise_std" not in theirs["plant"]
    assert mine == theirs
    a, b = load_scenario(noisy), load_scenario(clean)
    assert a.simulation == b.simulation
    assert a.report["variant"] == NOISY
    assert a.report["compensator"] == b.report["compensator"]
    assert noisy in DEMO_SCENARIOS


@pytest.mark.timeout(300)
def test_run_builds_the_model_based_fmu_and_it_holds_the_arm_against_gravity(
    plant_fmu, tmp_path, capsys
):
    """At rest on a constant θ* = (3, 0) rad the gravity term is the whole torque: joint 1
    carries (m1·lc1 + m2·l1 + m2·lc2)·g·|cos 3| = 1.53·(0.1825 + 0.365 + 0.1825)·9.81·0.98999
    = 10.85 N·m on the paper's arm, and the error stays at rounding level (PD 10/5 without the
    term sags by more than 0.5 rad there)."""
    dist = tmp_path / "dist"
    dist.mkdir()
    shutil.copy(plant_fmu, dist / "TwoLinkRobot.fmu")
    hold = ["--set", "sources.reference.amplitude=0.0", "--set", "plant.theta0=[3.0, 0.0]"]
    argv = ["run", "pd_gravity_velocity", "--dist", str(dist), "--out", str(tmp_path / "out"),
            "--stop-time", "2", "--no-progress", *hold]  # fmt: skip
    assert main(argv) == 0
    assert "building" in capsys.readouterr().out
    assert (dist / "two_link_baseline.fmu").is_file()
    metrics = json.loads((tmp_path / "out" / "pd_gravity_velocity.json").read_text())["metrics"]
    g1 = 1.53 * (0.1825 + 0.365 + 0.1825) * 9.81 * abs(math.cos(3.0))
    assert metrics["max_abs_torque"] == pytest.approx(g1, rel=1e-6)
    assert metrics["rms_theta1_before"] < 1e-9
    assert metrics["rms_theta2_before"] < 1e-9
