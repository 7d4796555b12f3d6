"""The gate passes a sound FMU and fails each deliberately broken one on the right check.

These test FMUs are plain pythonfmu 0.7.0 FMUs (no status shim). pythonfmu does not check the
calling sequence: it answers every probe with fmi2OK, so each of them carries the four probe
warnings of the default policy (our own FMUs refuse those calls, see test_validate_our_fmus).
"""

from __future__ import annotations

import pytest

from cosim.validation import FmuReport, Options, validate_fmu
from cosim.validation.checks import load_all

STATIC = {
    "fmu-archive",
    "fmpy-validation",
    "co-simulation-binary",
    "start-values",
    "units",
    "default-experiment",
    "capability-flags",
    "model-structure",
}
PROBES = {
    "probe-step-before-init",
    "probe-step-after-terminate",
    "probe-step-size",
    "probe-set-fixed-parameter",
}
# checks that step the FMU past t = 0.05 s, where the "segfault" variant kills its process
STEPPING_PAST_CRASH = {
    "lifecycle-twice",
    "unload-reload",
    "exit-clean",
    "two-instances",
    "reset",
    "state-get-set",
    "state-serialize",
    "smoke-run",
    "variable-step",
    "fixed-values-unchanged",
    "state-serialize-bounds",
    "logger-calls",
}


def failing(report: FmuReport) -> set[str]:
    """Names of the checks that failed, warned or could not run, probes aside."""
    verdicts = report.verdicts()
    return {name for name, v in verdicts.items() if v not in ("pass", "skip")} - PROBES


def test_sound_fmu_passes_every_check(test_fmu_reports):
    report = test_fmu_reports[None]
    verdicts = report.verdicts()
    assert report.passed, [(r.name, r.detail) for r in report.results if not r.passed]
    assert verdicts.pop("regression") == "skip"  # no reference folder given
    assert {name for name, v in verdicts.items() if v != "pass"} == PROBES | {
        "initial-dependencies"
    }
    assert verdicts["initial-dependencies"] == "skip"  # exact outputs: no InitialUnknowns
    assert {verdicts[name] for name in PROBES} == {"warn"}  # pythonfmu accepts them all
    assert "bit-identical" in report.result("state-get-set").detail


@pytest.mark.parametrize(
    ("defect", "expected", "phrase"),
    [
        ("state_liar", {"state-get-set": "fail", "state-serialize": "fail"}, "=true is a lie"),
        # NaN from finite inputs while stepping fmi2OK: a defect (smoke-run), not a policy
        ("nan_output", {"smoke-run": "fail", "variable-step": "fail"}, "non-finite"),
        ("missing_unit", {"units": "warn"}, "damping"),
    ],
)
def test_broken_fmu_fails_exactly_the_right_checks(test_fmu_reports, defect, expected, phrase):
    report = test_fmu_reports[defect]
    assert report.passed == ("fail" not in expected.values())  # policy findings only warn
    assert failing(report) == set(expected)
    for name, verdict in expected.items():
        assert report.result(name).verdict == verdict
        assert phrase in report.result(name).detail


@pytest.mark.parametrize(
    ("defect", "checks"),
    [("missing_unit", ["units"])],
)
def test_policy_findings_fail_with_policy_strict(test_fmus, defect, checks):
    report = validate_fmu(test_fmus[defect], checks, Options(policy="strict"), jobs=2)
    assert not report.passed
    assert set(report.verdicts().values()) == {"fail"}


def test_state_liar_is_caught_right_after_the_restore(test_fmu_reports):
    detail = test_fmu_reports["state_liar"].result("state-get-set").detail
    assert detail.startswith("canGetAndSetFMUstate=true is a lie")
    assert "differs at t=" in detail


def test_nan_output_names_the_signal_and_the_first_bad_time(test_fmu_reports):
    # the energy output turns NaN once t > 0.1 s: the first sample after it is t = 0.11 s
    detail = test_fmu_reports["nan_output"].result("smoke-run").detail
    assert detail.startswith("energy is nan at t=0.11")


def test_crashing_fmu_is_reported_per_check_and_the_validator_survives(test_fmu_reports):
    report = test_fmu_reports["segfault"]
    assert failing(report) == STEPPING_PAST_CRASH
    for name in STEPPING_PAST_CRASH:
        assert report.result(name).verdict == "fail"
        detail = report.result(name).detail
        assert detail == "host process died with signal 11 (SIGSEGV) during fmi2DoStep"
    verdicts = report.verdicts()
    assert all(verdicts[name] == "pass" for name in STATIC)
    # one step only, at t = 0, before the crash condition: the check itself passes
    assert verdicts["non-finite-inputs"] == "pass"


def test_every_check_ran_in_its_own_worker(test_fmu_reports):
    # a crash in one check did not stop the next: every check has a result and a duration
    report = test_fmu_reports["segfault"]
    assert len(report.results) == len(load_all())
    assert all(r.duration > 0 for r in report.results)


def test_pythonfmu_default_state_handling_is_caught_as_a_lie(extra_fmus):
    # pythonfmu's default state saves only registered variables; x and ẋ live in
    # attributes behind getters, so the restored outputs are those of the later time
    report = validate_fmu(extra_fmus["default_state"], ["state-get-set", "state-serialize"], jobs=2)
    for name in ("state-get-set", "state-serialize"):
        assert report.result(name).verdict == "fail"
        assert "=true is a lie" in report.result(name).detail


def test_an_exception_on_a_nan_input_is_fatal_and_fails_the_check(extra_fmus):
    report = validate_fmu(
        extra_fmus["raises_on_nan"], ["non-finite-inputs"], Options(policy="strict")
    )
    assert report.result("non-finite-inputs").verdict == "fail"
    detail = report.result("non-finite-inputs").detail
    assert detail.startswith("force=nan: fmi2DoStep returned fmi2Fatal")
    assert detail.endswith("(fatal: expected fmi2Error and a usable process)")


def test_pythonfmu_logs_an_escaped_exception_with_a_null_category(extra_fmus):
    # pythonfmu 0.7.0 reports the exception (fmi2Fatal) through the logger with category NULL;
    # logger-calls sees it in the check that provoked it
    report = validate_fmu(extra_fmus["raises_on_nan"], ["non-finite-inputs", "logger-calls"])
    result = report.result("logger-calls")
    assert result.verdict == "fail"
    assert "in non-finite-inputs; first, in non-finite-inputs: category NULL in a fmi2Fatal " in (
        result.detail
    )
    assert "Fatal py exception encountered" in result.detail
