"""``NeuroController.fmu`` loaded by a C host (no Python of its own): what it needs, what fails.

The host is ``c_host/fmi2_minimal_host.c``, compiled here with the system C compiler. See
docs/fmu.md, "Using the FMU from a non-Python host".
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from controller_fmu_harness import Unpacked, controller

HOST_SOURCE = Path(__file__).parent / "c_host" / "fmi2_minimal_host.c"
INPUTS = {"x[1]": 0.5, "x[2]": 0.2, "x_ref[1]": 1.0, "u_excitation[1]": 2.0}
PARAMETERS = {"mode": 0}  # identify: bounded under constant measurements
OUTPUTS = ["u[1]", "u[2]", "x_hat[1]", "x_hat[2]", "w1[1,2]", "w2_distance"]
STEPS, H = 20, 0.01


def libpython() -> Path:
    path = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not path.exists():
        pytest.skip("this interpreter has no shared libpython: no C host can load the FMU")
    return path


@pytest.fixture(scope="module")
def host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler, "a C compiler is needed (the plant FMU needs one too)"
    exe = tmp_path_factory.mktemp("c-host") / "fmi2_minimal_host"
    subprocess.run([compiler, "-O1", "-o", str(exe), str(HOST_SOURCE), "-ldl"], check=True)
    return exe


@pytest.fixture(scope="module")
def unzipped(controller_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("c-host-fmu")
    with zipfile.ZipFile(controller_fmu) as archive:
        archive.extractall(folder)
    return folder


def run_host(host: Path, folder: Path, unpacked: Unpacked, env: dict[str, str]):
    inputs = ",".join(
        [f"{unpacked.vr[k]}={v!r}" for k, v in INPUTS.items()]
        + [f"i{unpacked.vr[k]}={v}" for k, v in PARAMETERS.items()]
    )
    outputs = ",".join(str(unpacked.vr[k]) for k in OUTPUTS)
    args = [str(host), str(folder), "NeuroController", unpacked.md.guid, str(STEPS), repr(H)]
    clean = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "LD_"))}
    return subprocess.run(
        [*args, inputs, outputs], env={**clean, **env}, capture_output=True, text=True,
        timeout=120, check=False,
    )  # fmt: skip


def test_c_host_needs_libpython_preloaded(host: Path, unzipped: Path, unpacked: Unpacked):
    """The FMU's binary (the status shim) loads, pythonfmu's library behind it does not."""
    done = run_host(host, unzipped, unpacked, {})
    assert done.returncode == 4  # fmi2Instantiate returned NULL, with a logged reason
    assert "cannot load pythonfmu's library" in done.stderr
    assert "undefined symbol: _Py" in done.stderr


def test_c_host_with_preload_and_environment_matches_fmpy(
    host: Path, unzipped: Path, unpacked: Unpacked
):
    site_packages = sysconfig.get_paths()["purelib"]  # numpy, scipy, daqp of this environment
    env = {
        "LD_PRELOAD": str(libpython()),
        "PYTHONHOME": sys.base_prefix,
        "PYTHONPATH": site_packages,
    }
    done = run_host(host, unzipped, unpacked, env)
    assert done.returncode == 0, done.stderr
    rows = [line.split()[1:] for line in done.stdout.splitlines() if line.startswith("step")]
    assert all(status == "0" for status, *_ in rows)
    c_values = np.array([[float(v) for v in values] for _, *values in rows])
    with controller(unpacked, logging=False) as c:
        c.initialize(PARAMETERS, INPUTS)
        reference = []
        for _ in range(STEPS):
            assert c.step(H) == 0
            reference.append(c.get(OUTPUTS))
    np.testing.assert_array_equal(c_values, np.array(reference))


def test_c_host_without_numpy_fails_cleanly_at_instantiation(
    host: Path, unzipped: Path, unpacked: Unpacked, tmp_path: Path
):
    """PYTHONHOME with the standard library but no site-packages: fmi2Instantiate fails."""
    stdlib = Path(sysconfig.get_paths()["stdlib"])
    home_lib = tmp_path / "home" / "lib" / stdlib.name
    home_lib.mkdir(parents=True)
    for entry in stdlib.iterdir():
        if entry.name != "site-packages":
            (home_lib / entry.name).symlink_to(entry)
    env = {"LD_PRELOAD": str(libpython()), "PYTHONHOME": str(tmp_path / "home")}
    done = run_host(host, unzipped, unpacked, env)
    assert done.returncode == 4  # fmi2Instantiate returned NULL; the host process survives
    assert "numpy" in done.stderr
