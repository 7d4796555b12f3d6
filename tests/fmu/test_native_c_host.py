"""``NeuroControllerNative.fmu`` in the project's minimal C host, with no environment at all.

The pythonfmu FMU needs libpython preloaded and PYTHONHOME/PYTHONPATH in a C host
(``test_c_host.py``); the native FMU needs nothing: the host runs with an empty environment and
prints the same numbers as fmpy.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from controller_fmu_harness import Unpacked, controller

pytestmark = pytest.mark.timeout(300)

HOST_SOURCE = Path(__file__).parent / "c_host" / "fmi2_minimal_host.c"
INPUTS = {"x[1]": 0.5, "x[2]": 0.2, "x_ref[1]": 1.0, "u_excitation[1]": 2.0}
PARAMETERS = {"mode": 0}  # identify: bounded under constant measurements
OUTPUTS = ["u[1]", "u[2]", "x_hat[1]", "x_hat[2]", "w1[1,2]", "w2_distance"]
STEPS, H = 20, 0.01


def test_native_fmu_runs_in_the_c_host_with_an_empty_environment(
    native_fmu: Path, unpacked_native: Unpacked, tmp_path: Path
):
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler, "a C compiler is needed (the FMUs need one too)"
    host = tmp_path / "fmi2_minimal_host"
    subprocess.run(
        [compiler, "-O1", "-o", str(host), str(HOST_SOURCE), "-ldl"], check=True, timeout=120
    )
    folder = tmp_path / "fmu"
    with zipfile.ZipFile(native_fmu) as archive:
        archive.extractall(folder)
    vr = unpacked_native.vr
    inputs = ",".join(
        [f"{vr[k]}={v!r}" for k, v in INPUTS.items()]
        + [f"i{vr[k]}={v}" for k, v in PARAMETERS.items()]
    )
    outputs = ",".join(str(vr[k]) for k in OUTPUTS)
    args = [str(host), str(folder), "NeuroControllerNative", unpacked_native.md.guid]
    done = subprocess.run(
        [*args, str(STEPS), repr(H), inputs, outputs],
        env={}, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "exit 0" in done.stdout
    rows = [line.split()[1:] for line in done.stdout.splitlines() if line.startswith("step")]
    assert len(rows) == STEPS
    assert all(status == "0" for status, *_ in rows)
    c_values = np.array([[float(v) for v in values] for _, *values in rows])
    with controller(unpacked_native, logging=False) as c:
        c.initialize(PARAMETERS, INPUTS)
        reference = []
        for _ in range(STEPS):
            assert c.step(H) == 0
            reference.append(c.get(OUTPUTS))
    np.testing.assert_array_equal(c_values, np.array(reference))
