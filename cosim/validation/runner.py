"""Run each check in a fresh worker process and turn a dying worker into a failed check.

A worker that dies from a signal is reported as "host process died with signal 11 (SIGSEGV)
during fmi2DoStep", the call read from the worker's progress file; a worker that hangs is
killed after ``timeout`` seconds. The validator itself never loads the FMU's binary: the checks
that only read the archive run in its process, first; when the archive cannot be read, that is
reported once and every other check is "not run". When the validator is stopped (SIGTERM,
SIGINT) it kills its workers' process groups and removes its temporary folder before it exits.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .checks import Check, CheckContext, Options, Outcome, load_all
from .harness import RETURNED, CallTracker, CheckFailure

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
    kind: str = "compliance"
    clause: str = ""

    @property
    def passed(self) -> bool:
        """True for pass, skip, and under the default policy warn (a policy finding) and
        inconclusive (a check that could not take its steps: not a pass, not a defect shown)."""
        return self.verdict in ("pass", "warn", "inconclusive", "skip")


@dataclass
class FmuReport:
    """All check results of one FMU."""

    fmu: str
    model: str
    results: list[CheckResult]

    @property
    def passed(self) -> bool:
        """True when no check failed, could not run, or was prevented by a defect."""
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


class Stopped(Exception):
    """The validator received SIGTERM (SIGINT raises KeyboardInterrupt)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {_signal_name(signum)}")
        self.signum = signum


class _Workers:
    """The live worker processes, so that a stopped validator can kill their process groups."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._live: set[subprocess.Popen] = set()
        self.stopping = False

    def start(self, argv: list[str], env: dict[str, str]) -> subprocess.Popen:
        with self._lock:
            if self.stopping:
                raise Stopped(signal.SIGTERM)
            process = subprocess.Popen(
                argv,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                env=env,
                start_new_session=True,  # a timeout kills the worker and anything it started
            )
            self._live.add(process)
            return process

    def done(self, process: subprocess.Popen) -> None:
        with self._lock:
            self._live.discard(process)

    def kill_all(self) -> None:
        """Stop starting workers; SIGKILL the process group of every live one and reap it."""
        with self._lock:
            self.stopping = True
            live = list(self._live)
        for process in live:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(process.pid, signal.SIGKILL)
        for process in live:
            with contextlib.suppress(Exception):
                process.wait(timeout=10)


@contextlib.contextmanager
def _stop_on_sigterm() -> Iterator[None]:
    """Turn SIGTERM into :class:`Stopped` in the main thread while validating."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise Stopped(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _result(check: Check, outcome: dict, options: Options, duration: float) -> CheckResult:
    """A check's reported result from its outcome: a policy finding warns, and an inconclusive
    check stays inconclusive, unless the policy is strict (then both fail)."""
    verdict = outcome["verdict"]
    policy = outcome.get("policy")
    if verdict == "fail":
        is_policy = policy if policy is not None else check.kind in ("policy", "probe")
        if is_policy and options.policy != "strict":
            verdict = "warn"
    elif verdict == "inconclusive" and options.policy == "strict":
        verdict = "fail"
    return CheckResult(
        check.name,
        check.group,
        check.summary,
        verdict,
        outcome["detail"],
        duration,
        outcome.get("data") or {},
        check.kind,
        check.clause,
    )


