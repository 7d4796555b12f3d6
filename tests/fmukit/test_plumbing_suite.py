"""One suite for the FMI plumbing: every C FMU we build runs the same FMI checks.

``plumbing_suite.c`` is compiled with each FMU's own ``sources/`` (the files its model
description lists, so the check also proves the FMU rebuilds from what it ships), statically,
under AddressSanitizer and UndefinedBehaviorSanitizer: the state machine, bad calls, atomic
sets, parameter rules, doStep checks, save/restore and serialisation round trips, corrupted
states (bit flips, truncation, random bytes) and well-formed logging.
"""

from __future__ import annotations

import os
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest

from fmukit.compiler import find_compiler
from plant_models.build import build_arm_fmu, build_baseline_fmu, build_reference_fmu

pytestmark = pytest.mark.timeout(900)

SUITE = Path(__file__).parent / "plumbing_suite.c"
UR5 = Path(__file__).resolve().parents[2] / "plant_models" / "robots" / "ur5.urdf"
SANITIZE = ["-std=c99", "-g", "-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
SANITIZE += ["-fno-omit-frame-pointer", "-Wall", "-Wextra", "-Werror"]


@pytest.fixture(scope="module")
def c_fmus(plant_fmu: Path, native_fmu: Path, tmp_path_factory) -> dict[str, Path]:
    """Every C FMU we build: the two-link plant, an arm and its baseline, the reference
    trajectory, the native controller."""
    dist = tmp_path_factory.mktemp("dist-c-fmus")
    return {
        "TwoLinkRobot": plant_fmu,
        "ur5": build_arm_fmu(UR5, dist),
        "ur5_baseline": build_baseline_fmu(UR5, dist),
        "ReferenceTrajectory": build_reference_fmu(dist),
        "NeuroControllerNative": native_fmu,
    }


def _sources(fmu: Path, folder: Path) -> tuple[Path, list[str]]:
    """Unpack the FMU's ``sources/``; its C files from the model description (no QP solver)."""
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    root = ElementTree.parse(folder / "modelDescription.xml").getroot()
    files = [e.get("name", "") for e in root.iter("File")]
    return folder / "sources", [f for f in files if not f.startswith("daqp/")]


@pytest.mark.parametrize(
    "name", ["TwoLinkRobot", "ur5", "ur5_baseline", "ReferenceTrajectory", "NeuroControllerNative"]
)
def test_the_fmu_passes_the_plumbing_suite_under_sanitizers(c_fmus, name: str, tmp_path: Path):
    compiler = find_compiler()
    assert compiler, "a C compiler is needed (the FMUs need one too)"
    sources, files = _sources(c_fmus[name], tmp_path / "fmu")
    assert "fmi2_cosim.c" in files  # the one plumbing
    exe = tmp_path / "plumbing_suite"
    subprocess.run(
        [compiler, *SANITIZE, "-I.", "-o", str(exe), str(SUITE), *files, "-lm"],
        cwd=sources,
        check=True,
        timeout=300,
    )
    env = {"PATH": os.environ.get("PATH", ""), "ASAN_OPTIONS": "detect_leaks=1"}
    done = subprocess.run(
        [str(exe)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300, check=False
    )
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    assert "0 failure(s)" in done.stdout
    assert "runtime error" not in done.stderr  # UBSan
    assert "ERROR: AddressSanitizer" not in done.stderr


def test_no_model_file_defines_an_fmi_entry_point():
    """Outside the tests, exactly one C file implements fmi2Instantiate/fmi2DoStep (and the
    pythonfmu status shim beside it, which forwards to pythonfmu's library)."""
    root = Path(__file__).resolve().parents[2]
    defining = sorted(
        str(path.relative_to(root))
        for folder in ("fmukit", "fmu_controller", "plant_models")
        for path in (root / folder).rglob("*.c")
        if "fmi2DoStep(fmi2Component" in path.read_text(encoding="utf-8")
    )
    assert defining == ["fmu_controller/fmu/neurofmu_status_shim.c", "fmukit/csrc/fmi2_cosim.c"]
