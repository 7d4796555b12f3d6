"""The 6-joint arm experiment end to end: the n = 6 native controller on the UR5 plant FMU.

Both FMUs are built as a user builds them (``build_fmu.py --n 6 --preset velocity --only
native --plant ur5.urdf``); the scenarios are the shipped ``ur5_*`` files, run across the
payload change at t = 20 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.runner import run_scenario
from cosim.scenario import load_scenario
from plant_models.serial_arm import ROBOTS

UR5_LIMITS = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])


@pytest.fixture(scope="module")
def ur5_dist(arm_dist) -> Path:
    return arm_dist("ur5")


def _run(name: str, dist: Path):
    record = run_scenario(load_scenario(name, dist=dist), keep_result=True)
    assert not record.outcome.diverged, record.outcome.reason
    return record


@pytest.mark.timeout(600)
def test_the_exact_compensator_tracks_every_ur5_joint_through_the_payload_change(ur5_dist):
    record = _run("ur5_exact", ur5_dist)
    for joint in range(1, 7):
        assert record.metrics[f"rms_theta{joint}_before"] < 0.05, joint
        assert record.metrics[f"rms_theta{joint}_after"] < 0.05, joint
    result = record.outcome.result
    torque = np.column_stack([result[f"controller.u[{i}]"] for i in range(1, 7)])
    assert np.all(np.abs(torque) <= UR5_LIMITS)  # no joint above its own effort limit
    assert np.abs(torque[:, 1]).max() > 28.0  # the shoulder needs more than the wrist's limit


@pytest.mark.timeout(600)
def test_learning_is_what_makes_the_sliding_mode_compensator_work_on_the_ur5(ur5_dist):
    """With W2⁰ = I (the two-link preset's) far below the UR5's M⁻¹, frozen weights leave
    the shoulder off by radians; learning brings it about ten times closer (measured over the
    20 s after the change: 0.23 against 2.3 rad)."""
    on = _run("ur5_sliding", ur5_dist)
    frozen = _run("ur5_sliding_frozen", ur5_dist)
    assert frozen.metrics["rms_theta2_after"] > 1.0
    assert on.metrics["rms_theta2_after"] < 0.3 * frozen.metrics["rms_theta2_after"]


@pytest.mark.timeout(900)
def test_the_report_section_on_the_arm_has_its_table_figures_and_verdict(ur5_dist, tmp_path):
    from cosim.study.arm_report import ARM_SCENARIOS, arm_section, run_arm_scenarios

    results, figures = tmp_path / "arm", tmp_path / "figures"
    figures.mkdir()
    assert run_arm_scenarios(ur5_dist, results) == 0
    lines = arm_section(results, figures)
    text = "\n".join(lines)
    assert lines[0] == "## A 6-joint arm"
    table = [line for line in lines if line.startswith("| ") and "RMS" not in line]
    assert len(table) == len(ARM_SCENARIOS)  # every run has its row
    assert "**Verdict.**" in text
    assert (figures / "arm_best.png").is_file()
    assert (figures / "arm_worst.png").is_file()
    assert arm_section(tmp_path / "nothing", figures) == []  # no arm runs: no empty section


@pytest.mark.timeout(600)
def test_design_probes_the_plant_through_fmi_and_its_proposal_tracks(ur5_dist, tmp_path):
    """M(q)⁻¹ and G(q) from the FMU's ddtheta at rest equal the dynamics' own; the proposed
    W2⁰ follows the two-link ratio 60/65·λmax(M⁻¹); the exact compensator with it tracks."""
    from cosim.cli import main
    from cosim.design import probe_plant, propose
    from plant_models.serial_arm import SerialArm
    from plant_models.urdf import read_urdf

    probe = probe_plant(ur5_dist / "ur5.fmu", poses=8, seed=3)
    arm = SerialArm(read_urdf(ROBOTS / "ur5.urdf"))
    for q, inverse, gravity in zip(probe.poses, probe.inverse_inertia, probe.gravity, strict=True):
        expected = np.linalg.inv(arm.mass_matrix(q))
        np.testing.assert_allclose(inverse, expected, rtol=0, atol=1e-9 * np.abs(expected).max())
        np.testing.assert_allclose(gravity, arm.gravity_torque(q), rtol=0, atol=1e-8)
    design = propose(probe)
    assert design.w2_scale == pytest.approx(60.0 / 65.0 * design.lambda_max, rel=0.05)
    assert design.r < design.w2_scale  # r < σmin(W2⁰): W2 stays invertible (16)
    np.testing.assert_array_equal(design.torque_limit, UR5_LIMITS)
    base = tmp_path / "design_ur5.toml"
    assert main(["design", str(ur5_dist / "ur5.fmu"), "--poses", "8", "--out", str(base)]) == 0
    scenario = tmp_path / "ur5_designed.toml"  # the UR5 experiment with the proposal on top
    scenario.write_text('extends = "ur5_exact"\n' + base.read_text())
    record = run_scenario(load_scenario(scenario, dist=ur5_dist))
    assert not record.outcome.diverged
    for joint in range(1, 7):
        assert record.metrics[f"rms_theta{joint}_after"] < 0.05, joint


@pytest.mark.timeout(900)
def test_the_seven_joint_panda_is_tracked_with_the_designed_weights(arm_dist):
    """The other arm: n = 7, W2⁰ and r as `neurofmu design` proposes them for the Panda."""
    record = _run("panda_exact", arm_dist("panda"))
    for joint in range(1, 8):
        assert record.metrics[f"rms_theta{joint}_after"] < 0.15, joint
    result = record.outcome.result
    limits = np.array([87.0] * 4 + [12.0] * 3)
    torque = np.column_stack([result[f"controller.u[{i}]"] for i in range(1, 8)])
    assert np.all(np.abs(torque) <= limits)
