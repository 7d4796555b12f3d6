"""The project's minimal C host (``c_host/fmi2_minimal_host.c``) for both controller FMUs:
one run of 20 steps with the same inputs, parameters and outputs, compared with fmpy."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
from controller_fmu_harness import Unpacked, controller

HOST_SOURCE = Path(__file__).parent / "c_host" / "fmi2_minimal_host.c"
INPUTS = {"x[1]": 0.5, "x[2]": 0.2, "x_ref[1]": 1.0, "u_excitation[1]": 2.0}
PARAMETERS = {"mode": 0}  # identify: bounded under constant measurements
OUTPUTS = ["u[1]", "u[2]", "x_hat[1]", "x_hat[2]", "w1[1,2]", "w2_distance"]
STEPS, H = 20, 0.01


def compile_host(folder: Path) -> Path:
    """The host compiled with the system C compiler into ``folder``."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler, "a C compiler is needed (the FMUs need one too)"
    exe = folder / "fmi2_minimal_host"
    subprocess.run(
        [compiler, "-O1", "-o", str(exe), str(HOST_SOURCE), "-ldl"], check=True, timeout=120
    )
    return exe


def run_host(host: Path, folder: Path, unpacked: Unpacked, env: dict[str, str]):
    """Run the C host on the FMU extracted in ``folder`` with exactly ``env`` as its environment
    (``{}``: ``env -i``)."""
    inputs = ",".join(
        [f"{unpacked.vr[k]}={v!r}" for k, v in INPUTS.items()]
        + [f"i{unpacked.vr[k]}={v}" for k, v in PARAMETERS.items()]
    )
    outputs = ",".join(str(unpacked.vr[k]) for k in OUTPUTS)
    identifier = unpacked.md.coSimulation.modelIdentifier
    args = [str(host), str(folder), identifier, unpacked.md.guid, str(STEPS), repr(H)]
    return subprocess.run(
        [*args, inputs, outputs], env=env, capture_output=True, text=True, timeout=120,
        check=False,
    )  # fmt: skip


def host_outputs(done: subprocess.CompletedProcess) -> np.ndarray:
    """The host's outputs, one row a step; every step must have returned fmi2OK."""
    assert done.returncode == 0, done.stderr
    rows = [line.split()[1:] for line in done.stdout.splitlines() if line.startswith("step")]
    assert len(rows) == STEPS
    assert all(status == "0" for status, *_ in rows), done.stdout
    return np.array([[float(v) for v in values] for _, *values in rows])


def fmpy_reference(unpacked: Unpacked) -> np.ndarray:
    """The same run through fmpy in this (Python) process: the reference, bit for bit."""
    with controller(unpacked, logging=False) as c:
        c.initialize(PARAMETERS, INPUTS)
        rows = []
        for _ in range(STEPS):
            assert c.step(H) == 0
            rows.append(c.get(OUTPUTS))
    return np.array(rows)