def run_check(
    name: str,
    fmu: Path,
    unzip_dir: Path,
    options: Options,
    timeout: float,
    scratch: Path,
    workers: _Workers | None = None,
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
    workers : _Workers or None
        Registry of live workers (killed when the validator is stopped).
    """
    check = load_all()[name]
    workers = _Workers() if workers is None else workers
    folder = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=scratch))
    progress, result_path, job_path = folder / "progress", folder / "result.json", folder / "job"
    job = {
        "check": name,
        "fmu": str(fmu),
        "unzip_dir": str(unzip_dir),
        "options": asdict(options),
        "progress": str(progress),
        "result": str(result_path),
        "clean_exit": check.clean_exit,
    }
    job_path.write_text(json.dumps(job))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(_PACKAGE_ROOT), *filter(None, [env.get("PYTHONPATH")])]
    )
    started = time.perf_counter()
    process = workers.start([sys.executable, "-m", "cosim.validation.worker", str(job_path)], env)
    timed_out = False
    try:
        try:
            _, stderr = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
            os.killpg(process.pid, signal.SIGKILL)
            _, stderr = process.communicate()
    finally:
        workers.done(process)
    duration = time.perf_counter() - started
    phase = describe_phase(CallTracker.read(progress))
    code = process.returncode
    if result_path.is_file() and not timed_out:
        outcome = json.loads(result_path.read_text())
        if check.clean_exit and code != 0 and outcome["verdict"] == "pass":
            how = (
                f"died with signal {-code} ({_signal_name(-code)})"
                if code < 0
                else f"exited with code {code}"
            )
            outcome = {
                "verdict": "fail",
                "detail": f"after a complete life cycle the host process {how} at its normal "
                "exit (finalisers, atexit handlers, static destructors)",
                "data": {"stderr": _tail(stderr)},
                "policy": False,
            }
        return _result(check, outcome, options, duration)
    if timed_out:
        detail = f"timed out after {timeout:g} s {phase}"
    elif code is not None and code < 0:
        detail = f"host process died with signal {-code} ({_signal_name(-code)}) {phase}"
    else:
        detail = f"host process exited with code {code} {phase}"
    outcome = {"verdict": "fail", "detail": detail, "data": {"stderr": _tail(stderr)}}
    outcome["policy"] = False  # a crash or a hang fails whatever the check's kind
    return _result(check, outcome, options, duration)


def _run_in_process(check: Check, ctx: CheckContext, options: Options) -> CheckResult:
    """Run a check that only reads the archive, in this process."""
    started = time.perf_counter()
    try:
        outcome = check.function(ctx)
    except CheckFailure as error:
        outcome = Outcome.failed(error)
    return _result(check, asdict(outcome), options, time.perf_counter() - started)


def _not_run(check: Check, detail: str) -> CheckResult:
    return CheckResult(
        check.name,
        check.group,
        check.summary,
        "not-run",
        detail,
        kind=check.kind,
        clause=check.clause,
    )


def _logger_over_all(
    registry: dict[str, Check], results: dict[str, CheckResult], options: Options, ctx: CheckContext
) -> CheckResult:
    """``logger-calls`` judged over the logger use seen in every check that ran in a worker.

    A finding replaces its own result unless that failed for a reason of its own (a crash, a
    hang); a clean judgement replaces only its own pass (a not-run or failed life cycle of its
    own stands).
    """
    from .logger_check import LOGGER_CHECK, judge

    own = results[LOGGER_CHECK]
    own_finding = bool({"malformed", "undeclared"} & set(own.data))
    uses = {
        name: result.data.get("logger", {})
        for name, result in results.items()
        if not registry[name].in_process
    }
    outcome = judge(uses, len(ctx.md.logCategories))
    keep = own.verdict == "fail" and not own_finding
    if outcome.verdict == "pass":
        keep = own.verdict != "pass"
    if keep:
        return own
    return _result(registry[LOGGER_CHECK], asdict(outcome), options, own.duration)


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
        Reference folder, update flag, run lengths and policy.
    jobs : int
        Worker processes running at the same time.
    timeout : float
        Seconds allowed per check.

    Returns
    -------
    FmuReport
        One result per check, in the order of ``checks``.

    Raises
    ------
    Stopped, KeyboardInterrupt
        When the validator receives SIGTERM or SIGINT; its workers are killed and its temporary
        folder is removed first.
    """
    from .archive import ARCHIVE_CHECK
    from .logger_check import LOGGER_CHECK

    registry = load_all()
    names = list(registry) if checks is None else list(checks)
    options = Options() if options is None else options
    fmu = Path(fmu).resolve()
    workers = _Workers()
    results: dict[str, CheckResult] = {}
    with _stop_on_sigterm(), tempfile.TemporaryDirectory(prefix="neurofmu-validate-") as scratch:
        unzip_dir = Path(scratch, "fmu")
        ctx = CheckContext(fmu, unzip_dir, None, CallTracker(None), options)
        archive = _run_in_process(registry[ARCHIVE_CHECK], ctx, options)
        results[ARCHIVE_CHECK] = archive
        problem = archive.verdict != "pass"
        unusable = "not run: the FMU archive cannot be used (see fmu-archive)"
        described = (unzip_dir / "modelDescription.xml").is_file()
        for name in names:
            check = registry[name]
            if name == ARCHIVE_CHECK or not check.in_process:
                continue
            results[name] = (
                _run_in_process(check, ctx, options) if described else _not_run(check, unusable)
            )
        pending = [n for n in names if n not in results]
        if problem:
            results.update((name, _not_run(registry[name], unusable)) for name in pending)
            pending = []

        def one(name: str) -> CheckResult:
            return run_check(name, fmu, unzip_dir, options, timeout, Path(scratch), workers)

        pool = ThreadPoolExecutor(max_workers=max(1, jobs))
        try:
            futures = {name: pool.submit(one, name) for name in pending}
            for name, future in futures.items():
                results[name] = future.result()
        except BaseException:
            workers.kill_all()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        if LOGGER_CHECK in results and ctx.md is not None:
            results[LOGGER_CHECK] = _logger_over_all(registry, results, options, ctx)
    ordered = [results[name] for name in names if name in results]
    if problem and ARCHIVE_CHECK not in names:  # the one failure the others depend on
        ordered.insert(0, results[ARCHIVE_CHECK])
    return FmuReport(str(fmu), fmu.stem, ordered)
