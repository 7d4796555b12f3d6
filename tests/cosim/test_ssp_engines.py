"""A scenario as a self-contained SSP, run by two engines from PyPI: fmpy and libcosim.

``neurofmu ssp velocity_d`` writes every FMU (the reference as ReferenceTrajectory.fmu), the
connections, each component's parameter values and the step into one archive. fmpy's SSP master
runs it exactly as our Jacobi master with fmpy's conventions; libcosim, given nothing but the
archive and the step, runs it as our Jacobi master to rounding.
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest

from cosim.cli import main
from cosim.master import run_system
from cosim.scenario import load_scenario
from plant_models.build import build_reference_fmu

pytestmark = pytest.mark.timeout(600)

STOP, H = 10.0, 0.001
NATIVE = "components.controller.fmu=NeuroControllerNative.fmu"
SIGNALS = ("plant.theta[1]", "plant.theta[2]", "controller.u[1]", "controller.u[2]")
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"


@pytest.fixture(scope="module")
def exported(plant_fmu: Path, native_fmu: Path, tmp_path_factory) -> tuple[Path, Path]:
    """(dist, archive): velocity_d with the native controller, exported by the CLI."""
    dist = tmp_path_factory.mktemp("dist-ssp")
    shutil.copy(plant_fmu, dist)
    shutil.copy(native_fmu, dist)
    build_reference_fmu(dist)
    archive = dist.parent / "velocity_d.ssp"
    argv = ["ssp", "velocity_d", "-o", str(archive), "--dist", str(dist)]
    assert main([*argv, "--stop-time", str(STOP), "--set", NATIVE]) == 0
    return dist, archive


def _ours(dist: Path, **options) -> np.ndarray:
    scenario = load_scenario("velocity_d", [NATIVE], stop_time=STOP, dist=dist)
    result = run_system(scenario.system, STOP, H, algorithm="jacobi", **options).result
    return np.column_stack([result[name] for name in SIGNALS])


def test_the_archive_is_self_contained(exported):
    _, archive = exported
    assert not archive.with_suffix(".json").exists()  # no side file
    with zipfile.ZipFile(archive) as z:
        names = set(z.namelist())
        root = ElementTree.fromstring(z.read("SystemStructure.ssd"))
    components = {c.get("name"): c for c in root.iter(f"{SSD}Component")}
    assert set(components) == {"controller", "plant", "reference"}
    for name, element in components.items():
        assert f"resources/{name}.fmu" in names
        binding = element.find(f"{SSD}ParameterBindings/{SSD}ParameterBinding")
        assert binding is not None
        assert binding.get("source") in names
    system = root.find(f"{SSD}System")
    assert system.find(f"{SSD}Connectors") is None  # no system-level connectors
    experiment = root.find(f"{SSD}DefaultExperiment")
    assert float(experiment.get("stopTime")) == STOP
    annotation = experiment.find(f"{SSD}Annotations/*")
    assert annotation.get("type") == "org.neurofmu.experiment"
    assert float(next(iter(annotation)).get("stepSize")) == H


def test_fmpy_runs_the_archive_exactly_as_our_jacobi_master_with_its_conventions(exported):
    from fmpy.ssp.simulation import simulate_ssp

    from cosim.ssp import read_parameter_set

    dist, archive = exported
    result = simulate_ssp(
        str(archive), stop_time=STOP, step_size=H, parameter_set=read_parameter_set(archive)
    )
    fmpy_rows = np.column_stack([result[name] for name in SIGNALS])
    ours = _ours(dist, ssp_compatible=True)  # connectors start at 0; rows after the step
    n = len(ours) - 1  # fmpy adds h to its time: it may take one step more than the grid
    assert len(fmpy_rows) >= n
    np.testing.assert_array_equal(fmpy_rows[:n], ours[1:])
    assert np.abs(fmpy_rows[:, 1]).max() > 0.1  # the arm moved: not a trivial comparison


def test_libcosim_runs_the_archive_alone_as_our_jacobi_master(exported):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    dist, archive = exported
    log_output_level(CosimLogLevel.ERROR)  # its default level is DEBUG
    execution = CosimExecution.from_ssp_file(str(archive), step_size=round(H * 1e9))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    refs = []
    for signal in SIGNALS:
        component, variable = signal.split(".", 1)
        index = execution.slave_index_from_instance_name(component)
        vr = next(
            v.reference for v in execution.slave_variables(index) if v.name.decode() == variable
        )
        refs.append((index, vr))
    rows = []
    for _ in range(round(STOP / H)):
        assert execution.step()
        rows.append([observer.last_real_values(index, [vr])[0] for index, vr in refs])
    del execution
    libcosim = np.array(rows)
    ours = _ours(dist)  # the initial values propagated, as libcosim does
    np.testing.assert_allclose(libcosim, ours[1 : len(libcosim) + 1], rtol=0.0, atol=1e-9)
    assert np.abs(libcosim[:, 1]).max() > 0.1


def test_a_source_without_an_fmu_is_a_one_line_error(exported, tmp_path, capsys):
    empty = tmp_path / "no-reference"
    empty.mkdir()
    argv = ["ssp", "velocity_d", "-o", str(tmp_path / "x.ssp"), "--dist", str(empty)]
    assert main(argv) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "sources.reference" in err[0]
    assert "ReferenceTrajectory.fmu" in err[0]
    assert not (tmp_path / "x.ssp").exists()
