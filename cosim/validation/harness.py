"""Driving an FMI 2.0 co-simulation FMU through fmpy, with the FMI call in progress recorded.

The validator runs every check in a worker process. Before each FMI call the worker writes the
call's name to a small *progress file* (one ``pwrite`` at offset 0, so it survives the process
dying) and marks it as returned afterwards; when the worker dies with a signal the parent reads
the file and reports "host process died with signal 11 (SIGSEGV) during fmi2DoStep".
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import calloc, free, platform, sharedLibraryExtension
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2LastSuccessfulTime,
    fmi2Terminated,
)
from fmpy.model_description import ModelDescription, ModelVariable

__all__ = [
    "STATUS_NAMES",
    "CallTracker",
    "CheckFailure",
    "Drive",
    "FmuUnderTest",
    "Instance",
    "LogCollector",
    "MissingFunction",
    "NotRun",
    "Trajectory",
    "first_difference",
    "fmt_time",
    "status_name",
]

STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
_SLOT = 96  # bytes reserved in the progress file for the current call's name
RETURNED = "~"  # prefix marking a call that has returned


def fmt_time(t: float) -> str:
    """A time as every report prints it (``%.6g``)."""
    return f"{t:.6g}"


class CheckFailure(Exception):
    """A check found a defect; the message is the detail shown in the report.

    ``policy`` is True for a finding of house policy (a warning unless the policy is strict),
    False for one that always fails, None for the check's kind (see
    :class:`~cosim.validation.checks.Check`). Keyword arguments are kept as ``data`` (JSON-safe
    figures for the JSON report).
    """

    def __init__(self, message: str, policy: bool | None = None, **data: object) -> None:
        super().__init__(message)
        self.policy = policy
        self.data = data


class NotRun(Exception):
    """The check cannot run because of a defect another check reports (e.g. no instance)."""


class MissingFunction(CheckFailure):
    """A check needs an FMI function the FMU's library does not export."""


class CallTracker:
    """Record the FMI call in progress in a file, so a crash can be attributed to a call.

    Parameters
    ----------
    path : Path or None
        Progress file, created or truncated. ``None`` disables tracking.
    """

    def __init__(self, path: Path | None) -> None:
        self._fd: int | None = None
        if path is not None:
            self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)

    def mark(self, phase: str) -> None:
        """Write ``phase`` (a call name, or ``"~name"`` once it has returned)."""
        if self._fd is not None:
            os.pwrite(self._fd, phase.encode("utf-8")[:_SLOT].ljust(_SLOT), 0)

    @staticmethod
    def read(path: Path) -> str:
        """Return the phase last written to ``path`` ("" if none)."""
        try:
            return path.read_bytes()[:_SLOT].decode("utf-8", "replace").strip()
        except OSError:
            return ""


class LogCollector:
    """FMI logger callback that keeps the FMU's messages instead of printing them.

    It also keeps how the FMU used the logger: how many calls had a NULL ``instanceName``,
    ``category`` or ``message`` (:attr:`malformed_calls`, the last ones described in
    :attr:`malformed`) and how often each category was used (:attr:`categories`).
    """

    def __init__(self) -> None:
        self.messages: list[tuple[int, str, str]] = []
        self.malformed: list[str] = []
        self.malformed_calls = 0
        self.categories: dict[str, int] = {}
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

    def _log(self, env: object, instance: bytes, status: int, category: bytes, msg: bytes) -> None:
        def text(raw: bytes | None) -> str:
            return raw.decode("utf-8", "replace") if raw else ""

        nulls = [
            name
            for name, raw in (("instanceName", instance), ("category", category), ("message", msg))
            if raw is None
        ]
        if nulls:
            self.malformed_calls += 1
            self.malformed.append(
                f"{' and '.join(nulls)} NULL in a {status_name(int(status))} message "
                f"{text(msg).strip()[:120]!r}"
            )
            del self.malformed[:-20]
        if category is not None:
            name = text(category)
            self.categories[name] = self.categories.get(name, 0) + 1
        self.messages.append((int(status), text(category), text(msg)))
        del self.messages[:-200]  # keep the tail only

    def last_problem(self) -> str:
        """The last message logged with a status worse than OK ("" if none)."""
        for status, _, message in reversed(self.messages):
            if status > 0:
                return message.strip()
        return ""


