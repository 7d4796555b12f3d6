"""The gate on small C FMUs: sound ones raise no alarm, each defect fails the right check.

The sound variants reproduce what the Modelica Reference-FMUs do (they cannot be fetched in
CI): a slave that ends its run with ``fmi2Discard`` + ``fmi2Terminated`` (Stair), a
feed-through without units that passes NaN on (Feedthrough). See ``c_test_fmus.py``.
"""

from __future__ import annotations

import c_test_fmus
import pytest

from cosim.validation import FmuReport, Options, validate_fmu

pytestmark = pytest.mark.timeout(300)  # every test starts worker processes

PROBES = (
    "probe-step-before-init",
    "probe-step-after-terminate",
    "probe-step-size",
    "probe-set-fixed-parameter",
)


def not_passing(report: FmuReport) -> dict[str, str]:
    """Check name -> verdict of every check that neither passed nor was not applicable."""
    return {r.name: r.verdict for r in report.results if r.verdict not in ("pass", "skip")}


def test_sound_c_fmu_passes_every_check_even_strict(sound_c_reports, c_fmus):
    report = sound_c_reports["sound"]
    assert not_passing(report) == {}
    assert report.result("regression").verdict == "skip"  # no reference folder
    for name in PROBES:  # refused with the FMU's own message
        assert "fmi2Error" in report.result(name).detail
    assert "is not allowed when the instance is instantiated" in (
        report.result("probe-step-before-init").detail
    )
    strict = validate_fmu(c_fmus["sound"], ["units", *PROBES], Options(policy="strict"), jobs=2)
    assert strict.passed


def test_a_slave_that_terminates_with_discard_passes_and_says_where(sound_c_reports):
    report = sound_c_reports["terminates"]
    assert report.passed, not_passing(report)
    assert not_passing(report) == {}
    ended = "the slave ended the run at t=0.305 (fmi2Discard with fmi2Terminated = true)"
    # 50 steps of 0.01 s would reach 0.5 s: every run that goes past 0.305 s ends there
    for name in ("lifecycle-twice", "unload-reload", "two-instances", "reset", "smoke-run"):
        assert ended in report.result(name).detail, name
    assert report.result("smoke-run").detail.startswith("30 steps of 0.01 s to t=0.3:")
    assert report.result("state-get-set").verdict == "pass"  # its snapshot at t=0.25 is earlier


def test_a_discard_without_termination_makes_the_checks_inconclusive(c_fmus):
    # a step past 0.305 s is completed only in part: no run takes the steps its check needs
    checks = ["lifecycle-twice", "reset", "state-get-set", "smoke-run", "variable-step"]
    report = validate_fmu(c_fmus["discards"], checks, jobs=2)
    assert report.passed, not_passing(report)  # nothing shown to be wrong
    ended = (
        "fmi2DoStep(t=0.3, h=0.01) returned fmi2Discard without fmi2Terminated (last successful "
        "time 0.305); the run ends there (a retry with a smaller step needs a state recorded "
        "before the step)"
    )
    for name in ("lifecycle-twice", "reset", "state-get-set", "smoke-run"):
        result = report.result(name)
        assert result.verdict == "inconclusive", name
        assert result.detail.startswith("inconclusive: "), name
        assert result.detail.endswith(ended), name
    # it claims no variable step size: that check does not apply
    assert report.result("variable-step").verdict == "skip"
    strict = validate_fmu(c_fmus["discards"], checks[:2], Options(policy="strict"), jobs=2)
    assert strict.verdicts() == {"lifecycle-twice": "fail", "reset": "fail"}


def test_a_feedthrough_without_units_accepting_nan_warns_by_default(sound_c_reports, c_fmus):
    report = sound_c_reports["feedthrough"]
    assert report.passed
    assert not_passing(report) == {"units": "warn", "non-finite-inputs": "warn"}
    assert report.result("units").detail.startswith("3 of 3 Reals have neither a unit")
    assert "u=nan (outputs afterwards: y non-finite)" in report.result("non-finite-inputs").detail
    strict = validate_fmu(
        c_fmus["feedthrough"], ["units", "non-finite-inputs"], Options(policy="strict"), jobs=2
    )
    assert not strict.passed
    assert strict.verdicts() == {"units": "fail", "non-finite-inputs": "fail"}


def test_globals_surviving_terminate_are_caught_with_the_library_held(c_fmus):
    report = validate_fmu(
        c_fmus["globals"], ["lifecycle-twice", "two-instances", "unload-reload"], jobs=2
    )
    lifecycle = report.result("lifecycle-twice")
    assert lifecycle.verdict == "fail"
    # the second instance starts from the first one's end state y(0.5 s) = 1 - exp(-5)
    assert lifecycle.detail.startswith(
        "the second life cycle with the library held loaded (state left in globals?) differs: "
        "y differs at t=0: 0.0 vs 0.99326205300091"
    )
    assert report.result("two-instances").verdict == "fail"
    # fmpy's dlclose wipes the globals: the unload/reload check alone would not see it
    unload = report.result("unload-reload")
    assert unload.verdict == "pass"
    assert "(the library was unloaded in between)" in unload.detail


def test_a_guid_mismatch_fails_instantiate_once_with_the_fmus_message(c_fmus):
    report = validate_fmu(c_fmus["guid"], jobs=2)
    instantiate = report.result("instantiate")
    assert instantiate.verdict == "fail"
    assert instantiate.detail.startswith("fmi2Instantiate returned NULL: GUID {8c4e810f-")
    assert "does not match the GUID" in instantiate.detail
    need_instance = {r.name for r in report.results if r.group in ("behaviour", "probes")}
    need_instance -= {"instantiate", "initial-dependencies"}  # the latter: no InitialUnknowns
    for name in need_instance:
        result = report.result(name)
        assert (result.verdict, result.detail) == (
            "not-run",
            "not run: instantiation failed (see instantiate)",
        ), name
    assert [r.name for r in report.results if r.verdict == "fail"] == ["instantiate"]
    assert not report.passed


