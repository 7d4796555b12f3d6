"""The command line: exit codes, terminal table, JUnit XML and JSON reports."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from cosim.validation import CheckResult, FmuReport, main, validate_fmu
from cosim.validation.checks import load_all
from cosim.validation.harness import CallTracker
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
        ["{fmu}", "--memory-cycles", "0"],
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
    rows = [line.split() for line in listing.splitlines() if not line.startswith(" ")]
    clauses = [line.strip() for line in listing.splitlines() if line.startswith(" ")]
    compliance = [c for c in load_all().values() if c.kind == "compliance"]
    assert len(clauses) >= len(compliance)
    assert all(clause.startswith("FMI 2.0 §") for clause in clauses)
    assert [row[0] for row in rows] == list(load_all())
    kinds = {row[0]: row[2] for row in rows}
    assert kinds["units"] == kinds["non-finite-inputs"] == kinds["default-experiment"] == "policy"
    assert kinds["probe-step-size"] == "probe"
    assert kinds["fmpy-validation"] == kinds["instantiate"] == "compliance"


def test_neurofmu_validate_subcommand_runs_the_gate(test_fmus, capsys):
    from cosim.cli import main as neurofmu

    assert neurofmu(["validate", str(test_fmus[None]), "--check", "units"]) == 0
    missing_unit = ["validate", str(test_fmus["missing_unit"]), "--check", "units"]
    assert neurofmu(missing_unit) == 0  # a policy finding: a warning by default
    assert "WARN" in capsys.readouterr().out
    assert neurofmu([*missing_unit, "--policy", "strict"]) == 1
    assert "failed: VtSpringMissingUnit" in capsys.readouterr().out
    assert neurofmu([*missing_unit, "--strict"]) == 1


def test_an_archive_without_model_description_is_reported_once(tmp_path, capsys):
    fmu = tmp_path / "Empty.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.writestr("binaries/linux64/Empty.so", b"")
    assert main([str(fmu), "--json", str(tmp_path / "r.json")]) == 1
    out = capsys.readouterr().out
    assert out.count("the archive has no modelDescription.xml at its root") == 1
    assert "neurofmu-validate-" not in out  # no temporary paths
    (report,) = json.loads((tmp_path / "r.json").read_text())["fmus"]
    verdicts = [c["verdict"] for c in report["checks"]]
    assert verdicts[0] == "fail"
    assert report["checks"][0]["name"] == "fmu-archive"
    assert set(verdicts[1:]) == {"not-run"}
    assert len(verdicts) == len(load_all())


def test_a_file_that_is_not_a_zip_is_one_archive_failure(tmp_path):
    fmu = tmp_path / "Text.fmu"
    fmu.write_text("not a zip")
    report = validate_fmu(fmu, ["units", "smoke-run"])
    assert [(r.name, r.verdict) for r in report.results] == [
        ("fmu-archive", "fail"),
        ("units", "not-run"),
        ("smoke-run", "not-run"),
    ]
    assert report.results[0].detail.startswith("not a readable ZIP archive")


def _workers_of(job_root: Path) -> list[int]:
    """Pids of the worker processes whose job file lies under ``job_root``."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"cosim.validation.worker" in argv and any(str(job_root).encode() in a for a in argv):
            pids.append(int(entry.name))
    return pids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="reads /proc")
@pytest.mark.timeout(180)
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_stopping_the_gate_kills_its_workers_and_removes_its_temporary_folder(
    extra_fmus, tmp_path, signum
):
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch), "PYTHONPATH": str(Path.cwd())}
    argv = [sys.executable, "-m", "cosim.validation", str(extra_fmus["hang"]), "-j", "2"]
    argv += ["--check", "smoke-run", "--check", "lifecycle-twice", "--timeout", "600"]
    gate = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while True:  # until both workers hang inside fmi2DoStep (t >= 0.05 s)
        progress = list(scratch.glob("neurofmu-validate-*/*/progress"))
        if len(progress) == 2 and all(CallTracker.read(p) == "fmi2DoStep" for p in progress):
            break
        assert gate.poll() is None, "the gate ended before its workers hung"
        assert time.monotonic() < deadline, "the workers never hung"
        time.sleep(0.2)
    workers = _workers_of(scratch)
    assert len(workers) == 2
    gate.send_signal(signum)
    _, err = gate.communicate(timeout=60)
    assert gate.returncode == 128 + signum
    name = signal.Signals(signum).name
    assert f"interrupted by {name}: workers stopped, temporary files removed" in err.decode()
    assert [pid for pid in workers if _alive(pid)] == []
    assert list(scratch.iterdir()) == []
