"""Fixtures of the validator's tests: the test FMUs, built once, and their validation reports.

Each FMU is validated once per session (all checks, two worker processes at a time); the tests
then look at the shared reports, which keeps the suite well inside its time budget.
"""

from __future__ import annotations

from pathlib import Path

import c_test_fmus
import pytest
from validate_test_fmus import DEFECTS, build

from cosim.validation import FmuReport, Options, validate_fmu

REFERENCE_DIR = Path(__file__).resolve().parents[1] / "reference"
JOBS = 2


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str | None, Path]:
    """The sound spring FMU (key ``None``) and its four broken variants, by defect."""
    folder = tmp_path_factory.mktemp("validate-fmus")
    return {defect: build(defect, folder) for defect in DEFECTS}


@pytest.fixture(scope="session")
def extra_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The variants checked only by the checks they concern: hang, default_state, ..."""
    folder = tmp_path_factory.mktemp("validate-extra")
    return {defect: build(defect, folder) for defect in ("hang", "default_state", "raises_on_nan")}


@pytest.fixture(scope="session")
def test_fmu_reports(test_fmus: dict[str | None, Path]) -> dict[str | None, FmuReport]:
    """Every check on every test FMU (no reference results)."""
    return {defect: validate_fmu(fmu, jobs=JOBS) for defect, fmu in test_fmus.items()}


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    """``tests/reference``: the reference results of our two FMUs."""
    return REFERENCE_DIR


@pytest.fixture(scope="session")
def our_fmu_reports(
    plant_fmu: Path, controller_fmu: Path, native_fmu: Path
) -> dict[str, FmuReport]:
    """The full gate, ``--policy strict``, on our three FMUs.

    The plant and the Python controller are compared with their references in
    ``tests/reference``; the native controller has none of its own (its regression check is not
    applicable: its agreement with the Python FMU is tested in ``tests/fmu``).
    """
    strict = Options(reference=str(REFERENCE_DIR), policy="strict")
    reports = {
        fmu.stem: validate_fmu(fmu, options=strict, jobs=JOBS)
        for fmu in (plant_fmu, controller_fmu)
    }
    native = validate_fmu(native_fmu, options=Options(policy="strict"), jobs=JOBS)
    reports[native.model] = native
    return reports


@pytest.fixture(scope="session")
def c_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every variant of the C test FMU (``c_test_fmus.py``), compiled once per session."""
    folder = tmp_path_factory.mktemp("validate-c-fmus")
    return {variant: c_test_fmus.build(variant, folder) for variant in c_test_fmus.VARIANTS}


@pytest.fixture(scope="session")
def sound_c_reports(c_fmus: dict[str, Path]) -> dict[str, FmuReport]:
    """The whole gate (default policy) on the three sound C variants."""
    return {
        variant: validate_fmu(c_fmus[variant], jobs=JOBS, timeout=60)
        for variant in ("sound", "terminates", "feedthrough")
    }


@pytest.fixture(scope="session")
def defect_c_reports(c_fmus: dict[str, Path]) -> dict[str, FmuReport]:
    """The whole gate (default policy) on each C variant of ``c_test_fmus.FAILED_BY``."""
    return {
        variant: validate_fmu(c_fmus[variant], jobs=JOBS, timeout=60)
        for variant in c_test_fmus.FAILED_BY
    }
