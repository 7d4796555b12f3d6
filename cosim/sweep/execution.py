"""Executing runs: the worker-side wrapper, a serial executor and the Dask executor.

A *run function* (or runner) is any picklable callable ``runner(scenario, parameters) ->
metrics`` returning a mapping of metric names to plain values; a truthy ``"diverged"`` metric
marks the run as diverged. :func:`execute_run` wraps it so that a run never raises: an exception
becomes a row with status ``"error"`` and a one-line message. The executors only differ in
*where* :func:`execute_run` is called.

Runners may expose ``shipped_files: Mapping[str, tuple[str, bytes]]`` (digest -> file name and
content, see :mod:`cosim.sweep.shipping`); the Dask executor then installs them on every worker
(present and future) through a worker plugin before the first run.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import socket
import sys
import threading
import time
import uuid
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from cosim.sweep.runs import RunSpec

__all__ = [
    "DaskExecutor",
    "Executor",
    "RunOutcome",
    "Runner",
    "SerialExecutor",
    "dask_client",
    "execute_run",
]


class Runner(Protocol):
    """What a campaign calls once per run (on a worker, or in-process when serial)."""

    def __call__(self, scenario: str, parameters: Mapping[str, Any]) -> Mapping[str, Any]:
        """Run one co-simulation; return its metrics (``"diverged"`` truthy if it diverged)."""
        ...


@dataclass(frozen=True)
class RunOutcome:
    """What one run produced.

    Parameters
    ----------
    key : str
        Run key.
    status : str
        ``"ok"``, ``"diverged"`` or ``"error"``.
    message : str
        Empty when ok; why it diverged or failed otherwise (one line).
    metrics : Mapping[str, Any]
        Metrics (empty on error).
    wall_time_s : float
        Wall time of the run function on the worker.
    cpu_time_s : float
        CPU time of the worker process during the run (all its threads): the run's cost
        independent of how busy the machine was.
    worker : str
        ``host:pid`` of the process that ran it.
    """

    key: str
    status: str
    message: str
    metrics: Mapping[str, Any] = field(default_factory=dict)
    wall_time_s: float = math.nan
    worker: str = ""
    cpu_time_s: float = math.nan


def _one_line(text: str, limit: int = 500) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 1] + "…"


def _plain(value: Any) -> Any:
    if hasattr(value, "item") and callable(value.item) and getattr(value, "ndim", 1) == 0:
        return value.item()
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def _status(metrics: Mapping[str, Any]) -> tuple[str, str]:
    if not metrics.get("diverged"):
        return "ok", ""
    reason = metrics.get("diverged_reason") or metrics.get("message") or ""
    at = metrics.get("diverged_at")
    where = f"diverged at t = {at:g} s" if isinstance(at, int | float) else "diverged"
    return "diverged", _one_line(f"{where}: {reason}" if reason else where)


#: Exit status of a worker process a run's time limit ended.
TIMEOUT_EXIT = 70


def _watchdog(seconds: float, spec: RunSpec) -> threading.Timer:
    """A timer that ends this (worker) process after ``seconds``: a call hung inside an FMU
    cannot be interrupted, only its process ended (the nanny starts a new worker)."""

    def expire() -> None:
        with contextlib.suppress(Exception):
            print(
                f"neurofmu sweep: run {spec.index} ({spec.key}) still running after its "
                f"run_timeout of {seconds:g} s: ending worker {os.getpid()}",
                file=sys.stderr,
                flush=True,
            )
        os._exit(TIMEOUT_EXIT)

    timer = threading.Timer(seconds, expire)
    timer.daemon = True
    return timer


def execute_run(runner: Runner, spec: RunSpec, run_timeout: float | None = None) -> RunOutcome:
    """Run ``spec`` with ``runner``; never raises (except ``KeyboardInterrupt``/``SystemExit``).

    Parameters
    ----------
    runner : Runner
    spec : RunSpec
    run_timeout : float, optional
        Seconds after which a run still going ends this process (only on a Dask worker).

    Returns
    -------
    RunOutcome
        With the metrics converted to plain Python values.
    """
    worker = f"{socket.gethostname()}:{os.getpid()}"
    start, cpu = time.perf_counter(), time.process_time()
    watchdog = _watchdog(run_timeout, spec) if run_timeout is not None else None
    if watchdog is not None:
        watchdog.start()
    try:
        raw = runner(spec.scenario, dict(spec.parameters))
        metrics = {str(k): _plain(v) for k, v in dict(raw).items()}
        status, message = _status(metrics)
    except Exception as exc:  # a failed run is a row, not the end of the campaign
        metrics, status = {}, "error"
        message = _one_line(f"{type(exc).__name__}: {exc}")
    finally:
        if watchdog is not None:
            watchdog.cancel()
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return RunOutcome(spec.key, status, message, metrics, wall, worker, cpu)


class Executor(Protocol):
    """Runs specs and yields their outcomes as they finish (any order)."""

    def map(self, runner: Runner, specs: Iterable[RunSpec]) -> Iterator[tuple[RunSpec, RunOutcome]]:
        """Yield ``(spec, outcome)`` for every spec."""
        ...


class SerialExecutor:
    """Runs every spec in this process, in order (the reference for the Dask path)."""

    def map(self, runner: Runner, specs: Iterable[RunSpec]) -> Iterator[tuple[RunSpec, RunOutcome]]:
        """Yield ``(spec, execute_run(runner, spec))`` in order."""
        for spec in specs:
            yield spec, execute_run(runner, spec)


class DaskExecutor:
    """Runs specs as tasks on a ``dask.distributed`` cluster.

    Parameters
    ----------
    client : distributed.Client
        Connected client (local cluster or ``--scheduler ADDRESS``).
    window : int, optional
        Most tasks submitted at once (default: 4 per worker thread, at least 16), so that huge
        campaigns do not flood the scheduler and results stream back in order of completion.
    killed_worker_retries : int
        How often a run that failed with ``KilledWorker`` is submitted again (default 1).

    Notes
    -----
    Tasks are submitted with ``pure=False`` and fresh keys, so nothing is shared with another
    campaign on the same cluster. When a worker dies, the scheduler reschedules the tasks it
    was running and recomputes finished results the client had not fetched yet; a task that
    was running on ``distributed.scheduler.allowed-failures`` + 1 dying workers (default 4)
    fails with ``KilledWorker``. A run whose own code kills its worker (a segfaulting FMU) thus
    fails; but a bystander assigned to the same worker may be blamed too, hence one more
    attempt, after which ``KilledWorker`` is recorded as the run's error.
    """

    def __init__(
        self,
        client: Any,
        window: int | None = None,
        killed_worker_retries: int = 1,
        run_timeout: float | None = None,
    ) -> None:
        self.client = client
        self.window = window
        self.killed_worker_retries = killed_worker_retries
        self.run_timeout = run_timeout

    def _install(self, runner: Runner) -> None:
        files = getattr(runner, "shipped_files", None)
        if files:
            from cosim.sweep.shipping import FileShippingPlugin

            self.client.register_plugin(FileShippingPlugin(files))

    def map(self, runner: Runner, specs: Iterable[RunSpec]) -> Iterator[tuple[RunSpec, RunOutcome]]:
        """Submit specs (bounded window) and yield ``(spec, outcome)`` as tasks finish."""
        from distributed import CancelledError, as_completed

        self._install(runner)
        window = self.window or max(16, 4 * sum(self.client.nthreads().values()))
        token = uuid.uuid4().hex[:8]
        pending = iter(specs)
        in_flight: dict[str, tuple[RunSpec, Any]] = {}
        attempts: dict[str, int] = {}
        completed = as_completed()

        def submit(spec: RunSpec) -> None:
            attempt = attempts[spec.key] = attempts.get(spec.key, 0) + 1
            key = f"neurofmu-run-{spec.index}-{spec.key}-{token}-{attempt}"
            future = self.client.submit(
                execute_run, runner, spec, self.run_timeout, key=key, pure=False
            )
            in_flight[future.key] = (spec, future)
            completed.add(future)

        def submit_next() -> bool:
            spec = next(pending, None)
            if spec is not None:
                submit(spec)
            return spec is not None

        for _ in range(window):
            if not submit_next():
                break
        try:
            for future in completed:
                spec, _ = in_flight.pop(future.key)
                try:
                    # blocks if the result was lost with a dying worker and is being recomputed
                    outcome = future.result()
                except CancelledError:
                    continue  # not recorded: it runs again on resume
                except Exception as exc:  # the task failed in Dask (KilledWorker, pickling)
                    killed = type(exc).__name__ == "KilledWorker"
                    if killed and attempts[spec.key] <= self.killed_worker_retries:
                        submit(spec)
                        continue
                    message = f"{type(exc).__name__}: {exc}"
                    if killed and self.run_timeout is not None:
                        message += (
                            f" (the run crashed its worker, or was still running after its "
                            f"run_timeout of {self.run_timeout:g} s)"
                        )
                    outcome = RunOutcome(spec.key, "error", _one_line(message))
                finally:
                    future.release()
                yield spec, outcome
                submit_next()
        finally:
            leftover = [future for _, future in in_flight.values()]
            if leftover:  # interrupted: do not leave the campaign's tasks running
                with contextlib.suppress(Exception):
                    self.client.cancel(leftover)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while active, so that the worker processes started then inherit that.

    A Ctrl-C at the terminal reaches every process of its group: each worker would print its
    KeyboardInterrupt traceback. Ignoring it, they run on until the client, which handles the
    interrupt, closes the cluster. Outside the main thread nothing changes.
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def dask_client(
    scheduler: str | None = None, workers: int | None = None, quiet: bool = True
) -> Iterator[Any]:
    """A Dask client: on ``scheduler`` if given, else on a new local cluster.

    Parameters
    ----------
    scheduler : str, optional
        Address of an existing scheduler (``tcp://host:8786``) or a scheduler file path.
    workers : int, optional
        Local worker processes (default: ``min(2, cpu_count)``), each with one thread: pythonfmu
        FMUs run in one interpreter per process, so threads would not run FMU calls in parallel.
    quiet : bool
        Silence the cluster's info logging (worker restarts are still logged as warnings).

    Yields
    ------
    distributed.Client
    """
    import dask
    from distributed import Client, LocalCluster

    if quiet:
        logging.getLogger("distributed").setLevel(logging.WARNING)
    if scheduler is not None:
        kwargs = {"scheduler_file": scheduler} if os.path.isfile(scheduler) else {}
        client = Client(scheduler if not kwargs else None, **kwargs)
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or min(2, os.cpu_count() or 1)
    # worker-saturation 1.0: a worker holds only the task it runs, so when a run kills its
    # worker no queued bystander is blamed (and counted towards KilledWorker); the statistical
    # profiler (a thread sampling every 10 ms) is of no use for FMU runs
    # a generous connect timeout: on a loaded machine a new worker process can need more than
    # the default 30 s to reach the scheduler
    settings = {
        "distributed.comm.timeouts.connect": "120s",
        "distributed.scheduler.worker-saturation": 1.0,
        "distributed.worker.profile.enabled": False,
    }
    with dask.config.set(settings), _sigint_ignored():  # Ctrl-C is the client's to handle
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # a free port: never clash with another cluster
            silence_logs=logging.WARNING if quiet else logging.INFO,
        )
    client = Client(cluster)
    try:
        if quiet:
            with contextlib.suppress(Exception):  # cosmetic: never the reason a sweep fails
                client.run(_quiet_cancellations)
        yield client
    finally:
        client.close()
        cluster.close()


def _cancelled(record: logging.LogRecord) -> bool:
    """False for a worker's warning that a task it ran was cancelled (a Ctrl-C cancels all)."""
    return "ended with CancelledError" not in record.getMessage()


def _quiet_cancellations() -> None:
    """In a worker process: drop :func:`_cancelled`'s warnings, keep every other one."""
    logging.getLogger("distributed.worker.state_machine").addFilter(_cancelled)
