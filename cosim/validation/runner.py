"""Run each check in a fresh worker process and turn a dying worker into a failed check.

A worker that dies from a signal is reported as "host process died with signal 11 (SIGSEGV)
during fmi2DoStep", the call read from the worker's progress file; a worker that hangs is
killed after ``timeout`` seconds. The validator itself never loads the FMU's binary.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .checks import Options, load_all
from .harness import RETURNED, CallTracker

__all__ = ["CheckResult", "FmuReport", "validate_fmu"]

_PACKAGE_ROOT = Path(__file__).resolve().parents[2]  # the folder holding the cosim package


@dataclass
class CheckResult:
    """Verdict of one check on one FMU, as reported."""

    name: str
    group: str
    summary: str
    verdict: str
    detail: str
    duration: float = 0.0
    data: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """True unless the verdict is fail or error (skip passes)."""
        return self.verdict in ("pass", "skip")


@dataclass
class FmuReport:
    """All check results of one FMU."""

    fmu: str
    model: str
    results: list[CheckResult]

    @property
    def passed(self) -> bool:
        """True when no check failed."""
        return all(result.passed for result in self.results)

    def verdicts(self) -> dict[str, str]:
        """Check name -> verdict."""
        return {result.name: result.verdict for result in self.results}

    def result(self, name: str) -> CheckResult:
        """The result of check ``name`` (KeyError if it was not run)."""
        for result in self.results:
            if result.name == name:
                return result
        raise KeyError(name)

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {
            "fmu": self.fmu,
            "model": self.model,
            "passed": self.passed,
            "checks": [asdict(result) for result in self.results],
        }


def describe_phase(phase: str) -> str:
    """'during fmi2DoStep', 'after fmi2DoStep returned' or 'before the first FMI call'."""
    if not phase:
        return "before the first FMI call"
    if phase.startswith(RETURNED):
        return f"after {phase[len(RETURNED) :]} returned"
    return f"during {phase}"


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def _tail(text: bytes, lines: int = 15) -> str:
    return "\n".join(text.decode("utf-8", "replace").strip().splitlines()[-lines:])


def run_check(
    name: str, fmu: Path, unzip_dir: Path, options: Options, timeout: float, scratch: Path
) -> CheckResult:
    """Run check ``name`` in a new worker process and return its result.

    Parameters
    ----------
    name : str
        A key of :data:`cosim.validation.checks.REGISTRY`.
    fmu, unzip_dir : Path
        The FMU and the folder it was extracted to (shared by all workers).
    options : Options
        Settings of this validation run.
    timeout : float
        Seconds after which the worker is killed.
    scratch : Path
        Folder for the job, progress and result files of this check.
    """
    check = load_all()[name]
    folder = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=scratch))
    progress, result_path, job_path = folder / "progress", folder / "result.json", folder / "job"
    job = {
        "check": name,
        "fmu": str(fmu),
        "unzip_dir": str(unzip_dir),
        "options": asdict(options),
        "progress": str(progress),
        "result": str(result_path),
    }
    job_path.write_text(json.dumps(job))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(_PACKAGE_ROOT), *filter(None, [env.get("PYTHONPATH")])]
    )
    started = time.perf_counter()
    process = subprocess.Popen(
        [sys.executable, "-m", "cosim.validation.worker", str(job_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        start_new_session=True,  # so a timeout can kill the worker and anything it started
    )
    timed_out = False
    try:
        _, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        os.killpg(process.pid, signal.SIGKILL)
        _, stderr = process.communicate()
    duration = time.perf_counter() - started
    phase = describe_phase(CallTracker.read(progress))
    base = {"name": name, "group": check.group, "summary": check.summary, "duration": duration}
    if result_path.is_file():
        outcome = json.loads(result_path.read_text())
        return CheckResult(**base, **outcome)
    code = process.returncode
    if timed_out:
        detail = f"timed out after {timeout:g} s {phase}"
    elif code is not None and code < 0:
        detail = f"host process died with signal {-code} ({_signal_name(-code)}) {phase}"
    else:
        detail = f"host process exited with code {code} {phase}"
    return CheckResult(**base, verdict="fail", detail=detail, data={"stderr": _tail(stderr)})


def validate_fmu(
    fmu: Path,
    checks: Sequence[str] | None = None,
    options: Options | None = None,
    jobs: int = 1,
    timeout: float = 300.0,
) -> FmuReport:
    """Run the given checks (default: all) on ``fmu``, each in its own worker process.

    Parameters
    ----------
    fmu : Path
        An FMI 2.0 co-simulation FMU.
    checks : sequence of str or None
        Check names in the order to report them; default all registered checks.
    options : Options or None
        Reference folder, update flag and run lengths.
    jobs : int
        Worker processes running at the same time.
    timeout : float
        Seconds allowed per check.

    Returns
    -------
    FmuReport
        One result per check, in the order of ``checks``.
    """
    from fmpy import extract

    registry = load_all()
    names = list(registry) if checks is None else list(checks)
    options = Options() if options is None else options
    fmu = Path(fmu).resolve()
    with tempfile.TemporaryDirectory(prefix="neurofmu-validate-") as scratch:
        unzip_dir = Path(scratch, "fmu")
        try:
            extract(str(fmu), str(unzip_dir))
        except Exception as error:
            failed = CheckResult(
                "fmu-archive", "model", "the FMU is a readable ZIP archive", "fail", str(error)
            )
            return FmuReport(str(fmu), fmu.stem, [failed])

        def one(name: str) -> CheckResult:
            return run_check(name, fmu, unzip_dir, options, timeout, Path(scratch))

        with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
            results = list(pool.map(one, names))
    return FmuReport(str(fmu), fmu.stem, results)
