"""``NeuroController.fmu`` loaded by a C host (no Python of its own), with no set-up.

The host is ``c_host/fmi2_minimal_host.c``, compiled here with the system C compiler, and runs
with an empty environment (``env -i``) unless a test names variables. The FMU's status shim
then starts the Python recorded at build time (docs/fmu.md, "Using the FMU from a non-Python
host"). ``make test`` builds its virtual environment from an interpreter with a shared
libpython, so these tests run, and fail rather than skip when it has none.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import numpy as np
import pytest
from c_host_harness import fmpy_reference, host_outputs, run_host
from controller_fmu_harness import Unpacked

from fmu_controller.fmu import neurofmu_python_record as python_record

INSTANTIATE_FAILED = 4  # the host's exit code when fmi2Instantiate returns NULL
VERSION = f"{sys.version_info.major}.{sys.version_info.minor}"

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def unzipped(controller_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("c-host-fmu")
    with zipfile.ZipFile(controller_fmu) as archive:
        archive.extractall(folder)
    return folder


@pytest.fixture(scope="module")
def fmpy_outputs(unpacked: Unpacked) -> np.ndarray:
    return fmpy_reference(unpacked)


def record_of(folder: Path) -> dict:
    return json.loads((folder / "resources" / python_record.RECORD_FILE).read_text())


def failure_message(done: subprocess.CompletedProcess) -> str:
    """The shim's one-line reason: on stderr, and the same text through the FMI logger."""
    assert done.returncode == INSTANTIATE_FAILED, done.stderr  # NULL instance, host alive
    assert "fmi2Instantiate failed" in done.stderr
    direct = [ln for ln in done.stderr.splitlines() if ln.startswith("NeuroController.fmu: ")]
    logged = [ln for ln in done.stderr.splitlines() if "category=logStatusFatal: " in ln]
    assert len(direct) == 1, done.stderr
    assert len(logged) == 1, done.stderr
    message = direct[0].removeprefix("NeuroController.fmu: ")
    assert logged[0].endswith(": " + message)
    return message


def test_binary_needs_no_libpython_to_load(unzipped: Path):
    """The FMU's binary links no Python (any host's loader accepts it); its record has one."""
    binary = unzipped / "binaries" / "linux64" / "NeuroController.so"
    nm = shutil.which("nm")
    assert nm, "nm (binutils, installed with the C compiler) is needed"
    undefined = subprocess.run(
        [nm, "-D", "--undefined-only", str(binary)], capture_output=True, text=True, check=True,
        timeout=60,
    ).stdout  # fmt: skip
    assert "GLIBC" in undefined  # nm did list the undefined symbols
    assert not re.search(r"\b_?Py", undefined), undefined
    record = record_of(unzipped)
    assert record["libpython"], (
        f"{sys.executable} has no shared libpython: C hosts cannot run the FMU built by it "
        "(make test must build its venv from an interpreter built with --enable-shared)"
    )
    assert record["version"] == VERSION
    assert record["missing"] == []


def test_empty_environment_matches_fmpy(
    host: Path, unzipped: Path, unpacked: Unpacked, fmpy_outputs: np.ndarray
):
    """``env -i``: the shim starts the build's Python by itself; outputs equal fmpy's."""
    done = run_host(host, unzipped, unpacked, {})
    np.testing.assert_array_equal(host_outputs(done), fmpy_outputs)
    assert "NeuroController.fmu: " not in done.stderr


def test_neurofmu_python_override_matches_fmpy(
    host: Path, unzipped: Path, unpacked: Unpacked, fmpy_outputs: np.ndarray
):
    """``NEUROFMU_PYTHON`` names the interpreter; the shim runs it once to learn its set-up."""
    done = run_host(host, unzipped, unpacked, {"NEUROFMU_PYTHON": sys.executable})
    np.testing.assert_array_equal(host_outputs(done), fmpy_outputs)


def test_manual_preload_recipe_still_works(
    host: Path, unzipped: Path, unpacked: Unpacked, fmpy_outputs: np.ndarray
):
    """The documented fallback: libpython preloaded, PYTHONHOME and PYTHONPATH set by hand."""
    record = record_of(unzipped)
    env = {
        "LD_PRELOAD": record["libpython"],
        "PYTHONHOME": sys.base_prefix,
        "PYTHONPATH": ":".join(record["site_packages"]),
    }
    done = run_host(host, unzipped, unpacked, env)
    np.testing.assert_array_equal(host_outputs(done), fmpy_outputs)


# A fresh Python process drives the FMU through fmpy with the C host's inputs; the set-up
# variables point nowhere, and must not matter: the shim uses the running interpreter.
PYTHON_HOST = """
import json, sys
sys.path.insert(0, sys.argv[1])
from c_host_harness import H, INPUTS, OUTPUTS, PARAMETERS, STEPS
from controller_fmu_harness import Unpacked, controller
with controller(Unpacked.of(sys.argv[2], sys.argv[3]), logging=False) as c:
    c.initialize(PARAMETERS, INPUTS)
    print(json.dumps([(c.step(H), c.get(OUTPUTS))[1] for _ in range(STEPS)]))
"""