def test_a_missing_optional_export_fails_only_the_checks_that_need_it(c_fmus):
    report = validate_fmu(c_fmus["no_serialize"], jobs=2)
    assert not_passing(report) == {
        "co-simulation-binary": "fail",
        "state-serialize": "fail",
        "state-serialize-bounds": "fail",
    }
    assert report.result("co-simulation-binary").detail == (
        "library does not export fmi2SerializedFMUstateSize, fmi2SerializeFMUstate, "
        "fmi2DeSerializeFMUstate"
    )
    for name in ("state-serialize", "state-serialize-bounds"):
        assert report.result(name).detail == (
            "the FMU's library does not export fmi2SerializedFMUstateSize"
        )
    assert report.result("state-get-set").verdict == "pass"


def test_a_crash_at_unload_or_exit_is_caught(c_fmus):
    report = validate_fmu(c_fmus["exit_crash"], ["lifecycle-twice", "exit-clean", "unload-reload"])
    assert report.result("lifecycle-twice").verdict == "pass"  # the library stays loaded
    assert report.result("exit-clean").detail == (
        "after a complete life cycle the host process died with signal 6 (SIGABRT) at its "
        "normal exit (finalisers, atexit handlers, static destructors)"
    )
    assert report.result("unload-reload").detail == (
        "host process died with signal 6 (SIGABRT) after fmi2FreeInstance returned"
    )


@pytest.mark.parametrize(
    ("variant", "probe", "answer"),
    [
        # each defective variant answers the call with fmi2OK (see c_test_fmus.py)
        ("step_before_init", "probe-step-before-init", "after fmi2Instantiate: fmi2OK ("),
        ("step_after_terminate", "probe-step-after-terminate", "after fmi2Terminate: fmi2OK ("),
        (
            "any_step_size",
            "probe-step-size",
            "accepted h = 0, -h, NaN (h=0: fmi2OK, h=-h: fmi2OK, h=NaN: fmi2OK)",
        ),
        ("fixed_applied", "probe-set-fixed-parameter", "fmi2OK, then tau reads 0.2 (silently"),
    ],
)
def test_each_probe_warns_by_default_and_fails_strict(c_fmus, variant, probe, answer):
    report = validate_fmu(c_fmus[variant], [probe])
    result = report.result(probe)
    assert result.verdict == "warn"
    assert answer in result.detail
    assert result.detail.endswith("(a robust FMU refuses it with fmi2Error)")
    assert report.passed
    strict = validate_fmu(c_fmus[variant], [probe], Options(policy="strict"))
    assert strict.result(probe).verdict == "fail"
    # the sound FMU refuses the same call
    assert validate_fmu(c_fmus["sound"], [probe], Options(policy="strict")).passed


def test_a_crash_during_a_probe_always_fails(c_fmus):
    report = validate_fmu(c_fmus["crash_before_init"], ["probe-step-before-init"])
    result = report.result("probe-step-before-init")
    assert result.verdict == "fail"  # under the default policy
    assert result.detail == "host process died with signal 11 (SIGSEGV) during fmi2DoStep"


def test_a_probe_that_corrupts_a_later_run_always_fails(c_fmus):
    # the globals variant carries y into every later instance: the run after the probe differs
    report = validate_fmu(c_fmus["globals"], ["probe-step-size"])
    result = report.result("probe-step-size")
    assert result.verdict == "fail"
    assert "afterwards a new instance's run differs from the run before the probe" in result.detail


def test_a_model_structure_naming_a_missing_variable_is_reported_once(c_fmus):
    report = validate_fmu(c_fmus["structure_unknown"], jobs=2)
    failed = {r.name: r.detail for r in report.results if r.verdict == "fail"}
    assert failed == {
        "fmu-archive": "modelDescription.xml cannot be read: list index out of range",
        "model-structure": "2 problem(s): Outputs: Unknown index='7' names no variable "
        "(there are 3); Outputs omits the output(s) y",
    }
    others = [r for r in report.results if r.name not in failed]
    assert {r.verdict for r in others} == {"not-run"}


def test_a_model_structure_omitting_an_output_fails_in_fmpy_and_our_check(c_fmus):
    report = validate_fmu(
        c_fmus["structure_missing_output"], ["fmpy-validation", "model-structure"]
    )
    assert "ModelStructure/Outputs must have exactly one entry" in (
        report.result("fmpy-validation").detail
    )
    assert report.result("model-structure").detail == (
        "1 problem(s): Outputs omits the output(s) y"
    )


def test_a_non_finite_input_passed_through_stays_a_policy_finding(c_fmus, tmp_path):
    """The feedthrough variant (y = u) driven with u = NaN from its reference inputs: the NaN
    output is the input passed on, which FMI allows — smoke-run only warns, naming the input."""
    fmu = c_fmus["feedthrough"]
    model = c_test_fmus.model_identifier("feedthrough")
    folder = tmp_path / "ref" / model
    folder.mkdir(parents=True)
    (folder / f"{model}_in.csv").write_text('"time","u"\n0.0,nan\n10.0,nan\n')
    report = validate_fmu(fmu, ["smoke-run"], Options(reference=str(tmp_path / "ref")), jobs=1)
    result = report.result("smoke-run")
    assert result.verdict == "warn", result.detail
    assert "an input is non-finite" in result.detail
