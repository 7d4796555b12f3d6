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
    expected_skips = {"regression"} if model == "NeuroControllerNative" else set()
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
