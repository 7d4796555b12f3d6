"""The FMU does what its model description declares: one C FMU per defect, failed by one check.

Each variant of ``c_test_fmus.FAILED_BY`` differs from the sound lag by one defect (see the
``VT_*`` macros in ``c_fmu/vt_lag.c``); the whole gate must fail it by exactly the named check,
with a detail that says what was expected and what was seen. The sound variants pass the same
checks (``test_validate_c_fmus.test_sound_c_fmu_passes_every_check_even_strict``).
"""

from __future__ import annotations

import re

import c_test_fmus
import pytest

from cosim.validation import Options, validate_fmu

pytestmark = pytest.mark.timeout(300)  # every test starts worker processes


def test_each_defect_is_failed_by_its_check_alone(defect_c_reports):
    for variant, check in c_test_fmus.FAILED_BY.items():
        report = defect_c_reports[variant]
        others = {
            r.name: r.verdict
            for r in report.results
            if r.name != check and r.verdict not in ("pass", "skip")
        }
        assert others == {}, variant
        expected = "warn" if variant == "undeclared_category" else "fail"
        assert report.result(check).verdict == expected, (variant, report.result(check).detail)


@pytest.mark.parametrize(
    ("variant", "phrases"),
    [
        # the binary starts from tau = 0.2; the model description says 0.1
        (
            "start_mismatch",
            ["right after fmi2EnterInitializationMode", "tau: expected 0.1, read 0.2"],
        ),
        # initialization sets y = u/2 with u = 1, y is declared exact with start 0
        (
            "exact_output_changes",
            [
                "after fmi2ExitInitializationMode",
                "y: expected 0.0, read 0.5",
                'initial="calculated" (or "approx") and listed in <InitialUnknowns>',
            ],
        ),
        # tau = 0.2 (twice its start) is accepted and ignored
        ("parameter_ignored", ["tau: set 0.2 (fmi2OK), read back 0.1"]),
        # tau grows by 0.1 % in every step of 0.01 s
        ("fixed_drifts", ["tau (parameter, fixed): 0.1 after initialization, 0.1001 at t=0.01"]),
        # y = u, with u set from its start 1 to 2
        (
            "undeclared_feedthrough",
            [
                "an output read without a step after an input was set",
                'y changed (u: 1.0 → 2.0; y: 1.0 → 2.0) but its dependencies="" do not list u',
            ],
        ),
        # the same, set during initialization mode
        (
            "undeclared_initial_dependence",
            [
                "read after fmi2ExitInitializationMode, an input set in initialization mode",
                'y changed (u: 1.0 → 2.0; y: 1.0 → 2.0) but its dependencies="" do not list u',
            ],
        ),
        (
            "null_category",
            ["category NULL in a fmi2OK message 'instantiated'", "expected a string"],
        ),
        (
            "undeclared_category",
            ["not declared in <LogCategories> (2 declared) used: 'logVerbose'"],
        ),
        # a zero written right after the 48-byte state (5 doubles and 2 ints)
        (
            "serialize_overrun",
            [
                "outside the 48 bytes fmi2SerializedFMUstateSize announced",
                "1 byte(s) after its end changed (the first at offset 48: 0xa5 → 0x00)",
            ],
        ),
        # the second step of the pattern h, h/2, ... (h = 0.01 s) is the first of a new size
        (
            "discard_new_size",
            [
                "canHandleVariableCommunicationStepSize=true but a step of 0.005 s at t=0.01 was "
                "completed only in part (expected fmi2OK, or fmi2Discard with fmi2Terminated",
            ],
        ),
    ],
)
def test_the_detail_says_what_was_expected_and_what_was_seen(defect_c_reports, variant, phrases):
    detail = defect_c_reports[variant].result(c_test_fmus.FAILED_BY[variant]).detail
    for phrase in phrases:
        assert phrase in detail


def test_a_leak_of_1_mb_per_cycle_is_measured_as_such(defect_c_reports):
    result = defect_c_reports["leaks"].result("memory-freed")
    per_cycle = float(re.search(r"\(([\d.]+) MB per cycle\)", result.detail).group(1))
    assert 0.9 < per_cycle < 1.2  # the variant leaks 1 MiB = 1.0 MB per cycle
    assert "expected at most 16 MB in all, whatever the number of cycles" in result.detail


def test_the_memory_bound_does_not_grow_with_the_cycles(c_fmus):
    # 8 cycles leak 8 MB, within the bound: the bound is not scaled by the number of cycles
    few = validate_fmu(c_fmus["leaks"], ["memory-freed"], Options(memory_cycles=8))
    assert few.result("memory-freed").verdict == "pass"
    sound = validate_fmu(c_fmus["sound"], ["memory-freed"], Options(memory_cycles=200))
    assert sound.result("memory-freed").verdict == "pass"


def test_a_null_category_in_any_check_fails_logger_calls(defect_c_reports):
    # the variant logs at every instantiation: every check that instantiates saw it
    detail = defect_c_reports["null_category"].result("logger-calls").detail
    assert re.match(r"\d+ logger call\(s\) with a NULL argument", detail)
    for name in ("instantiate", "lifecycle-twice", "unload-reload"):
        assert name in detail


def test_a_null_category_fails_even_when_logger_calls_runs_alone(c_fmus):
    report = validate_fmu(c_fmus["null_category"], ["logger-calls"])
    assert report.result("logger-calls").verdict == "fail"
    detail = report.result("logger-calls").detail
    # one life cycle, one instantiation: one message
    assert detail.startswith("1 logger call(s) with a NULL argument")
    assert "in logger-calls; first, in logger-calls:" in detail


def test_an_undeclared_category_fails_with_policy_strict(c_fmus):
    report = validate_fmu(c_fmus["undeclared_category"], ["logger-calls"], Options(policy="strict"))
    assert report.result("logger-calls").verdict == "fail"
    sound = validate_fmu(c_fmus["sound"], ["logger-calls"], Options(policy="strict"))
    assert sound.passed