def test_python_host_keeps_its_interpreter(
    controller_fmu: Path, fmpy_outputs: np.ndarray, tmp_path: Path
):
    env = {**os.environ, "NEUROFMU_PYTHON": str(tmp_path / "nowhere")}
    done = subprocess.run(
        [sys.executable, "-c", PYTHON_HOST, str(Path(__file__).parent), str(controller_fmu),
         str(tmp_path / "unpacked")],
        env=env, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    np.testing.assert_array_equal(np.array(json.loads(done.stdout)), fmpy_outputs)
    assert "NeuroController.fmu: " not in done.stderr


def edited_copy(unzipped: Path, tmp_path: Path, **changes) -> Path:
    """A copy of the unpacked FMU whose Python record has ``changes``."""
    folder = tmp_path / "fmu"
    shutil.copytree(unzipped, folder, symlinks=True)
    record = {**record_of(folder), **changes}
    (folder / "resources" / python_record.RECORD_FILE).write_text(json.dumps(record))
    return folder


def test_missing_interpreter_fails_cleanly(
    host: Path, unzipped: Path, unpacked: Unpacked, tmp_path: Path
):
    python = tmp_path / "no-such" / "python3"
    message = failure_message(run_host(host, unzipped, unpacked, {"NEUROFMU_PYTHON": str(python)}))
    assert message == f"NEUROFMU_PYTHON={python}: No such file or directory " + (
        "(set it to a python3 executable)"
    )


def test_interpreter_without_numpy_fails_cleanly(
    host: Path, unzipped: Path, unpacked: Unpacked, tmp_path: Path
):
    """A bare virtual environment of the build's own CPython: the right version, no packages."""
    venv.create(tmp_path / "bare", with_pip=False)
    python = tmp_path / "bare" / "bin" / "python"
    message = failure_message(run_host(host, unzipped, unpacked, {"NEUROFMU_PYTHON": str(python)}))
    assert message.startswith(f"numpy, scipy, daqp not importable by {python} (install them")


def test_site_packages_without_numpy_fails_cleanly(
    host: Path, unzipped: Path, unpacked: Unpacked, tmp_path: Path
):
    """The recorded folders no longer hold numpy: the import itself fails, in one line.

    The base interpreter's own site-packages (which may hold a numpy) is not searched: the
    interpreter starts without ``site``, like the build's virtual environment.
    """
    empty = tmp_path / "empty-site-packages"
    empty.mkdir()
    folder = edited_copy(unzipped, tmp_path, site_packages=[str(empty)])
    message = failure_message(run_host(host, folder, unpacked, {}))
    assert message.startswith(
        f"numpy not importable from {empty}: ModuleNotFoundError: No module named 'numpy' "
    )
    assert message.endswith(
        f"(set NEUROFMU_PYTHON to a CPython {VERSION} that has numpy, scipy, daqp)"
    )


def test_recorded_version_mismatch_fails_cleanly(
    host: Path, unzipped: Path, unpacked: Unpacked, tmp_path: Path
):
    """An FMU recorded for another minor version meets this libpython (an edited record)."""
    other = f"3.{sys.version_info.minor - 1}"
    folder = edited_copy(unzipped, tmp_path, version=other)
    message = failure_message(run_host(host, folder, unpacked, {}))
    found = sys.version.split()[0]
    assert message.startswith(f"built with CPython {other}, found {found} in ")
    assert message.endswith(f"(set NEUROFMU_PYTHON to a CPython {other})")


def test_libpython_gone_fails_cleanly(
    host: Path, unzipped: Path, unpacked: Unpacked, tmp_path: Path
):
    """The FMU on a machine without the build's libpython (a record naming a missing file)."""
    gone = tmp_path / "lib" / f"libpython{VERSION}.so.1.0"
    folder = edited_copy(unzipped, tmp_path, libpython=str(gone))
    message = failure_message(run_host(host, folder, unpacked, {}))
    assert message == f"libpython{VERSION} not found at {gone} (set NEUROFMU_PYTHON)"


def test_build_without_shared_libpython_fails_cleanly(
    host: Path, unzipped: Path, unpacked: Unpacked, tmp_path: Path
):
    folder = edited_copy(unzipped, tmp_path, libpython=None)
    message = failure_message(run_host(host, folder, unpacked, {}))
    executable = record_of(unzipped)["executable"]
    assert message == (
        f"{executable} has no shared libpython (set NEUROFMU_PYTHON, one built with "
        "--enable-shared)"
    )


def other_minor_python() -> Path | None:
    """An installed CPython 3 of another minor version (pyenv's, or python3.X on PATH)."""
    candidates = [shutil.which(f"python3.{m}") for m in range(8, 16)]
    pyenv = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
    candidates += sorted(str(p) for p in pyenv.glob("3.*/bin/python3")) if pyenv.is_dir() else []
    for candidate in filter(None, candidates):
        done = subprocess.run(
            [candidate, "-c", "import sys; print(sys.version_info[1])"],
            capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip
        if done.returncode == 0 and done.stdout.strip() not in ("", str(sys.version_info.minor)):
            return Path(candidate)
    return None


def test_other_minor_interpreter_fails_cleanly(host: Path, unzipped: Path, unpacked: Unpacked):
    python = other_minor_python()
    if python is None:
        pytest.skip("no CPython 3 of another minor version installed (the edited-record test runs)")
    done = run_host(host, unzipped, unpacked, {"NEUROFMU_PYTHON": str(python)})
    message = failure_message(done)
    assert re.fullmatch(
        rf"built with CPython {VERSION}, found 3\.\d+ at {re.escape(str(python))} "
        rf"\(set NEUROFMU_PYTHON to a CPython {VERSION}\)",
        message,
    ), message


def test_python_home_without_standard_library_fails_cleanly(
    host: Path, unzipped: Path, unpacked: Unpacked, tmp_path: Path
):
    """CPython aborts its process on a home without a standard library: checked first."""
    done = run_host(host, unzipped, unpacked, {"PYTHONHOME": str(tmp_path)})
    message = failure_message(done)
    assert message.startswith(f"no CPython {VERSION} standard library at {tmp_path}/")
