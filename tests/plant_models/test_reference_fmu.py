"""ReferenceTrajectory.fmu: the reference and excitation sources as an FMU, bit for bit.

The FMU computes the paper's reference (36), the joint trajectory and the excitation with the
expressions of :mod:`cosim.sources`; on a fixed-step host's grid t_k = t_start + k h its
outputs equal the Python sources exactly, a scenario runs to the same bits with either, and the
FMU passes the strict gate like every FMU we build.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.runner import run_scenario
from cosim.scenario import build_scenario, find_scenario, read_scenario_data
from cosim.sources import Constant, JointTrajectory, Reference, Sine, make_source
from plant_models.build import build_reference_fmu

pytestmark = pytest.mark.timeout(600)


@pytest.fixture(scope="module")
def reference_fmus(tmp_path_factory) -> dict[int, Path]:
    dist = tmp_path_factory.mktemp("dist-reference")
    return {2: build_reference_fmu(dist), 6: build_reference_fmu(dist, 6, "ReferenceSix")}


def _outputs_over_time(fmu: Path, parameters: dict, times: list[float]) -> dict[str, np.ndarray]:
    """The FMU's outputs at each communication point of ``times`` (stepping from one to the
    next), by name."""
    md = read_model_description(str(fmu))
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="reference",
    )
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    slave.instantiate()
    slave.setupExperiment(startTime=times[0])
    slave.enterInitializationMode()
    for name, value in parameters.items():
        for i, v in enumerate(value if isinstance(value, list) else [value]):
            key = f"{name}[{i + 1}]" if isinstance(value, list) else name
            if name == "shape":
                slave.setInteger([vr[key]], [int(v)])
            else:
                slave.setReal([vr[key]], [float(v)])
    slave.exitInitializationMode()
    rows = []
    for k, t in enumerate(times):
        rows.append(slave.getReal([vr[name] for name in outputs]))
        if k + 1 < len(times):
            slave.doStep(t, times[k + 1] - t)
    slave.terminate()
    slave.freeInstance()
    return dict(zip(outputs, np.array(rows).T, strict=True))


def _source_over_time(source, times: list[float]) -> dict[str, np.ndarray]:
    return dict(zip(source.names, np.array([source.values(t) for t in times]).T, strict=True))


def _assert_same_bits(fmu: dict[str, np.ndarray], python: dict[str, np.ndarray]) -> None:
    for name, values in python.items():
        assert np.array_equal(fmu[name], values), name  # bit for bit, every sample


@pytest.mark.parametrize("transition", [0.0, 2.0])
def test_the_paper_reference_and_the_excitation_equal_the_python_sources(
    reference_fmus, transition: float
):
    times = [k * 1e-3 for k in range(260_000)]  # 260 s: five switches of the square wave
    reference, sine = Reference(transition=transition), Sine()
    fmu = _outputs_over_time(reference_fmus[2], reference.fmu_parameters(), times)
    _assert_same_bits(fmu, _source_over_time(reference, times))
    _assert_same_bits(fmu, _source_over_time(sine, times))
    assert np.ptp(fmu["theta[2]"]) == pytest.approx(2.0)  # the wave did switch


def test_the_six_joint_trajectory_equals_the_python_source(reference_fmus):
    trajectory = JointTrajectory(
        centre=(0.0, -1.2, 1.4, -1.6, -1.57, 0.0),
        amplitude=(0.6, 0.4, 0.5, 0.6, 0.6, 0.8),
        omega=(0.5, 0.7, 0.3, 0.9, 0.4, 0.6),
        phase=(0.0, 0.5, 1.0, 1.5, 2.0, 2.5),
        ramp=2.0,
    )
    times = [0.5 + k * 1e-3 for k in range(40_000)]  # from a start time other than 0
    fmu = _outputs_over_time(reference_fmus[6], trajectory.fmu_parameters(), times)
    _assert_same_bits(fmu, _source_over_time(trajectory, times))


def test_a_constant_is_the_excitation_with_zero_amplitude_exactly(reference_fmus):
    constant = Constant((0.1, -2.5e-7))
    times = [k * 1e-3 for k in range(1000)]
    fmu = _outputs_over_time(reference_fmus[2], constant.fmu_parameters(), times)
    _assert_same_bits(fmu, _source_over_time(constant, times))


def test_off_the_fixed_grid_the_outputs_follow_the_hosts_times(reference_fmus):
    times = list(np.cumsum([0.0, 0.3, 0.01, 0.25, 1.7, 0.003]))
    reference = Reference(transition=0.4, period=1.0)
    fmu = _outputs_over_time(reference_fmus[2], reference.fmu_parameters(), times)
    np.testing.assert_allclose(fmu["theta[2]"], _source_over_time(reference, times)["theta[2]"])


def test_a_scenario_runs_to_the_same_bits_with_the_fmu_as_with_the_python_source(
    fmu_dist: Path, reference_fmus, tmp_path: Path
):
    """velocity_d with its reference from the FMU (a component stepped after the controller
    and the plant, so both read it at t_k) records what it records with the Python source."""
    dist = tmp_path / "dist"
    shutil.copytree(fmu_dist, dist)
    shutil.copy(reference_fmus[2], dist)
    data = read_scenario_data(find_scenario("velocity_d"))
    data["simulation"]["stop_time"] = 60.0  # the first switch of θ2* at 50 s included
    python_run = run_scenario(build_scenario(data, name="python", dist=dist), tmp_path / "py")
    source = make_source(data["sources"].pop("reference"))
    data["components"]["reference"] = {
        "fmu": "ReferenceTrajectory.fmu",
        "parameters": source.fmu_parameters(),
    }
    data["simulation"]["order"] = [*data["simulation"]["order"], "reference"]
    fmu_run = run_scenario(build_scenario(data, name="fmu", dist=dist), tmp_path / "fmu")
    python_rows, fmu_rows = python_run.outcome.result, fmu_run.outcome.result
    shared = [name for name in python_rows.dtype.names if name in fmu_rows.dtype.names]
    assert len(shared) > 20
    assert "time" in shared
    assert any(name.startswith("reference.") for name in shared)
    for name in shared:
        assert np.array_equal(python_rows[name], fmu_rows[name]), name


def test_the_reference_fmu_passes_the_strict_gate(reference_fmus):
    from cosim.validation import Options, validate_fmu

    report = validate_fmu(reference_fmus[2], options=Options(policy="strict"), jobs=2)
    assert [f"{r.name}: {r.detail}" for r in report.results if not r.passed] == []
