"""The C sources that ``NeuroControllerNative.fmu`` ships under ``sources/``.

Compiled the way an importer on another platform would, from ``buildDescription.xml`` alone:
into a shared library that must behave exactly like the shipped binary (the FMI checks under
the sanitizers are the plumbing suite's, ``tests/fmukit``, run on every C FMU we build).
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest
from controller_fmu_harness import Unpacked, controller, open_loop_inputs

from fmukit.compiler import find_compiler

pytestmark = pytest.mark.timeout(600)


def compiler() -> str:
    found = find_compiler()
    assert found, "a C compiler is needed (the FMUs need one too)"
    return found


def build_recipe(sources: Path) -> tuple[list[str], list[str], list[str]]:
    """(source files, -D flags, -I flags) of ``buildDescription.xml``."""
    root = ElementTree.parse(sources / "buildDescription.xml").getroot()
    files = [e.get("name") for e in root.iter("SourceFile")]
    defines = [f"-D{e.get('name')}" for e in root.iter("PreprocessorDefinition")]
    includes = [f"-I{e.get('name')}" for e in root.iter("IncludeDirectory")]
    return files, defines, includes  # type: ignore[return-value]


@pytest.fixture(scope="module")
def sources(native_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("native-sources")
    with zipfile.ZipFile(native_fmu) as archive:
        archive.extractall(folder, [n for n in archive.namelist() if n.startswith("sources/")])
    return folder / "sources"


def test_sources_compile_from_the_build_description_into_the_same_fmu(
    sources: Path, unpacked_native: Unpacked, tmp_path: Path
):
    files, defines, includes = build_recipe(sources)
    library = tmp_path / "NeuroControllerNative.so"
    command = [compiler(), "-std=c99", "-O1", "-shared", "-fPIC", *defines, *includes]
    subprocess.run(
        [*command, "-o", str(library), *files, "-lm"], cwd=sources, check=True, timeout=300
    )
    rebuilt = Unpacked.of(unpacked_native.path, tmp_path / "unpacked")
    shutil.copy(library, Path(rebuilt.directory) / "binaries" / "linux64" / library.name)
    rows = {}
    for name, fmu in (("shipped", unpacked_native), ("rebuilt", rebuilt)):
        with controller(fmu, logging=False) as c:
            assert c.initialize({"mode": 0}, open_loop_inputs(0.0)) == 0, c.errors()
            rows[name] = []
            for _ in range(100):
                c.set(open_loop_inputs(c.time))
                assert c.step(0.002) == 0, c.errors()
                rows[name].append(c.outputs())
    assert rows["rebuilt"] == rows["shipped"]
