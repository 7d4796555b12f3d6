"""The benchmarks' own parts keep working: timing is never asserted here, only that they run.

The benchmarks themselves run from ``make bench`` (minutes); these tests catch, within the
suite, a benchmark helper left behind by a change of the code it measures.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_the_benchmark_list_and_its_help(tmp_path: Path):
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--help"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    for name in ("loop", "native_fmu", "cosim", "sweep"):
        assert name in done.stdout


def _outputs_after_steps(fmu: Path, folder: Path) -> tuple[list[float], list[float]]:
    """u after initialization and after 10 steps with x = 1, through fmpy."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmu), unzipdir=str(folder)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=fmu.stem,
    )
    vr = {v.name: v.valueReference for v in md.modelVariables}
    u = [vr[name] for name in vr if name.startswith("u[")]
    x = [vr[name] for name in vr if name.startswith("x[")]
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    before = slave.getReal(u)
    slave.setReal(x, [1.0] * len(x))
    for k in range(10):
        slave.doStep(k * 1e-3, 1e-3)
    after = slave.getReal(u)
    slave.terminate()
    slave.freeInstance()
    return before, after


@pytest.mark.timeout(300)
def test_the_do_nothing_twin_of_the_native_fmu_builds_and_does_nothing(native_fmu: Path, tmp_path):
    """bench_native_fmu's floor: the native FMU with its model file replaced by the do-nothing
    model, on the same plumbing and variable table. Driven alike, the controller's u moves and
    the twin's stays where it started."""
    from fmpy import read_model_description

    from benchmarks.bench_native_fmu import _null_twin

    null = _null_twin(native_fmu, tmp_path)
    assert read_model_description(str(null)).guid == read_model_description(str(native_fmu)).guid
    before, after = _outputs_after_steps(native_fmu, tmp_path / "native")
    assert not np.array_equal(before, after)
    before, after = _outputs_after_steps(null, tmp_path / "null")
    assert np.array_equal(before, after)
