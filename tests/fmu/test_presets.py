"""Build presets: the defaults of both controller FMUs, and the paper preset's warning."""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from cosim.master import Master
from cosim.system import Component, System
from fmu_controller.controller_config import Compensator, ControllerConfig, ControlLevel

WARNING = "printed position-level configuration"


@pytest.fixture(scope="module")
def velocity_dist(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Both controller FMUs built with ``--preset velocity --compensator sliding``."""
    import build_fmu

    dist = tmp_path_factory.mktemp("dist-velocity")
    argv = ["--dist", str(dist), "--preset", "velocity", "--compensator", "sliding"]
    assert build_fmu.main([*argv, "--only", "controller", "--only", "native"]) == 0
    return dist


def _starts(fmu: Path) -> dict[str, str]:
    return {v.name: v.start for v in read_model_description(str(fmu)).modelVariables}


@pytest.mark.timeout(600)
@pytest.mark.parametrize("name", ["NeuroController.fmu", "NeuroControllerNative.fmu"])
def test_the_velocity_preset_sets_both_fmus_defaults_to_velocity_level(velocity_dist, name):
    expected = ControllerConfig.velocity_level(Compensator.SLIDING)
    starts = _starts(velocity_dist / name)
    assert int(starts["level"]) == ControlLevel.VELOCITY == 1
    assert int(starts["compensator"]) == Compensator.SLIDING
    ident = expected.identifier
    for prefix, matrix in (("A", ident.a_matrix), ("W2_0", ident.w2_0), ("W1_0", ident.w1_0)):
        got = [[float(starts[f"{prefix}[{i},{j}]"]) for j in (1, 2)] for i in (1, 2)]
        np.testing.assert_array_equal(got, matrix, err_msg=prefix)
    assert float(starts["k_sliding"]) == expected.k_sliding
    assert float(starts["r"]) == ident.r


@pytest.fixture(scope="module")
def velocity_dist_n6(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Both controller FMUs as a UR5 user builds them: ``--n 6 --preset velocity
    --compensator exact``."""
    import build_fmu

    dist = tmp_path_factory.mktemp("dist-velocity-n6")
    argv = ["--dist", str(dist), "--n", "6", "--preset", "velocity", "--compensator", "exact"]
    assert build_fmu.main([*argv, "--only", "controller", "--only", "native"]) == 0
    return dist


@pytest.mark.timeout(600)
@pytest.mark.parametrize("name", ["NeuroController.fmu", "NeuroControllerNative.fmu"])
def test_the_velocity_preset_at_n_6_passes_the_strict_gate_with_per_joint_defaults(
    velocity_dist_n6, name
):
    from cosim.validation import Options, validate_fmu

    fmu = velocity_dist_n6 / name
    expected = ControllerConfig.velocity_level(Compensator.EXACT, n=6)
    starts = _starts(fmu)
    assert int(starts["n"]) == 6
    assert int(starts["compensator"]) == Compensator.EXACT
    for i in range(1, 7):
        assert float(starts[f"torque_limit[{i}]"]) == expected.torque_limit[i - 1] == 50.0
        assert float(starts[f"W2_0[{i},{i}]"]) == expected.identifier.w2_0[i - 1, i - 1]
    report = validate_fmu(fmu, options=Options(policy="strict"), jobs=2)
    assert [f"{r.name}: {r.detail}" for r in report.results if not r.passed] == []


def test_a_bad_preset_is_refused_at_build_time(tmp_path, capsys):
    import build_fmu

    assert build_fmu.main(["--dist", str(tmp_path), "--compensator", "sliding"]) == 2
    assert "--preset velocity" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def _messages(fmu: Path, parameters: dict) -> list[str]:
    system = System([Component("controller", fmu, parameters)], [], {}, outputs=["controller.u"])
    with Master(system) as master:
        return master.run(0.01, 0.005, progress=False).messages


def test_the_paper_preset_warns_once_when_it_runs_its_printed_configuration(controller_fmu):
    printed = [m for m in _messages(controller_fmu, {}) if WARNING in m]
    assert len(printed) == 1
    assert "[warning]" in printed[0]
    assert "docs/controller.md" in printed[0]
    for changed in ({"level": 1}, {"compensator": 0}, {"mode": 0}):  # not the printed one
        assert not [m for m in _messages(controller_fmu, changed) if WARNING in m], changed


@pytest.mark.timeout(600)
def test_the_velocity_preset_needs_no_parameter_to_warn_nothing_and_track(
    velocity_dist, plant_fmu, tmp_path
):
    """Dropped into a robot loop as built (no parameter set), it stays bounded and tracks."""
    from cosim.runner import run_scenario
    from cosim.scenario import load_scenario

    dist = tmp_path / "dist"
    dist.mkdir()
    shutil.copy(velocity_dist / "NeuroController.fmu", dist)
    shutil.copy(plant_fmu, dist / "TwoLinkRobot.fmu")
    scenario = load_scenario("velocity", dist=dist, stop_time=10.0)
    bare = [
        dataclasses.replace(c, parameters={}) if c.name == "controller" else c
        for c in scenario.system.components
    ]
    scenario = dataclasses.replace(
        scenario, system=dataclasses.replace(scenario.system, components=bare)
    )
    record = run_scenario(scenario)
    assert not record.outcome.diverged, record.outcome.reason
    assert not [m for m in record.outcome.messages if WARNING in m]
    # the outer loop θ̇ → θ̇* − Λ(θ − θ*), Λ = 2/s, closes a 3-rad initial error within a few
    # seconds; after 10 s what is left is the inner loop's velocity error (measured: ~4e-3 rad)
    for joint in (1, 2):
        assert abs(record.metrics[f"final_error_theta{joint}"]) < 0.05


def test_build_script_lists_the_library_presets_and_compensators():
    """build_fmu.py spells its choices out (it imports no numpy); they must not drift."""
    import build_fmu
    from fmu_controller.variables import PRESETS

    assert build_fmu.PRESETS == PRESETS
    assert tuple(c.name.lower() for c in Compensator) == build_fmu.COMPENSATORS


@pytest.mark.timeout(600)
@pytest.mark.parametrize("name", ["neuro_d", "velocity_c", "velocity_d", "identification"])
def test_a_scenario_runs_the_same_whichever_preset_built_the_fmus(
    name, fmu_dist, velocity_dist, plant_fmu
):
    """Every scenario sets what the presets disagree on (test_scenario.py checks that for all):
    here four of them, run with a paper-preset and a velocity-preset NeuroController.fmu."""
    from cosim.runner import run_scenario
    from cosim.scenario import load_scenario

    shutil.copy(plant_fmu, velocity_dist / "TwoLinkRobot.fmu")
    results = []
    for dist in (fmu_dist, velocity_dist):
        record = run_scenario(load_scenario(name, dist=dist, stop_time=2.0), keep_result=True)
        results.append(record.outcome.result)
    assert results[0].dtype.names == results[1].dtype.names
    for column in results[0].dtype.names:
        np.testing.assert_array_equal(results[0][column], results[1][column], err_msg=column)


@pytest.mark.timeout(600)
@pytest.mark.parametrize("name", ["NeuroController.fmu", "NeuroControllerNative.fmu"])
def test_each_preset_declares_the_step_it_was_designed_for(velocity_dist, controller_fmu, name):
    velocity = read_model_description(str(velocity_dist / name)).defaultExperiment
    assert float(velocity.stepSize) == 0.001
    paper = read_model_description(str(controller_fmu)).defaultExperiment
    assert float(paper.stepSize) == 0.005


@pytest.mark.timeout(600)
def test_the_velocity_preset_tracks_at_its_default_experiment_in_plain_fmpy(
    velocity_dist, plant_fmu
):
    """As shipped: NeuroControllerNative.fmu and TwoLinkRobot.fmu wired at velocity level,
    stepped at the controller's DefaultExperiment step, no parameter set; RMS after 5 s."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    def slave(fmu: Path) -> tuple[FMU2Slave, dict[str, int]]:
        md = read_model_description(str(fmu))
        identifier = md.coSimulation.modelIdentifier
        instance = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                             modelIdentifier=identifier, instanceName=fmu.stem)  # fmt: skip
        instance.instantiate(loggingOn=False)
        instance.setupExperiment(startTime=0.0)
        return instance, {v.name: v.valueReference for v in md.modelVariables}

    fmu = velocity_dist / "NeuroControllerNative.fmu"
    h = float(read_model_description(str(fmu)).defaultExperiment.stepSize)
    ctrl, cv = slave(fmu)
    plant, pv = slave(plant_fmu)
    for s in (ctrl, plant):
        s.enterInitializationMode()
        s.exitInitializationMode()
    q_ref = np.array([1.0, -0.5])
    names = {"x": "dtheta", "dx": "ddtheta", "q": "theta"}
    squares, count = 0.0, 0
    for k in range(round(10.0 / h)):
        y = {b: plant.getReal([pv[f"{b}[1]"], pv[f"{b}[2]"]]) for b in names.values()}
        ins = {f"{c}[{i + 1}]": y[p][i] for c, p in names.items() for i in range(2)}
        ins |= {f"q_ref[{i + 1}]": q_ref[i] for i in range(2)}
        ctrl.setReal([cv[n] for n in ins], list(ins.values()))
        ctrl.doStep(k * h, h)
        u = ctrl.getReal([cv["u[1]"], cv["u[2]"]])
        plant.setReal([pv["tau[1]"], pv["tau[2]"]], u)
        plant.doStep(k * h, h)
        if k * h >= 5.0:
            e = np.array(plant.getReal([pv["theta[1]"], pv["theta[2]"]])) - q_ref
            squares, count = squares + float(e @ e), count + 1
    assert math.sqrt(squares / count) < 0.05
    for s in (ctrl, plant):
        s.terminate()
        s.freeInstance()


@pytest.mark.timeout(600)
@pytest.mark.parametrize("name", ["NeuroController.fmu", "NeuroControllerNative.fmu"])
def test_a_host_step_coarser_than_the_design_step_logs_one_warning(velocity_dist, name):
    """The velocity preset fills design_step_size with its 1 ms; at 5 ms (where it tracks to
    4.7 rad, not 0.014) the controller says so once, naming both steps; at 1 ms nothing."""
    fmu = velocity_dist / name
    starts = _starts(fmu)
    assert float(starts["design_step_size"]) == 0.001
    system = System([Component("controller", fmu, {})], [], {}, outputs=["controller.u"])
    runs = {}
    for h in (0.001, 0.005):
        with Master(system) as master:
            messages = master.run(0.1, h, progress=False).messages
        runs[h] = [m for m in messages if "coarser than design_step_size" in m]
    assert runs[0.001] == []
    assert len(runs[0.005]) == 1
    assert "[warning]" in runs[0.005][0]
    assert "h = 0.005 s" in runs[0.005][0]
    assert "design_step_size = 0.001 s" in runs[0.005][0]
