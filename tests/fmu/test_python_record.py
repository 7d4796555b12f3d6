"""The Python record the controller FMU's shim reads, and ``neurofmu fmu-python`` that prints it."""

from __future__ import annotations

import json
import sys
import sysconfig
import venv
from pathlib import Path

import numpy
import pytest
import scipy

from cosim.cli import main
from fmu_controller.fmu import neurofmu_python_record as python_record

pytestmark = pytest.mark.timeout(120)


def test_this_interpreter_is_described_as_the_shim_needs(capsys: pytest.CaptureFixture[str]):
    assert main(["fmu-python"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["version"] == f"{sys.version_info.major}.{sys.version_info.minor}"
    assert record["base_prefix"] == sys.base_prefix
    assert Path(record["libpython"]).is_file()
    assert Path(record["libpython"]).name == sysconfig.get_config_var("INSTSONAME")
    assert (Path(record["stdlib"]) / "os.py").is_file()
    for module in (numpy, scipy):  # their folders are the import roots, not the packages
        assert str(Path(module.__file__).parents[1]) in record["site_packages"]
    assert record["missing"] == []


def test_an_interpreter_without_the_runtime_modules_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    venv.create(tmp_path / "bare", with_pip=False)
    python = tmp_path / "bare" / "bin" / "python"
    assert main(["fmu-python", "--python", str(python)]) == 1
    captured = capsys.readouterr()
    record = json.loads(captured.out)
    assert record["missing"] == list(python_record.RUNTIME_MODULES)
    assert record["site_packages"] == []
    assert captured.err == f"neurofmu: error: numpy, scipy, daqp not importable by {python}\n"


@pytest.mark.parametrize("python", ["/nonexistent/python3", "/bin/true"])
def test_what_is_not_a_python_is_a_one_line_error(python: str, capsys: pytest.CaptureFixture[str]):
    assert main(["fmu-python", "--python", python]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith(f"neurofmu: error: --python {python}: ")
    assert captured.err.count("\n") == 1


def test_an_interpreter_without_shared_libpython_is_refused():
    record = {**python_record.describe(), "libpython": None}
    assert python_record.problem(record) == (
        f"{sys.executable} has no shared libpython (needs --enable-shared)"
    )