class _Missing:
    """Stands in for an FMI function the library does not export; calling it fails the check."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __call__(self, *args: object) -> int:
        raise MissingFunction(f"the FMU's library does not export {self.name}")


class _LenientLibrary:
    """The loaded library, with a :class:`_Missing` for every function it does not export."""

    def __init__(self, dll: ctypes.CDLL) -> None:
        self._dll = dll

    def __getattr__(self, name: str) -> object:
        try:
            return getattr(self._dll, name)
        except AttributeError:
            return _Missing(name)


class FMU2TrackedSlave(FMU2Slave):  # fmpy picks the fmi2 prefix by the "FMU2" name
    """``FMU2Slave`` that marks every FMI call in the tracker before and after it runs.

    Functions are resolved leniently: one the library does not export fails only the check that
    calls it (by name), instead of making the whole library unusable.
    """

    def __init__(self, tracker: CallTracker, **kwargs: object) -> None:
        self._tracker = tracker
        tracker.mark("loading the shared library")
        super().__init__(**kwargs)
        tracker.mark(RETURNED + "loading the shared library")

    def _loadFunctions(self) -> None:  # fmpy's name: resolves every fmi2* function
        dll = self.dll
        self.dll = _LenientLibrary(dll)
        try:
            super()._loadFunctions()
        finally:
            self.dll = dll

    def _call(self, fname: str, *args: object) -> object:
        self._tracker.mark(fname)
        try:
            return super()._call(fname, *args)
        finally:
            self._tracker.mark(RETURNED + fname)

    def status_of_call(self, fname: str, *args: object, label: str = "") -> int:
        """Call ``fname`` with ``args`` after the instance and return its raw status.

        ``label`` (e.g. ``"fmi2DoStep(h=NaN)"``) names the call in the progress file.
        """
        label = label or fname
        self._tracker.mark(label)
        try:
            return int(self._functions[fname](self.component, *args))
        finally:
            self._tracker.mark(RETURNED + label)


@dataclass
class Drive:
    """Real input values as a function of time: start values, or a table interpolated linearly.

    A table row repeated at the same time is a discontinuity; the value after it is used at that
    time (right-continuous), as in the fmi-cross-check input files.

    Parameters
    ----------
    names : sequence of str
        Names of the Real inputs driven.
    start : sequence of float
        Value used when no table is given.
    times : numpy.ndarray or None
        Monotonically increasing sample times of the table.
    table : numpy.ndarray or None
        Values, shape (len(times), len(names)).
    """

    names: Sequence[str]
    start: Sequence[float]
    times: np.ndarray | None = None
    table: np.ndarray | None = None

    @property
    def finite(self) -> bool:
        """True when every value the inputs take is finite (then a non-finite output is the
        FMU's own making, not a value passed through)."""
        values = self.start if self.table is None else self.table
        return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))

    def at(self, t: float) -> list[float]:
        """Input values at time ``t``."""
        if self.times is None or self.table is None:
            return list(self.start)
        times, table = self.times, self.table
        i = int(np.searchsorted(times, t, side="right")) - 1
        if i < 0:
            return [float(v) for v in table[0]]
        if i >= len(times) - 1:
            return [float(v) for v in table[-1]]
        w = (t - times[i]) / (times[i + 1] - times[i])
        return [float(v) for v in table[i] + w * (table[i + 1] - table[i])]


@dataclass
class Trajectory:
    """Outputs sampled at the communication points of one run."""

    names: list[str]
    times: list[float] = field(default_factory=list)
    rows: list[list[float]] = field(default_factory=list)

    def array(self) -> np.ndarray:
        """Samples as an array of shape (len(times), len(names))."""
        return np.asarray(self.rows, dtype=np.float64).reshape(len(self.rows), len(self.names))


def first_difference(a: Trajectory, b: Trajectory) -> str | None:
    """Describe the first sample where two trajectories differ bit for bit (None if identical).

    NaN compares equal to a NaN with the same bits, so a run is compared with itself exactly.
    """
    xa, xb = a.array(), b.array()
    if xa.shape != xb.shape:
        return f"different lengths: {xa.shape[0]} and {xb.shape[0]} samples"
    same = xa.view(np.uint64) == xb.view(np.uint64)
    if same.all():
        return None
    k, j = (int(v) for v in np.argwhere(~same)[0])
    return (
        f"{a.names[j]} differs at t={fmt_time(a.times[k])}: {float(xa[k, j])!r} vs "
        f"{float(xb[k, j])!r} "
        f"({int((~same).any(axis=1).sum())} of {xa.shape[0]} samples differ)"
    )


