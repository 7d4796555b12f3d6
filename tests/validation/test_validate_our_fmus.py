"""The gate on our own FMUs, with the reference results kept in ``tests/reference``.

A change that alters the plant's or the controller's numbers fails ``test_..._reference``;
if the change is intended, rewrite the reference deliberately (see docs/validate.md)::

    neurofmu validate dist/NeuroController.fmu --reference tests/reference --update-reference \\
        --check regression
"""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.validation import FmuReport
from cosim.validation.regression import find_reference, read_csv

MODELS = ("TwoLinkRobot", "NeuroController")  # the ones with a reference of their own


def _problems(report: FmuReport) -> list[str]:
    """ "check: detail" of every check that did not pass."""
    return [f"{r.name}: {r.detail}" for r in report.results if not r.passed]


@pytest.mark.parametrize("model", [*MODELS, "NeuroControllerNative"])
def test_our_fmu_passes_every_check_with_policy_strict(our_fmu_reports, model):
    report = our_fmu_reports[model]
    assert _problems(report) == []
    assert report.passed
    verdicts = report.verdicts()
    expected_skips = {"initial-exact-outputs"}  # every output is calculated
    if model == "NeuroControllerNative":
        expected_skips.add("regression")
    assert {name for name, v in verdicts.items() if v != "pass"} == expected_skips


@pytest.mark.parametrize("model", MODELS)
def test_our_fmu_reproduces_its_reference(our_fmu_reports, model):
    result = our_fmu_reports[model].result("regression")
    assert result.verdict == "pass", result.detail
    signals = result.data["signals"]
    assert signals
    assert all(row["passed"] for row in signals)


@pytest.mark.parametrize("model", MODELS)
def test_reference_files_follow_the_cross_check_rules(
    model, reference_dir: Path, plant_fmu: Path, controller_fmu: Path
):
    from fmpy import read_model_description

    fmu = {"TwoLinkRobot": plant_fmu, "NeuroController": controller_fmu}[model]
    md = read_model_description(str(fmu))
    variables = {v.name: v for v in md.modelVariables}
    files = find_reference(reference_dir, model)
    assert files is not None
    for path in (files.inputs, files.ref, files.opt, files.tolerances):
        assert path.is_file(), path
    for path in (files.inputs, files.ref):
        assert path.stat().st_size < 1024**2  # cross-check limit: 1 MB per CSV
        assert path.read_text().splitlines()[0].startswith('"time",')
    inputs, _, _ = read_csv(files.inputs)
    assert sorted(inputs) == sorted(n for n, v in variables.items() if v.causality == "input")
    signals, times, _ = read_csv(files.ref)
    assert all(variables[name].causality == "output" for name in signals)
    assert times[0] == 0.0


@pytest.mark.parametrize("model", [*MODELS, "NeuroControllerNative"])
def test_our_outputs_are_calculated_and_declare_their_dependencies(
    model, plant_fmu: Path, controller_fmu: Path, native_fmu: Path
):
    # an output computed during initialization is not initial="exact" (FMI 2.0 §2.2.7); every
    # output says on which inputs it depends, while stepping and after initialization (§2.2.8)
    from fmpy import read_model_description

    fmu = {"TwoLinkRobot": plant_fmu, "NeuroController": controller_fmu}.get(model, native_fmu)
    md = read_model_description(str(fmu))
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [v.name for v in outputs if v.initial != "calculated"] == []
    initial = {u.variable.name: u for u in md.initialUnknowns}
    assert sorted(initial) == sorted(v.name for v in outputs)
    assert [u.variable.name for u in md.outputs if u.dependencies is None] == []
    assert [name for name, u in initial.items() if u.dependencies is None] == []


@pytest.mark.parametrize("model", [*MODELS, "NeuroControllerNative"])
def test_every_log_category_named_in_our_binaries_is_declared(
    model, plant_fmu: Path, controller_fmu: Path, native_fmu: Path
):
    # a category string compiled into the FMU's libraries (the status shim's fatal message
    # included) is one that <LogCategories> declares
    import re
    import zipfile

    from fmpy import read_model_description

    fmu = {"TwoLinkRobot": plant_fmu, "NeuroController": controller_fmu}.get(model, native_fmu)
    declared = {c.name for c in read_model_description(str(fmu)).logCategories}
    with zipfile.ZipFile(fmu) as archive:
        binaries = [archive.read(n) for n in archive.namelist() if n.startswith("binaries/")]
    named = {m.decode() for data in binaries for m in re.findall(rb"\blog[A-Z][A-Za-z]+", data)}
    assert named, "no category found: the pattern no longer matches the binaries"
    assert sorted(named - declared) == []


def test_a_controller_that_cannot_start_logs_why_with_a_category(
    controller_fmu: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
):
    # a Python without scipy: the FMU refuses to instantiate, and says why in a well-formed
    # logger call (the workers inherit the environment)
    from cosim.validation import validate_fmu

    fake = tmp_path / "scipy"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise ImportError('no scipy in this Python')\n")
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    report = validate_fmu(controller_fmu, ["instantiate", "logger-calls"], timeout=120)
    assert "no scipy in this Python" in report.result("instantiate").detail
    # its own life cycle cannot run without an instance; the calls it saw were well formed
    logger = report.result("logger-calls")
    assert logger.verdict != "fail", logger.detail
    assert "NULL" not in logger.detail


def test_the_velocity_preset_declares_the_dependencies_it_has(tmp_path: Path):
    # at the velocity level the tracking error Δ* = θ̇ − v* also depends on q and q*, and the
    # exact compensator (43) makes u depend on dx: the declaration covers every configuration
    from cosim.validation import Options, validate_fmu
    from fmu_controller.native_fmu.build import build_native_controller_fmu

    fmu = build_native_controller_fmu(tmp_path, preset="velocity", compensator="exact")
    checks = ["dependencies", "initial-dependencies", "initial-exact-outputs"]
    report = validate_fmu(fmu, checks, Options(policy="strict"), jobs=2)
    assert _problems(report) == []
    assert report.result("initial-dependencies").verdict == "pass"
