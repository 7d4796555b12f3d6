"""The command line: exit codes, terminal table, JUnit XML and JSON reports."""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from cosim.validation import CheckResult, FmuReport, main, validate_fmu
from cosim.validation.checks import load_all
from cosim.validation.report import write_junit


def test_failed_check_gives_exit_code_1_and_reports_in_junit_and_json(test_fmus, tmp_path, capsys):
    junit, report = tmp_path / "junit.xml", tmp_path / "report.json"
    liar = test_fmus["state_liar"]
    argv = [str(liar), "--check", "state-get-set", "--check", "units"]
    code = main([*argv, "--junit", str(junit), "--json", str(report)])
    assert code == 1
    table = capsys.readouterr().out
    assert "state-get-set" in table
    assert "FAIL" in table
    assert "0 of 1 FMU(s) passed; failed: VtSpringStateLiar" in table

    suites = ET.parse(junit).getroot()
    assert suites.get("tests") == "2"
    assert suites.get("failures") == "1"
    (suite,) = suites.findall("testsuite")
    assert suite.get("name") == "VtSpringStateLiar"
    cases = {case.get("name"): case for case in suite.findall("testcase")}
    assert set(cases) == {"state-get-set", "units"}
    failure = cases["state-get-set"].find("failure")
    assert failure is not None
    assert "canGetAndSetFMUstate=true is a lie" in failure.get("message")
    assert cases["units"].find("failure") is None
    assert cases["state-get-set"].get("classname") == "VtSpringStateLiar.behaviour"

    document = json.loads(report.read_text())
    assert document["passed"] is False
    (fmu,) = document["fmus"]
    assert fmu["model"] == "VtSpringStateLiar"
    assert {c["name"]: c["verdict"] for c in fmu["checks"]} == {
        "units": "pass",
        "state-get-set": "fail",
    }


def test_passing_run_gives_exit_code_0_and_skips_are_junit_skipped(test_fmus, tmp_path):
    junit = tmp_path / "junit.xml"
    sound = str(test_fmus[None])
    code = main([sound, "--check", "model", "--check", "regression", "-q", "--junit", str(junit)])
    assert code == 0
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite.get("failures") == "0"
    assert suite.get("skipped") == "1"
    regression = next(c for c in suite.findall("testcase") if c.get("name") == "regression")
    assert regression.find("skipped") is not None


def test_a_crash_is_a_junit_failure_with_the_call_named(test_fmus, tmp_path):
    junit = tmp_path / "junit.xml"
    code = main([str(test_fmus["segfault"]), "--check", "smoke-run", "--junit", str(junit), "-q"])
    assert code == 1
    failure = ET.parse(junit).getroot().find("testsuite/testcase/failure")
    assert failure.get("message") == "host process died with signal 11 (SIGSEGV) during fmi2DoStep"


def test_a_hanging_fmu_is_killed_and_reported_with_the_call_named(extra_fmus):
    report = validate_fmu(extra_fmus["hang"], ["smoke-run", "units"], timeout=3.0, jobs=2)
    assert report.result("smoke-run").detail == "timed out after 3 s during fmi2DoStep"
    assert report.result("units").verdict == "pass"


def test_junit_survives_control_characters_in_an_fmu_message(tmp_path):
    detail = "fmi2DoStep returned fmi2Error: bad\x00\x1b[31m byte"
    result = CheckResult("smoke-run", "behaviour", "summary", "fail", detail, 0.5)
    write_junit([FmuReport("x.fmu", "X", [result])], tmp_path / "j.xml")
    failure = ET.parse(tmp_path / "j.xml").getroot().find("testsuite/testcase/failure")
    assert failure.get("message") == "fmi2DoStep returned fmi2Error: bad\ufffd\ufffd[31m byte"


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["no/such.fmu"],
        ["{fmu}", "--update-reference"],
        ["{fmu}", "--check", "no-such-check"],
        ["{fmu}", "--jobs", "0"],
    ],
)
def test_misuse_gives_exit_code_2(test_fmus, argv, capsys):
    code = main([a.format(fmu=test_fmus[None]) for a in argv])
    assert code == 2
    assert "neurofmu validate:" in capsys.readouterr().err


def test_python_dash_m_lists_every_check():
    listing = subprocess.run(
        [sys.executable, "-m", "cosim.validation", "--list-checks"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    names = [line.split()[0] for line in listing.splitlines()]
    assert names == list(load_all())
    assert len(names) == 15


def test_neurofmu_validate_subcommand_runs_the_gate(test_fmus, capsys):
    from cosim.cli import main as neurofmu

    assert neurofmu(["validate", str(test_fmus[None]), "--check", "units"]) == 0
    assert neurofmu(["validate", str(test_fmus["missing_unit"]), "--check", "units"]) == 1
    assert "failed: VtSpringMissingUnit" in capsys.readouterr().out