class FmuUnderTest:
    """An extracted FMU, its model description and the signals the checks drive and observe.

    Parameters
    ----------
    unzip_dir : Path
        Folder the FMU was extracted to.
    model_description : fmpy.model_description.ModelDescription
        Its parsed model description.
    tracker : CallTracker
        Where to record the FMI call in progress.
    drive : Drive or None
        Real input values; default: the inputs' start values (0.0 where none is given).
    log : LogCollector or None
        Collects the FMU's log messages (a new one by default).
    hold_library : bool
        Keep an extra handle on the FMU's shared library for the lifetime of this object, so that
        fmpy's ``dlclose`` after ``fmi2FreeInstance`` does not unload it: global state of the
        library survives from one instance to the next, as in a simulator that keeps the
        library loaded for a whole session.
    partial_steps : list of str or None
        Where a run that ended on a step completed only in part (``fmi2Discard`` without
        ``fmi2Terminated``) records why (a new list by default): such a run could not take the
        steps its check needs.

    Raises
    ------
    NotRun
        When the library cannot be loaded (the ``co-simulation-binary`` check reports why).
    """

    def __init__(
        self,
        unzip_dir: Path,
        model_description: ModelDescription,
        tracker: CallTracker,
        drive: Drive | None = None,
        log: LogCollector | None = None,
        hold_library: bool = True,
        partial_steps: list[str] | None = None,
    ) -> None:
        md = model_description
        if md.coSimulation is None:
            raise CheckFailure("the FMU does not support co-simulation")
        library_name = md.coSimulation.modelIdentifier + sharedLibraryExtension
        self.library = Path(unzip_dir, "binaries", platform, library_name).resolve()
        self.unzip_dir = unzip_dir
        self.md = md
        self.tracker = tracker
        self._held: ctypes.CDLL | None = None
        if hold_library:
            self._held = self._load_library()
        self._instantiated_once = False
        self.log = LogCollector() if log is None else log
        self.partial_steps = [] if partial_steps is None else partial_steps
        self.real_inputs = [
            v for v in md.modelVariables if v.causality == "input" and v.type == "Real"
        ]
        if drive is None:
            drive = Drive(
                [v.name for v in self.real_inputs],
                [_start_float(v) for v in self.real_inputs],
            )
        self.drive = drive
        by_name = {v.name: v for v in md.modelVariables}
        self._input_vrs = [by_name[n].valueReference for n in drive.names]
        self.outputs = [v for v in md.modelVariables if v.causality == "output"]
        de = md.defaultExperiment
        self.start_time = float(de.startTime) if de and de.startTime is not None else 0.0
        stop = float(de.stopTime) if de and de.stopTime is not None else self.start_time + 1.0
        self.stop_time = stop
        if de and de.stepSize is not None and float(de.stepSize) > 0:
            self.step_size = float(de.stepSize)
        else:
            self.step_size = (stop - self.start_time) / 500.0
        self._count = 0

    @property
    def cosim(self):
        """The ``<CoSimulation>`` capability flags."""
        return self.md.coSimulation

    def variables(self, names: Sequence[str]) -> list[ModelVariable]:
        """Model variables by name (raises CheckFailure naming an unknown one)."""
        by_name = {v.name: v for v in self.md.modelVariables}
        missing = [n for n in names if n not in by_name]
        if missing:
            raise CheckFailure(f"unknown variable(s) {', '.join(missing)}")
        return [by_name[n] for n in names]

    def _load_library(self) -> ctypes.CDLL:
        if not self.library.is_file():
            raise NotRun("not run: no binary for this platform (see co-simulation-binary)")
        self.tracker.mark("loading the shared library")
        try:
            handle = ctypes.CDLL(str(self.library))
        except OSError as error:
            raise NotRun(
                "not run: the shared library cannot be loaded (see co-simulation-binary)"
            ) from error
        self.tracker.mark(RETURNED + "loading the shared library")
        return handle

    def library_mapped(self) -> bool | None:
        """Whether the library is mapped in this process (None where that cannot be read)."""
        try:
            maps = Path("/proc/self/maps").read_text()
        except OSError:
            return None
        return str(self.library) in maps

    def new_instance(self, observed: Sequence[ModelVariable] | None = None) -> Instance:
        """Load the library and create (not yet instantiate) one more instance wrapper."""
        if self._held is None and not self.library.is_file():
            raise NotRun("not run: no binary for this platform (see co-simulation-binary)")
        self._count += 1
        try:
            slave = FMU2TrackedSlave(
                self.tracker,
                guid=self.md.guid,
                unzipDirectory=str(self.unzip_dir),
                modelIdentifier=self.md.coSimulation.modelIdentifier,
                instanceName=f"validate{self._count}",
            )
        except Exception as error:
            if self._instantiated_once:
                raise
            raise NotRun(
                "not run: the shared library cannot be loaded (see co-simulation-binary)"
            ) from error
        return Instance(self, slave, list(self.outputs if observed is None else observed))

    def instantiated(self) -> None:
        """Record that an instance was created (later failures are the check's own)."""
        self._instantiated_once = True

    @property
    def ever_instantiated(self) -> bool:
        """True once any instance of this FMU was created in this process."""
        return self._instantiated_once

    def input_vrs(self) -> list[int]:
        """Value references of the driven inputs, in the order of ``drive.names``."""
        return self._input_vrs


