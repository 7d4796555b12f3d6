"""The plant FMU's package: fmpy validation, the binding interface, model description, build."""

from __future__ import annotations

import hashlib
import math
import shutil
import subprocess
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from plant_models.build import build_plant_fmu
from plant_models.parameters import RobotParameters

REQUIRED = {
    "input": ["tau[1]", "tau[2]"],
    "output": ["theta[1]", "theta[2]", "dtheta[1]", "dtheta[2]", "ddtheta[1]", "ddtheta[2]",
               "energy"],
    "parameter": ["m[1]", "m[2]", "l[1]", "l[2]", "r[1]", "r[2]", "v[1]", "v[2]", "k[1]", "k[2]",
                  "eps", "g", "theta0[1]", "theta0[2]", "dtheta0[1]", "dtheta0[2]", "t_change",
                  "m_after[1]", "m_after[2]", "l_after[1]", "l_after[2]", "D", "h_internal",
                  "torque_limit", "noise_std", "noise_seed"],
}  # fmt: skip


def test_fmpy_validation_reports_no_problems(plant_fmu):
    assert validate_fmu(str(plant_fmu)) == []


def test_interface_names_and_causalities(plant_fmu):
    md = read_model_description(str(plant_fmu))
    causality = {v.name: v.causality for v in md.modelVariables}
    for kind, names in REQUIRED.items():
        for name in names:
            assert causality.get(name) == kind, name


def test_model_description_is_complete(plant_fmu):
    md = read_model_description(str(plant_fmu))
    cs = md.coSimulation
    assert cs.modelIdentifier == "TwoLinkRobot"
    assert cs.canGetAndSetFMUstate
    assert cs.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize
    assert md.variableNamingConvention == "structured"
    assert md.defaultExperiment.stopTime is not None
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description
        if v.type == "Real":
            assert v.unit in units or v.name == "noise_std", v.name
    defaults = dict(RobotParameters().scalar_items())
    for v in md.modelVariables:
        if v.causality == "parameter":
            start = float(v.start) if v.type == "Real" else int(v.start)
            assert start == defaults[v.name] or (math.isinf(start) and math.isinf(defaults[v.name]))
    assert {u.variable.name for u in md.initialUnknowns} == set(REQUIRED["output"])
    feedthrough = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert feedthrough["ddtheta[1]"] == ["tau[1]", "tau[2]"]
    assert feedthrough["theta[1]"] == []


@pytest.mark.timeout(300)
def test_fmu_ships_binary_and_sources_that_compile(plant_fmu, tmp_path):
    with zipfile.ZipFile(plant_fmu) as zf:
        names = set(zf.namelist())
        zf.extractall(tmp_path)
    assert "binaries/linux64/TwoLinkRobot.so" in names
    assert {"sources/twolinkrobot.c", "sources/twolinkrobot.h", "sources/fmi2Functions.h"} <= names
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.fail("no C compiler on this machine")
    result = subprocess.run(
        [compiler, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2", "-shared",
         "-fPIC", "-o", str(tmp_path / "again.so"), "twolinkrobot.c", "-lm"],
        cwd=tmp_path / "sources", capture_output=True, text=True, check=False, timeout=240,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr


def test_build_is_deterministic_and_idempotent(plant_fmu, tmp_path):
    again = build_plant_fmu(tmp_path)
    assert (
        hashlib.sha256(again.read_bytes()).digest()
        == hashlib.sha256(plant_fmu.read_bytes()).digest()
    )
    with zipfile.ZipFile(again) as zf:
        assert all(info.date_time == (1980, 1, 1, 0, 0, 0) for info in zf.infolist())