def _start_float(v: ModelVariable) -> float:
    try:
        value = float(v.start) if v.start is not None else 0.0
    except ValueError:
        value = 0.0
    return value if math.isfinite(value) else 0.0


Clock = tuple[float, float, int]


class Instance:
    """One FMU instance through its life cycle: start, step, observe, terminate and free."""

    def __init__(self, fut: FmuUnderTest, slave: FMU2Slave, observed: list[ModelVariable]):
        self.fut = fut
        self.slave = slave
        self.observed = observed
        self.names = [v.name for v in observed]
        self._by_type: dict[str, list[tuple[int, int]]] = {}
        for j, v in enumerate(observed):
            kind = "Real" if v.type in ("Real", "Float64") else v.type
            self._by_type.setdefault(kind, []).append((j, v.valueReference))
        self.live = False
        self._clock: Clock = (fut.start_time, 0.0, 0)
        self.ended: str | None = None  # why the run ended early (a discarded step), if it did

    @property
    def time(self) -> float:
        """Current communication point, ``origin + k·h`` (no accumulated rounding)."""
        origin, h, k = self._clock
        return origin + k * h

    @property
    def clock(self) -> Clock:
        """``(origin, h, k)``: the time as the runs compute it; restore it with the state."""
        return self._clock

    def instantiate(self) -> None:
        """``fmi2Instantiate`` with the model description's GUID and the resources' URI.

        Raises
        ------
        NotRun
            When no instance of this FMU could be created in this process yet (the
            ``instantiate`` check reports why).
        CheckFailure
            When a later instantiation fails, with the FMU's logged message.
        """
        fut = self.fut
        try:
            self.slave.instantiate(callbacks=fut.log.callbacks, loggingOn=True)
        except (FMICallException, CheckFailure):
            raise
        except Exception as error:  # fmpy: "Failed to instantiate model" on NULL
            if not fut.ever_instantiated:
                raise NotRun("not run: instantiation failed (see instantiate)") from error
            message = fut.log.last_problem()
            raise CheckFailure(
                "fmi2Instantiate returned NULL" + (f": {message}" if message else "")
            ) from error
        fut.instantiated()
        self.live = True

    def start(self, start_time: float | None = None) -> None:
        """Instantiate, set up the experiment, set the inputs and initialize."""
        fut = self.fut
        self._clock = (fut.start_time if start_time is None else start_time, 0.0, 0)
        self.instantiate()
        self._initialize()

    def restart(self) -> None:
        """After ``fmi2Reset``: set up the experiment and initialize again."""
        self._clock = (self.fut.start_time, 0.0, 0)
        self.ended = None
        self._initialize()

    def _initialize(self) -> None:
        self.slave.setupExperiment(startTime=self.time)
        self.slave.enterInitializationMode()
        self.set_inputs(self.time)
        self.slave.exitInitializationMode()

    def set_inputs(self, t: float) -> None:
        """Set the driven Real inputs to their values at time ``t``."""
        vrs = self.fut.input_vrs()
        if vrs:
            self.slave.setReal(vrs, self.fut.drive.at(t))

    def observe(self) -> list[float]:
        """Current values of the observed variables (Integers and Booleans as floats)."""
        row = [0.0] * len(self.observed)
        getters: dict[str, Callable[[list[int]], list]] = {
            "Real": self.slave.getReal,
            "Integer": self.slave.getInteger,
            "Enumeration": self.slave.getInteger,
            "Boolean": self.slave.getBoolean,
        }
        for kind, pairs in self._by_type.items():
            if kind not in getters:
                continue
            values = getters[kind]([vr for _, vr in pairs])
            for (j, _), value in zip(pairs, values, strict=True):
                row[j] = float(value)
        return row

    def run(
        self, steps: int, h: float | None = None, record: Trajectory | None = None
    ) -> Trajectory:
        """Take ``steps`` steps of size ``h`` (default step), recording outputs after each.

        The communication points are ``origin + k·h`` with ``origin`` the time at which the
        step size last changed, so interleaved and continuous runs call ``fmi2DoStep`` with
        bit-identical times.
        A step answered with ``fmi2Discard`` ends the run (FMI 2.0 section 4.2.2): the reason is
        kept in :attr:`ended` and later calls take no step (see :meth:`_discarded`).
        """
        h = self.fut.step_size if h is None else h
        trajectory = record if record is not None else Trajectory(self.names)
        if self.ended is not None:
            return trajectory
        if h != self._clock[1]:
            self._clock = (self.time, h, 0)
        origin = self._clock[0]
        for _ in range(steps):
            t = self.time
            self.set_inputs(t)
            try:
                self.slave.doStep(t, h)
            except FMICallException as error:
                if status_of(error) != 2:
                    raise
                self.ended = self._discarded(t, h)
                break
            self._clock = (origin, h, self._clock[2] + 1)
            trajectory.times.append(self.time)
            trajectory.rows.append(self.observe())
        return trajectory

    def _discarded(self, t: float, h: float) -> str:
        """Why the run ends after ``fmi2DoStep(t, h)`` returned ``fmi2Discard``.

        FMI 2.0 section 4.2.3: after ``fmi2Discard`` the master may ask
        ``fmi2GetBooleanStatus(fmi2Terminated)``; true means the slave wants to end the
        simulation (at ``fmi2LastSuccessfulTime``). Otherwise the step was completed only in
        part, and the master should retry it with a smaller step, which needs an FMU state
        recorded before the step (section 4.2.2): the checks do not record one before every
        step, so the run ends there instead, and the detail says so.
        """
        try:
            terminated = self.slave.getBooleanStatus(fmi2Terminated)
        except (FMICallException, MissingFunction):
            terminated = False
        try:
            reached = fmt_time(self.slave.getRealStatus(fmi2LastSuccessfulTime))
        except (FMICallException, MissingFunction):
            reached = "unknown"
        if terminated:
            return (
                f"the slave ended the run at t={reached} (fmi2Discard with fmi2Terminated = true)"
            )
        reason = (
            f"fmi2DoStep(t={fmt_time(t)}, h={fmt_time(h)}) returned fmi2Discard without "
            f"fmi2Terminated (last successful time {reached}); the run ends there (a retry "
            "with a smaller step needs a state recorded before the step)"
        )
        self.fut.partial_steps.append(reason)
        return reason

    def get_state(self) -> object:
        """``fmi2GetFMUstate``."""
        return self.slave.getFMUstate()

    def set_state(self, state: object, clock: Clock) -> None:
        """``fmi2SetFMUstate`` and rewind the communication time to ``clock``."""
        self.slave.setFMUstate(state)
        self._clock = clock
        self.ended = None

    def close(self, terminate: bool = True) -> None:
        """Terminate (optionally) and free the instance; safe to call twice."""
        if not self.live:
            return
        self.live = False
        if terminate:
            self.slave.terminate()
        self.slave.freeInstance()

    def abandon(self) -> None:
        """Free the instance after an error status, without terminating it."""
        if self.live:
            self.live = False
            with contextlib.suppress(FMICallException):
                self.slave.freeInstance()


def describe_call_error(error: FMICallException, log: LogCollector) -> str:
    """Human-readable "fmi2DoStep returned fmi2Error: <last message of the FMU>"."""
    message = log.last_problem()
    return f"{error.function} returned {status_name(status_of(error))}" + (
        f": {message}" if message else ""
    )


def status_name(status: int) -> str:
    """``"fmi2Error"`` for 3, …; ``"status 7"`` for a code outside FMI 2.0's."""
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"status {status}"


def status_of(error: FMICallException) -> int:
    """The FMI status code carried by an fmpy ``FMICallException``."""
    return int(getattr(error, "status", -1))
