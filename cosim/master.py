"""Fixed-step co-simulation master on fmpy's ``FMU2Slave``.

Timing (Gauss–Seidel, the default). With communication points ``t_k = t0 + k·h``, one
communication step does, for the components in ``System.order``::

    evaluate every source at t_k
    for each component c in order:
        gather c's connected inputs from the current signal values   (one setReal call)
        c.doStep(t_k, h)
        read c's outputs into the signal values                      (one getReal call)

so a component listed later sees the outputs of the earlier ones *from the same step*. With the
order ``[controller, plant]`` the controller's step at t_k reads the plant outputs x(t_k) (the
plant's step ending at t_k), computes u from them and holds it over [t_k, t_{k+1}] (sampled-data
zero-order hold); the plant then integrates [t_k, t_{k+1}] with that u. There is no delay in the
loop: this is the discrete-time controller the paper's continuous-time analysis approximates.

Jacobi (``algorithm="jacobi"``): every component's inputs for the step [t_k, t_{k+1}] are the
outputs at t_k, set for all components before any of them steps; every connection then adds one
step of delay. ``ssp_compatible=True`` additionally reproduces the conventions of fmpy's SSP
master (:func:`fmpy.ssp.simulation.simulate_ssp`): all connected values start at 0 instead of the
FMU outputs after initialization, inputs are not set before initialization, sources reach the
FMUs one step late (a source value at t_k is applied in the step starting at t_{k+1}), and time
is accumulated as ``t += h``.

Per communication step every FMU gets exactly one batched ``fmi2SetReal`` (its connected inputs)
and one batched ``fmi2GetReal`` (its connected or bounded outputs), with value-reference and
value buffers allocated once: ``fmi2GetReal`` writes straight into the master's signal vector.
Outputs that are only recorded (and non-Real ones) are read with one batched call per type at
the recording points.

Recording. The result has one row per output interval, the first at ``t0`` (after
initialization). A row at t_k holds every signal as it is at the communication point t_k: the
sources at t_k and each FMU's outputs after its step ending at t_k (so a sampled-data
controller's ``u`` in that row is the control held over [t_{k−1}, t_k]).

Streaming. With a ``sink`` (a callable taking a 2-D float array of rows, ``time`` first), the
rows are handed over in chunks of at most :data:`CHUNK_ROWS` as they are recorded and the
master keeps only one chunk: memory does not grow with the horizon (``neurofmu run`` writes the
CSV this way). Without a sink the whole result is kept in memory and returned.

Loops. The steps run in C (:mod:`cosim.fast_loop`) whenever the run allows it, bit for bit
the Python loops of this module (:meth:`Master._gauss_seidel`, :meth:`Master._jacobi`), which
stay the readable reference; ``run(loop="python")`` forces them (``docs/cosim.md``, "The C
loop").

Divergence. After every step the master checks the signals it holds (routed and bounded ones
every step, recorded ones at the recording points): a non-finite value, a value beyond its bound
(``System.bounds``), or an FMU call returning ``fmi2Error``/``fmi2Fatal`` stops the run. The
rows recorded so far plus a last row at the failure time are kept and the run is marked
diverged at that time: a diverged run is a result, not an exception.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import functools
import math
import operator
import shutil
import time as _time
import warnings
from collections.abc import Callable, Mapping, MutableSequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Real,
    fmi2ValueReference,
)

from . import fast_loop
from .errors import ScenarioError, SimulationError
from .source_fmus import reference_fmus, source_joints
from .sources import Constant
from .system import Component, System, split_signal

Algorithm = Literal["gauss-seidel", "jacobi"]
LoopChoice = Literal["auto", "fast", "python"]
_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
_WARNING_STATUS = {"warning", "error", "fatal"}  # log messages counted in RunOutcome.warnings
INTERRUPTED = "interrupted by the user"
STOPPED_BY_ERROR = "stopped by an error in the master: "  # + the exception
MAX_MESSAGES = 1000  # FMU log messages kept per run (the most recent)
CHUNK_ROWS = 4096  # rows a streaming run keeps in memory before handing them to its sink
BLOCK_SECONDS = 0.02  # the C loop returns to Python about this often (bar, Ctrl-C)
Sink = Callable[[np.ndarray], None]


class DivergenceWarning(RuntimeWarning):
    """Issued by :func:`simulate_system` when a run stopped early (diverged or FMU error)."""


@dataclass
class RunOutcome:
    """Everything one co-simulation run produced.

    Attributes
    ----------
    result : numpy.ndarray
        Structured array: ``time`` then one float64 column per recorded signal (no rows when
        the run streamed its rows to a sink).
    diverged : bool
        True when the run stopped before ``stop_time`` (not when it was interrupted).
    diverged_at : float or None
        Communication point at which the run stopped (diverged or interrupted).
    reason : str
        One line saying why it stopped ("" when it completed).
    steps : int
        Communication steps completed.
    wall_time : float
        Seconds spent in the stepping loop (initialization excluded).
    init_time : float
        Seconds spent instantiating and initializing.
    messages : list of str
        Log messages the FMUs sent (``instance [status] message``).
    settings : dict
        Algorithm, step size, output interval, start and stop time of the run.
    interrupted : bool
        True when Ctrl-C stopped the run (``diverged_at`` is then the stop time).
    error : bool
        True when an exception raised in the master's own work (a sink, the progress bar: a
        closed stderr pipe) stopped the run part-way; ``reason`` names it, the rows so far are
        kept as for an interrupted run.
    warnings : dict
        Every distinct message the FMUs logged with a warning, error or fatal status, with the
        number of times it was logged (kept whole: ``messages`` keeps only the latest).
    """

    result: np.ndarray
    diverged: bool
    diverged_at: float | None
    reason: str
    steps: int
    wall_time: float
    init_time: float
    messages: list[str] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)
    interrupted: bool = False
    rows: int = 0
    warnings: dict[str, int] = field(default_factory=dict)
    error: bool = False

    @property
    def us_per_step(self) -> float:
        """Wall time of the stepping loop per communication step, in µs."""
        return 1e6 * self.wall_time / self.steps if self.steps else math.nan


def _expand(name: str, variables: Mapping[str, Any]) -> list[str]:
    """``name`` itself if it is a variable, else all ``name[...]`` elements in index order."""
    if name in variables:
        return [name]
    prefix = name + "["
    found = [v for v in variables if v.startswith(prefix) and v.endswith("]")]

    def key(v: str) -> tuple[int, ...]:
        try:
            return tuple(int(i) for i in v[len(prefix) : -1].split(","))
        except ValueError:
            return (1 << 30,)

    return sorted(found, key=key)


def _indices(name: str) -> str:
    """The ``[...]`` suffix of a structured name ('' for a scalar)."""
    i = name.find("[")
    return name[i:] if i >= 0 else ""


def _flatten_parameter(name: str, value: Any, variables: Mapping[str, Any]) -> dict[str, Any]:
    """Expand a list (of lists) value onto ``name[i]`` / ``name[i,j]`` variables.

    A single number for a vector ``name[i]`` is the same value for every element
    (``torque_limit = 50.0`` sets ``torque_limit[1]`` … ``torque_limit[n]``); for a square matrix
    ``name[i,j]`` it is that number times the identity (``A = -20.0`` is −20·I), the
    convention of the controller's configuration.
    """
    if name in variables:
        return {name: value}
    if not isinstance(value, list | tuple):
        elements = _expand(name, variables)
        indices = [tuple(int(k) for k in _indices(e)[1:-1].split(",")) for e in elements]
        if elements and all(len(index) == 1 for index in indices):
            return dict.fromkeys(elements, value)
        rows = {index[0] for index in indices}
        if (
            elements
            and all(len(index) == 2 for index in indices)
            and len(elements) == len(rows) ** 2
        ):
            zero = 0 if isinstance(value, int) else 0.0
            return {
                e: (value if i == j else zero) for e, (i, j) in zip(elements, indices, strict=True)
            }
        return {name: value}
    out: dict[str, Any] = {}
    for i, item in enumerate(value, start=1):
        if isinstance(item, list | tuple):
            for j, element in enumerate(item, start=1):
                out[f"{name}[{i},{j}]"] = element
        else:
            out[f"{name}[{i}]"] = item
    return out


class _Slave:
    """One loaded FMU with its pre-allocated I/O buffers."""

    def __init__(self, component: Component, messages: MutableSequence[str]) -> None:
        self.name = component.name
        self.component = component
        path = component.fmu
        if not path.is_file():
            raise ScenarioError(
                f"components.{self.name}.fmu",
                f"no such file {str(path)!r} (build the FMUs with `python build_fmu.py`, or "
                "pass --dist FOLDER where they are)",
            )
        try:
            self.model_description = read_model_description(str(path), validate=False)
        except Exception as error:
            raise ScenarioError(
                f"components.{self.name}.fmu", f"{path} is not a readable FMU: {error}"
            ) from None
        md = self.model_description
        if md.fmiVersion != "2.0" or md.coSimulation is None:
            raise ScenarioError(
                f"components.{self.name}.fmu", f"{path.name} is not an FMI 2.0 co-simulation FMU"
            )
        self.variables = {v.name: v for v in md.modelVariables}
        self.unzipdir = extract(str(path))
        self._callbacks = _callbacks(messages)
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        self.instantiated = False
        # raw ctypes functions (argtypes set by fmpy): the per-step calls skip fmpy's wrapper
        dll = self.fmu.dll
        self.set_real = dll.fmi2SetReal
        self.get_real = dll.fmi2GetReal
        self.do_step = dll.fmi2DoStep

    def variable(self, name: str, where: str) -> Any:
        """The model variable ``name`` or a ScenarioError naming ``where``."""
        try:
            return self.variables[name]
        except KeyError:
            raise ScenarioError(where, f"{self.name} has no variable {name!r}") from None

    def resolve(self, name: str, where: str) -> list[str]:
        """Expand ``name`` (vector shorthand) against the model description."""
        names = _expand(name, self.variables)
        if not names:
            raise ScenarioError(where, f"{self.name} has no variable {name!r}")
        return names

    def parameter_values(self, parameters: Mapping[str, Any]) -> list[tuple[Any, Any]]:
        """Validate ``parameters`` against the model description: (variable, typed value)."""
        out = []
        for name, value in parameters.items():
            for flat, item in _flatten_parameter(name, value, self.variables).items():
                where = f"components.{self.name}.parameters.{flat}"
                variable = self.variable(flat, where)
                if variable.causality not in ("parameter", "input") or (
                    variable.variability == "constant"
                ):
                    raise ScenarioError(where, f"is a {variable.causality}, not a parameter")
                out.append((variable, _typed(variable.type, item, where)))
        return out

    def apply(self, values: list[tuple[Any, Any]]) -> None:
        """Set typed start values (before initialization)."""
        groups: dict[str, tuple[list[int], list[Any]]] = {}
        for variable, value in values:
            vrs, vals = groups.setdefault(variable.type, ([], []))
            vrs.append(variable.valueReference)
            vals.append(value)
        for kind, (vrs, vals) in groups.items():
            if kind == "Real":
                self.fmu.setReal(vrs, vals)
            elif kind in ("Integer", "Enumeration"):
                self.fmu.setInteger(vrs, vals)
            elif kind == "Boolean":
                self.fmu.setBoolean(vrs, vals)
            else:
                self.fmu.setString(vrs, vals)

    def start(self, start_time: float, parameters: list[tuple[Any, Any]]) -> None:
        """Instantiate (first run) or reset (later runs), set up and enter initialization."""
        if self.instantiated:
            self.fmu.reset()
        else:
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
            self.instantiated = True
        self.fmu.setupExperiment(startTime=start_time)
        self.apply(parameters)
        self.fmu.enterInitializationMode()

    def free(self) -> None:
        """Terminate and free the instance, remove the unpacked FMU."""
        try:
            if self.instantiated:
                with contextlib.suppress(Exception):  # a failed FMU may refuse terminate
                    self.fmu.terminate()
                self.fmu.freeInstance()
            else:
                self.fmu.freeLibrary()
        finally:
            self.instantiated = False
            shutil.rmtree(self.unzipdir, ignore_errors=True)


_LOG: dict[str, Any] = {}


def _callbacks(messages: MutableSequence[str]) -> fmi2CallbackFunctions:
    """FMI callbacks whose logger appends ``instance [status] message`` to ``messages``.

    fmpy's variadic-logger proxy keeps one Python logger per process, so a single callbacks
    structure is shared and pointed at the list of the master created last (masters are used
    one after the other).
    """
    _LOG["messages"] = messages
    _LOG.setdefault("warnings", {})
    if "callbacks" in _LOG:
        return _LOG["callbacks"]
    from fmpy import calloc, free

    def log(env: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
        name = instance.decode("utf-8", "replace") if instance else "?"
        text = message.decode("utf-8", "replace") if message else ""
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        line = f"{name} [{label}] {text}"
        _LOG["messages"].append(line)
        if label in _WARNING_STATUS:
            counted = _LOG["warnings"]
            counted[line] = counted.get(line, 0) + 1

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(log)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(callbacks))
    except Exception:  # pragma: no cover - fmpy without its logging helper
        pass
    _LOG["callbacks"] = callbacks
    _LOG["log"] = log
    return callbacks


def _typed(kind: str, value: Any, where: str) -> Any:
    """Convert a scenario value to the FMI type ``kind`` or raise naming ``where``."""
    if kind == "Real":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(where, f"must be a number, got {value!r}")
        return float(value)
    if kind in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
            raise ScenarioError(where, f"must be an integer, got {value!r}")
        return int(value)
    if kind == "Boolean":
        if isinstance(value, bool) or value in (0, 1):
            return bool(value)
        raise ScenarioError(where, f"must be true or false, got {value!r}")
    if not isinstance(value, str):
        raise ScenarioError(where, f"must be a string, got {value!r}")
    return value


@dataclass
class _Route:
    """Per-FMU I/O plan: inputs gathered from, outputs written to the signal vector."""

    in_names: list[str]
    in_index: np.ndarray
    gather: Callable[[], None]
    in_vr: Any
    in_buf: Any
    in_view: np.ndarray
    out_offset: int
    out_names: list[str]
    out_vr: Any
    out_ptr: Any
    other: list[tuple[str, Any, Any, np.ndarray, slice]]  # (type, vr array, buffer, view, slot)
    read_other: Callable[[], int] | None = None
    n_step: int = 0  # the first n_step Real outputs are read every step
    rec_vr: Any = None  # the others only at recording points
    rec_ptr: Any = None


class Master:
    """Loads a :class:`System` once and runs it any number of times.

    FMUs are unpacked and their libraries loaded in the constructor; the first run instantiates
    them and later runs reuse the instances through ``fmi2Reset`` (many short runs, such as the
    Remark-4 weight search, do not re-instantiate). Use as a context manager or call
    :meth:`close`.

    Parameters
    ----------
    system : System
        Components, sources, connections, order, recorded outputs, divergence bounds.
    """

    def __init__(self, system: System) -> None:
        self.system = system
        self.messages: collections.deque[str] = collections.deque(maxlen=MAX_MESSAGES)
        # set by Ctrl-C, SIGTERM or stop() during a run: stop cleanly, keep the results (a C
        # int, which the C loop reads at every step as the Python loop does)
        self._stop = (ctypes.c_int * 1)()
        self.slaves: dict[str, _Slave] = {}
        self._source_slaves: dict[str, _Slave | None] | None = None  # the C loop's, on demand
        try:
            for component in system.components:
                self.slaves[component.name] = _Slave(component, self.messages)
            self._plan()
        except BaseException:
            self.close()
            raise

    def stop(self) -> None:
        """Ask the running loop to stop after the current step, as Ctrl-C does (from a sink,
        a progress callback or another thread): the run ends interrupted, its rows kept."""
        self._stop[0] = 1

    # -- layout ------------------------------------------------------------------------------
    def _signal_names(self, name: str, where: str) -> list[str]:
        """Expand ``element.variable`` into full signal names."""
        element, variable = split_signal(name)
        if element in self.system.sources:
            source = self.system.sources[element]
            names = _expand(variable, dict.fromkeys(source.names))
            if not names:
                raise ScenarioError(where, f"source {element} has no output {variable!r}")
            return [f"{element}.{v}" for v in names]
        slave = self.slaves[element]
        return [f"{element}.{v}" for v in slave.resolve(variable, where)]

    def _size_mismatch(self, connection: Any, ends: list[str], starts: list[str]) -> str:
        """Which FMU has which size, and how to rebuild the one that does not fit."""
        sides = []
        hint = ""
        for signal, count in ((connection.end, len(ends)), (connection.start, len(starts))):
            element = split_signal(signal)[0]
            if element not in self.slaves:
                sides.append(f"{signal} has {count}")
                continue
            slave = self.slaves[element]
            n = slave.variables.get("n")
            structural = n is not None and n.variability == "constant" and n.start is not None
            size = f" (built with n = {n.start})" if structural else ""
            sides.append(f"{signal} of {slave.component.fmu} has {count}{size}")
            if structural:
                other = len(starts) if signal == connection.end else len(ends)
                folder = slave.component.fmu.parent
                hint = (
                    f"; rebuild {slave.component.fmu.name} for n = {other} (python build_fmu.py "
                    f"--only controller --n {other} --dist {folder}) or point --dist at FMUs "
                    "built for each other"
                )
        return "sizes differ: " + ", ".join(sides) + hint

    def _plan(self) -> None:
        system = self.system
        pairs: list[tuple[str, str]] = []  # (end, start) full signal names
        for connection in system.connections:
            where = f"connections.{connection.end}"
            ends = self._signal_names(connection.end, where)
            starts = self._signal_names(connection.start, where)
            if len(ends) != len(starts):
                raise ScenarioError(where, self._size_mismatch(connection, ends, starts))
            if len(ends) > 1 and [_indices(e) for e in ends] != [_indices(s) for s in starts]:
                raise ScenarioError(where, f"indices do not match those of {connection.start}")
            pairs.extend(zip(ends, starts, strict=True))
        driven: dict[str, str] = {}
        for end, start in pairs:
            if end in driven:
                raise ScenarioError(f"connections.{end}", "input is connected twice")
            element, variable = split_signal(end)
            v = self.slaves[element].variable(variable, f"connections.{end}")
            if v.causality != "input":
                raise ScenarioError(f"connections.{end}", f"is a {v.causality}, not an input")
            if v.type != "Real":
                raise ScenarioError(f"connections.{end}", "only Real inputs can be connected")
            element, variable = split_signal(start)
            if element in self.slaves:
                w = self.slaves[element].variable(variable, f"connections.{end}")
                if w.causality != "output":
                    raise ScenarioError(
                        f"connections.{end}", f"{start} is a {w.causality}, not an output"
                    )
            driven[end] = start
        self.connections = driven
        # signals: every source output, then per FMU the outputs needed (connected/recorded)
        # outputs read every step (connected or bounded) come first in each FMU's block, the
        # outputs only recorded are read at the recording points
        needed: dict[str, list[str]] = {name: [] for name in self.slaves}
        every_step: set[str] = set(driven.values())
        wanted = list(driven.values())
        for name in system.bounds:
            signals = self._signal_names(name, f"divergence.bounds.{name}")
            every_step.update(signals)
            wanted.extend(signals)
        for name in system.outputs:
            wanted.extend(self._signal_names(name, f"record.signals.{name}"))
        for signal in sorted(wanted, key=lambda x: x not in every_step):
            element, variable = split_signal(signal)
            if element in needed and variable not in needed[element]:
                needed[element].append(variable)
        self._every_step = every_step
        names: list[str] = []
        self.source_slots: list[tuple[Callable[[float], tuple[float, ...]], int, int]] = []
        for sname, source in system.sources.items():
            start = len(names)
            names.extend(f"{sname}.{v}" for v in source.names)
            self.source_slots.append((source.values, start, len(names)))
        real_blocks: dict[str, tuple[int, list[str]]] = {}
        step_counts: dict[str, int] = {}
        other_blocks: dict[str, list[tuple[str, list[str], int]]] = {}
        for sname in system.order:  # type: ignore[union-attr]
            slave = self.slaves[sname]
            reals = [v for v in needed[sname] if slave.variables[v].type == "Real"]
            real_blocks[sname] = (len(names), reals)
            step_counts[sname] = sum(f"{sname}.{v}" in every_step for v in reals)
            names.extend(f"{sname}.{v}" for v in reals)
            other_blocks[sname] = []
            for kind in ("Integer", "Enumeration", "Boolean"):
                vs = [v for v in needed[sname] if slave.variables[v].type == kind]
                if vs:
                    other_blocks[sname].append((kind, vs, len(names)))
                    names.extend(f"{sname}.{v}" for v in vs)
        self.signal_names = names
        index = {n: i for i, n in enumerate(names)}
        self.signals = (ctypes.c_double * max(len(names), 1))()
        self.signal_view = np.ctypeslib.as_array(self.signals)[: len(names)]
        base = ctypes.addressof(self.signals)
        self.routes: dict[str, _Route] = {}
        for sname in system.order:  # type: ignore[union-attr]
            slave = self.slaves[sname]
            ins = [e for e in driven if split_signal(e)[0] == sname]
            in_vars = [slave.variables[split_signal(e)[1]] for e in ins]
            in_buf = (fmi2Real * max(len(ins), 1))()
            offset, reals = real_blocks[sname]
            other = []
            for kind, vs, slot in other_blocks[sname]:
                ctype = ctypes.c_int
                buf = (ctype * len(vs))()
                refs = [slave.variables[v].valueReference for v in vs]
                vr = (fmi2ValueReference * len(vs))(*refs)
                other.append(
                    (kind, vr, buf, np.ctypeslib.as_array(buf), slice(slot, slot + len(vs)))
                )
            in_index = [index[driven[e]] for e in ins]
            self.routes[sname] = _Route(
                in_names=ins,
                in_index=np.array(in_index, dtype=np.intp),
                gather=_gatherer(self.signals, in_index, in_buf),
                in_vr=(fmi2ValueReference * max(len(ins), 1))(*[v.valueReference for v in in_vars]),
                in_buf=in_buf,
                in_view=np.ctypeslib.as_array(in_buf)[: len(ins)],
                out_offset=offset,
                out_names=reals,
                out_vr=(fmi2ValueReference * max(len(reals), 1))(
                    *[slave.variables[v].valueReference for v in reals]
                ),
                out_ptr=ctypes.cast(base + 8 * offset, ctypes.POINTER(ctypes.c_double)),
                other=other,
                n_step=step_counts[sname],
                rec_vr=(fmi2ValueReference * max(len(reals) - step_counts[sname], 1))(
                    *[slave.variables[v].valueReference for v in reals[step_counts[sname] :]]
                ),
                rec_ptr=ctypes.cast(
                    base + 8 * (offset + step_counts[sname]), ctypes.POINTER(ctypes.c_double)
                ),
            )
            self.routes[sname].read_other = self._other_reader(sname) if other else None
        bounds = np.full(len(names), math.inf)
        for name, bound in system.bounds.items():
            for signal in self._signal_names(name, f"divergence.bounds.{name}"):
                bounds[index[signal]] = float(bound)
        # |s|·(1/bound) > 1 or non-finite (inf·0 = NaN) stops the run
        self.inverse_bounds = np.where(np.isinf(bounds), 0.0, 1.0 / bounds)
        self.bounds = bounds
        self.start_values = np.zeros(len(names))
        for i, name in enumerate(names):
            element, variable = split_signal(name)
            if element in self.slaves:
                start = self.slaves[element].variables[variable].start
                try:
                    self.start_values[i] = float(start) if start is not None else 0.0
                except (TypeError, ValueError):
                    self.start_values[i] = 0.0

    # -- running -----------------------------------------------------------------------------
    def _other_reader(self, sname: str) -> Callable[[], int]:
        """A function reading the non-Real outputs of ``sname`` into the signal vector."""
        slave, route = self.slaves[sname], self.routes[sname]
        fmu, signals, dll = slave.fmu, self.signals, slave.fmu.dll  # instantiated later
        plan = [
            (
                dll.fmi2GetBoolean if kind == "Boolean" else dll.fmi2GetInteger,
                vr,
                len(buf),
                buf,
                slot.start,
                slot.stop,
            )
            for kind, vr, buf, _view, slot in route.other
        ]

        def read() -> int:
            status = 0
            comp = fmu.component
            for getter, vr, n, buf, a, b in plan:
                status = max(status, getter(comp, vr, n, buf))
                signals[a:b] = buf[:]
            return status

        return read

    def _record_reader(self, sname: str) -> Callable[[], int]:
        """A function reading the outputs of ``sname`` that are recorded but not routed."""
        slave, route = self.slaves[sname], self.routes[sname]
        fmu, get_real, other = slave.fmu, slave.get_real, route.read_other
        n_rec = len(route.out_names) - route.n_step
        rec_vr, rec_ptr = route.rec_vr, route.rec_ptr

        def read() -> int:
            status = get_real(fmu.component, rec_vr, n_rec, rec_ptr) if n_rec else 0
            if other is not None:
                status = max(status, other())
            return status

        return read

    def _read_outputs(self, sname: str) -> int:
        """Read one FMU's outputs into the signal vector; returns the worst status."""
        slave, route = self.slaves[sname], self.routes[sname]
        status = 0
        if route.out_names:
            status = slave.get_real(
                slave.fmu.component, route.out_vr, len(route.out_names), route.out_ptr
            )
        if route.read_other is not None:
            status = max(status, route.read_other())
        return status

    def _write_inputs(self, sname: str) -> int:
        slave, route = self.slaves[sname], self.routes[sname]
        n = len(route.in_names)
        if not n:
            return 0
        route.gather()
        return slave.set_real(slave.fmu.component, route.in_vr, n, route.in_buf)

    def _write_initial_inputs(self, sname: str, ready: set[str]) -> None:
        """Set the inputs of ``sname`` whose driver (source or FMU) is already initialized.

        The others keep their own start values (e.g. τ = 0 for the plant before the controller
        has computed its first output).
        """
        slave, route = self.slaves[sname], self.routes[sname]
        refs, values = [], []
        for k, end in enumerate(route.in_names):
            if split_signal(self.connections[end])[0] in ready:
                refs.append(route.in_vr[k])
                values.append(float(self.signal_view[route.in_index[k]]))
        if refs:
            slave.fmu.setReal(refs, values)

    def _set_sources(self, t: float) -> None:
        for values, a, b in self.source_slots:
            self.signals[a:b] = values(t)

    def run(
        self,
        stop_time: float,
        step_size: float,
        output_interval: float | None = None,
        *,
        start_time: float = 0.0,
        algorithm: Algorithm = "gauss-seidel",
        parameters: Mapping[str, Mapping[str, Any]] | None = None,
        ssp_compatible: bool = False,
        progress: bool | None = None,
        description: str = "co-simulation",
        sink: Sink | None = None,
        loop: LoopChoice = "auto",
    ) -> RunOutcome:
        """Run the system once.

        Parameters
        ----------
        stop_time, step_size : float
            End time and fixed communication step h (s); ``stop_time − start_time`` must be a
            whole number of steps.
        output_interval : float, optional
            Recording interval, a whole multiple of ``step_size`` (default: ``step_size``).
        start_time : float
            Initial time t0.
        algorithm : {"gauss-seidel", "jacobi"}
            Stepping order (see the module docstring).
        parameters : mapping, optional
            ``{component: {name: value}}`` overriding the components' parameters for this run.
        ssp_compatible : bool
            Jacobi with the conventions of fmpy's ``simulate_ssp`` (for the cross-check).
        progress : bool, optional
            Show a tqdm progress bar (appears only after 1 s); default: when stderr is a tty.
        description : str
            Label of the progress bar.
        sink : callable, optional
            Receives the recorded rows in chunks (a 2-D float64 array, columns ``time`` and
            :attr:`signal_names`; valid only during the call) instead of keeping them: the
            returned result then has no rows (see "Streaming" in the module docstring).
        loop : {"auto", "fast", "python"}
            Which stepping loop runs the steps: the C loop (:mod:`cosim.fast_loop`, bit for
            bit the Python one), the Python loop, or (``auto``) the C loop whenever the run
            allows it. ``fast`` on a run that does not is a :class:`ScenarioError` saying why.
            The outcome's ``settings["loop"]`` says which ran (and ``loop_note`` why not the
            C loop under ``auto``).

        Returns
        -------
        RunOutcome
            The recorded result and how the run ended.
        """
        h, t0 = float(step_size), float(start_time)
        n_steps, every = _step_counts(t0, float(stop_time), h, output_interval)
        if algorithm not in ("gauss-seidel", "jacobi"):
            raise ScenarioError("simulation.algorithm", f"unknown algorithm {algorithm!r}")
        if ssp_compatible and algorithm != "jacobi":
            raise ScenarioError("simulation.ssp_compatible", "requires algorithm = 'jacobi'")
        if loop not in ("auto", "fast", "python"):
            raise ScenarioError("simulation.loop", f"must be auto, fast or python, got {loop!r}")
        loop_note = self._fast_loop_obstacle(loop, ssp_compatible)
        if loop_note and loop == "fast":
            raise ScenarioError("simulation.loop", f"the C loop cannot run this: {loop_note}")
        parameters = parameters or {}
        unknown = set(parameters) - set(self.slaves)
        if unknown:
            raise ScenarioError(sorted(unknown)[0], "no such component")
        typed = {
            name: slave.parameter_values(
                {**slave.component.parameters, **dict(parameters.get(name, {}))}
            )
            for name, slave in self.slaves.items()
        }
        self.messages.clear()
        _LOG["messages"] = self.messages
        _LOG["warnings"] = counted = {}
        recorder = _Recorder(n_steps // every + 2, 1 + len(self.signal_names), sink)
        records = recorder.buffer
        clock = _time.perf_counter()
        order = list(self.system.order)  # type: ignore[arg-type]
        sig = self.signal_view
        try:
            sig[:] = self.start_values
            if not ssp_compatible:
                self._set_sources(t0)
            # initialization in reverse stepping order: for [controller, plant] the plant's
            # initial outputs x(t0) are available when the controller initializes
            ready = set(self.system.sources)
            for sname in reversed(order):
                self.slaves[sname].start(t0, typed[sname])
                if not ssp_compatible:
                    self._write_initial_inputs(sname, ready)
                self.slaves[sname].fmu.exitInitializationMode()
                if not ssp_compatible:
                    self._read_outputs(sname)
                ready.add(sname)
            if ssp_compatible:
                sig[:] = 0.0
            if not loop_note:
                self._start_source_fmus(t0)
        except ScenarioError:
            raise
        except Exception as error:
            detail = self.messages[-1] if self.messages else str(error)
            raise SimulationError(f"initialization failed: {detail}") from None
        init_time = _time.perf_counter() - clock
        records[0, 0] = t0
        records[0, 1:] = sig
        recorder.row = 1
        if loop_note:
            stepper = self._gauss_seidel if algorithm == "gauss-seidel" else self._jacobi
        else:
            stepper = functools.partial(self._fast, jacobi=algorithm == "jacobi")
        show = progress if progress is not None else _stderr_is_tty()
        clock = _time.perf_counter()
        with np.errstate(invalid="ignore", over="ignore"), _sigint_flag(self._stop):
            steps, failure, t_fail, rows = stepper(
                t0, h, n_steps, every, recorder, show, description, ssp_compatible
            )
        wall = _time.perf_counter() - clock
        error = failure.startswith(STOPPED_BY_ERROR)
        if error:  # the rows recorded so far are the result: it ends at the last of them
            steps = (recorder.flushed + rows - 1) * every
            t_fail = t0 + steps * h
        elif failure:
            if not ssp_compatible:
                self._set_sources(t_fail)
            with contextlib.suppress(Exception):  # the FMU may refuse after an error
                for sname in order:
                    self._read_outputs(sname)
            rows = recorder.full(rows)
            records[rows, 0] = t_fail
            records[rows, 1:] = sig
            rows += 1
        recorder.row = rows
        result = recorder.result(self.signal_names)
        return RunOutcome(
            result=result,
            diverged=bool(failure) and failure != INTERRUPTED and not error,
            diverged_at=t_fail if failure else None,
            interrupted=failure == INTERRUPTED,
            error=error,
            rows=recorder.total,
            reason=failure,
            steps=steps,
            wall_time=wall,
            init_time=init_time,
            messages=list(self.messages),
            warnings=counted,
            settings={
                "algorithm": algorithm,
                "ssp_compatible": ssp_compatible,
                "start_time": t0,
                "stop_time": float(stop_time),
                "step_size": h,
                "output_interval": every * h,
                "order": order,
                "loop": "python" if loop_note else "fast",
                **({"loop_note": loop_note} if loop_note else {}),
            },
        )

    def _check(self, check: np.ndarray) -> str:
        """'' when every signal is finite and within its bound, else a one-line reason.

        The test is ``|s·(1/b)| <= 1`` for every signal (NaN fails it; an unbounded signal has
        1/b = 0, and a non-finite one gives inf·0 = NaN), the C loop's. Σ(s·(1/b))² <= 1, one
        dot product, implies it (a sum of non-negative terms is at least its largest term, in
        floating point too) and is tried first.
        """
        sig = self.signal_view
        np.multiply(sig, self.inverse_bounds, out=check)
        if check.dot(check) <= 1.0:
            return ""
        for name, value, scaled, bound in zip(
            self.signal_names, sig, check, self.bounds, strict=True
        ):
            if not math.isfinite(value):
                return f"{name} = {value} is not finite"
            if not abs(scaled) <= 1.0:
                return f"|{name}| = {abs(value):.6g} exceeds the bound {bound:g}"
        return ""  # each signal within its bound, only their sum of squares beyond 1

    def _fmu_failure(self, sname: str, call: str, status: int) -> str:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        last = [m for m in self.messages if m.startswith(sname + " ")]
        detail = f": {last[-1].split('] ', 1)[-1]}" if last else ""
        return f"{sname}.{call} returned {label}{detail}"

    def _loop_setup(
        self, n_steps: int, show: bool, description: str
    ) -> tuple[np.ndarray, np.ndarray, Any, int]:
        """Shared set-up of the stepping loops: signals, bound-check buffer, bar, bar chunk."""
        sig = self.signal_view
        bar = _progress(n_steps, show, description)
        return sig, np.empty_like(sig), bar, max(1, min(n_steps // 100, 10000))

    def _gauss_seidel(
        self,
        t0: float,
        h: float,
        n_steps: int,
        every: int,
        recorder: _Recorder,
        show: bool,
        description: str,
        ssp_compatible: bool,
    ) -> tuple[int, str, float, int]:
        inv = self.inverse_bounds
        sources = self.source_slots
        signals = self.signals
        multiply = np.multiply
        stop = self._stop
        plan = []
        for sname in self.system.order:  # type: ignore[union-attr]
            slave, route = self.slaves[sname], self.routes[sname]
            plan.append(
                (
                    sname,
                    slave.fmu.component,
                    slave.set_real,
                    slave.do_step,
                    slave.get_real,
                    len(route.in_names),
                    route.gather,
                    route.in_vr,
                    route.in_buf,
                    route.n_step,
                    route.out_vr,
                    route.out_ptr,
                )
            )
        recorders = [
            (sname, self._record_reader(sname))
            for sname in self.system.order  # type: ignore[union-attr]
            if self.routes[sname].n_step < len(self.routes[sname].out_names)
            or self.routes[sname].read_other is not None
        ]
        sig, check, bar, chunk = self._loop_setup(n_steps, show, description)
        records, capacity = recorder.buffer, len(recorder.buffer)
        row = recorder.row
        k = 0
        t = t0
        try:
            for k in range(n_steps):
                t = t0 + k * h
                for values, a, b in sources:
                    signals[a:b] = values(t)
                for (
                    sname,
                    comp,
                    set_real,
                    do_step,
                    get_real,
                    n_in,
                    gather,
                    ivr,
                    ibuf,
                    n_out,
                    ovr,
                    optr,
                ) in plan:
                    if n_in:
                        gather()
                        if set_real(comp, ivr, n_in, ibuf) > 1:
                            return k, self._fmu_failure(sname, "setReal", 3), t, row
                    status = do_step(comp, t, h, 1)
                    if status > 1:
                        return k, self._fmu_failure(sname, "doStep", status), t, row
                    if n_out and get_real(comp, ovr, n_out, optr) > 1:
                        return k, self._fmu_failure(sname, "getReal", 3), t, row
                if stop[0]:
                    return k + 1, INTERRUPTED, t0 + (k + 1) * h, row
                recording = (k + 1) % every == 0
                if recording:  # sources at t_{k+1}, outputs that are only recorded
                    t_next = t0 + (k + 1) * h
                    for values, a, b in sources:
                        signals[a:b] = values(t_next)
                    for sname, read in recorders:
                        if read() > 1:
                            return k + 1, self._fmu_failure(sname, "get", 3), t + h, row
                # fast test: Σ(s_i/b_i)² ≤ 1 implies every |s_i| ≤ b_i, and a non-finite value
                # makes it NaN (unbounded signals have 1/b = 0 and inf·0 = NaN)
                multiply(sig, inv, out=check)
                if not check.dot(check) <= 1.0 and self._check(check):
                    return k + 1, self._check(check), t0 + (k + 1) * h, row
                if recording:
                    records[row, 0] = t0 + (k + 1) * h
                    records[row, 1:] = sig
                    row += 1
                    if row == capacity:
                        row = recorder.full(row)
                if (k + 1) % chunk == 0 and bar is not None:
                    bar.update(chunk)
            return n_steps, "", t0 + n_steps * h, row
        except KeyboardInterrupt:
            return k, INTERRUPTED, t0 + k * h, row
        except Exception as exc:  # an error of the master's own work: keep the rows
            return k, _stopped_by(exc), t0 + k * h, row
        finally:
            _close(bar)

    def _jacobi(
        self,
        t0: float,
        h: float,
        n_steps: int,
        every: int,
        recorder: _Recorder,
        show: bool,
        description: str,
        ssp_compatible: bool,
    ) -> tuple[int, str, float, int]:
        order = list(self.system.order)  # type: ignore[arg-type]
        slaves = [self.slaves[s] for s in order]
        sig, check, bar, chunk = self._loop_setup(n_steps, show, description)
        records, capacity = recorder.buffer, len(recorder.buffer)
        row = recorder.row
        t = t0
        try:
            for k in range(n_steps):
                if not ssp_compatible:
                    t = t0 + k * h
                    self._set_sources(t)
                for sname in order:
                    if self._write_inputs(sname) > 1:
                        return k, self._fmu_failure(sname, "setReal", 3), t, row
                for sname, slave in zip(order, slaves, strict=True):
                    status = slave.do_step(slave.fmu.component, t, h, 1)
                    if status > 1:
                        return k, self._fmu_failure(sname, "doStep", status), t, row
                for sname in order:
                    if self._read_outputs(sname) > 1:
                        return k, self._fmu_failure(sname, "getReal", 3), t, row
                if ssp_compatible:
                    # fmpy applies the source value at t to the inputs after the step at t
                    self._set_sources(t)
                    t += h
                    t_end = t
                else:
                    t_end = t0 + (k + 1) * h
                if self._stop[0]:
                    return k + 1, INTERRUPTED, t_end, row
                if not ssp_compatible and (k + 1) % every == 0:
                    self._set_sources(t_end)
                reason = self._check(check)
                if reason:
                    return k + 1, reason, t_end, row
                if (k + 1) % every == 0:
                    records[row, 0] = t_end
                    records[row, 1:] = sig
                    row += 1
                    if row == capacity:
                        row = recorder.full(row)
                if (k + 1) % chunk == 0 and bar is not None:
                    bar.update(chunk)
            return n_steps, "", t, row
        except KeyboardInterrupt:
            return k, INTERRUPTED, t, row
        except Exception as exc:  # an error of the master's own work: keep the rows
            return k, _stopped_by(exc), t, row
        finally:
            _close(bar)

    # -- the C loop ---------------------------------------------------------------------------
    def _fast_loop_obstacle(self, loop: LoopChoice, ssp_compatible: bool) -> str:
        """Why this run cannot use the C loop ('' when it can)."""
        if loop == "python":
            return "simulation.loop = python"
        if ssp_compatible:
            return "fmpy's SSP conventions (ssp_compatible) accumulate time as t += h"
        try:
            fast_loop.load_library()
        except fast_loop.FastLoopError as error:
            return str(error).splitlines()[0]
        return self._load_source_fmus()

    def _load_source_fmus(self) -> str:
        """Load a reference-trajectory FMU for every source that is not a constant (once);
        '' or why a source has none."""
        if self._source_slaves is not None:
            return self._source_obstacle
        self._source_slaves, self._source_obstacle = {}, ""
        folders = sorted({component.fmu.resolve().parent for component in self.system.components})
        for name, source in self.system.sources.items():
            if isinstance(source, Constant):
                self._source_slaves[name] = None
                continue
            try:
                parameters = source.fmu_parameters()
            except ScenarioError:
                self._source_obstacle = f"source {name}: no FMU computes a {source.kind} source"
                break
            n = source_joints(source)
            found = [fmus[n] for fmus in map(reference_fmus, folders) if n in fmus]
            if not found:
                self._source_obstacle = (
                    f"source {name}: no reference-trajectory FMU for n = {n} beside the "
                    "system's FMUs (python build_fmu.py writes ReferenceTrajectory.fmu)"
                )
                break
            self._source_slaves[name] = _Slave(Component(name, found[0], parameters), self.messages)
        return self._source_obstacle

    def _start_source_fmus(self, t0: float) -> None:
        """Instantiate (or reset) and initialise the sources' FMUs at ``t0``."""
        for slave in (s for s in self._source_slaves.values() if s is not None):  # type: ignore[union-attr]
            slave.start(t0, slave.parameter_values(slave.component.parameters))
            slave.fmu.exitInitializationMode()

    def _fast(
        self,
        t0: float,
        h: float,
        n_steps: int,
        every: int,
        recorder: _Recorder,
        show: bool,
        description: str,
        ssp_compatible: bool,
        *,
        jacobi: bool,
    ) -> tuple[int, str, float, int]:
        """The steps in C (:mod:`cosim.fast_loop`), in blocks of about :data:`BLOCK_SECONDS`;
        the same return as :meth:`_gauss_seidel` and :meth:`_jacobi`, bit for bit."""
        order = list(self.system.order)  # type: ignore[arg-type]
        plans = []
        for (name, source), (values, start, _stop) in zip(
            self.system.sources.items(), self.source_slots, strict=True
        ):
            slave = self._source_slaves[name]  # type: ignore[index]
            vrs = [slave.variables[v].valueReference for v in source.names] if slave else []
            plans.append(fast_loop.SourcePlan(slave, vrs, start, values(t0)))
        loop = fast_loop.FastLoop(
            [(self.slaves[name], self.routes[name]) for name in order],
            plans,
            self.signals,
            self.inverse_bounds,
            recorder.buffer,
            self._stop,
            t0=t0,
            h=h,
            every=every,
            jacobi=jacobi,
        )
        _sig, check, bar, _chunk = self._loop_setup(n_steps, show, description)
        row, k, block = recorder.row, 0, 100
        clock = _time.perf_counter
        try:
            while k < n_steps:
                started = clock()
                result = loop.run(k, min(n_steps, k + block), row)
                # the next block takes about BLOCK_SECONDS: Python (the bar, Ctrl-C's handler,
                # which sets the flag the C loop reads) gets control that often
                elapsed = max(clock() - started, 1e-6)
                block = max(1, min(100_000, int(block * BLOCK_SECONDS / elapsed)))
                if bar is not None:
                    bar.update(result.steps - k)
                k, row, ending = result.steps, result.row, result.ending
                if ending == fast_loop.BUFFER_FULL:
                    row = recorder.full(row)
                elif ending == fast_loop.STOPPED:
                    return k, INTERRUPTED, t0 + k * h, row
                elif ending == fast_loop.DIVERGED:
                    return k, self._check(check), t0 + k * h, row
                elif ending != fast_loop.DONE:
                    name, call = loop.names[result.component], fast_loop.CALLS[result.call]
                    failure = self._fmu_failure(name, call, result.status)
                    if ending == fast_loop.READ_FAILED:  # at t_k + h, as the Python loop has it
                        return k, failure, (t0 + (k - 1) * h) + h, row
                    return k, failure, t0 + k * h, row
            return n_steps, "", t0 + n_steps * h, row
        except KeyboardInterrupt:
            return k, INTERRUPTED, t0 + k * h, row
        except Exception as exc:  # an error of the master's own work: keep the rows
            return k, _stopped_by(exc), t0 + k * h, row
        finally:
            _close(bar)

    def close(self) -> None:
        """Free every FMU instance and remove the unpacked files."""
        sources = [s for s in (self._source_slaves or {}).values() if s is not None]
        for slave in [*self.slaves.values(), *sources]:
            slave.free()
        self.slaves.clear()
        self._source_slaves = None

    def __enter__(self) -> Master:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Recorder:
    """The rows of a run: all kept (no sink) or handed to ``sink`` a chunk at a time."""

    def __init__(self, rows: int, width: int, sink: Sink | None) -> None:
        capacity = rows if sink is None else max(2, min(rows, CHUNK_ROWS))
        self.buffer = np.empty((capacity, width))
        self.sink = sink
        self.row = 0  # rows in the buffer
        self.flushed = 0  # rows handed to the sink

    def full(self, row: int) -> int:
        """Hand the buffer's ``row`` rows to the sink when it is full; the new row count."""
        if self.sink is None or row < len(self.buffer):
            return row
        self.sink(self.buffer[:row])
        self.flushed += row
        return 0

    @property
    def total(self) -> int:
        return self.flushed + self.row

    def result(self, names: list[str]) -> np.ndarray:
        """The kept rows as a structured array (after handing the rest to the sink)."""
        dtype = np.dtype([("time", np.float64)] + [(n, np.float64) for n in names])
        if self.sink is not None:
            if self.row:
                self.sink(self.buffer[: self.row])
                self.flushed += self.row
                self.row = 0
            return np.empty(0, dtype=dtype)
        result = np.empty(self.row, dtype=dtype)
        result.view(np.float64).reshape(self.row, -1)[:] = self.buffer[: self.row]
        return result


def _gatherer(signals: Any, index: list[int], buffer: Any) -> Callable[[], None]:
    """A function copying ``signals[index]`` into ``buffer`` (faster than numpy for a few)."""
    if not index:
        return lambda: None
    if len(index) == 1:
        (i,) = index

        def gather_one() -> None:
            buffer[0] = signals[i]

        return gather_one
    getter = operator.itemgetter(*index)

    def gather() -> None:
        buffer[:] = getter(signals)

    return gather


@contextlib.contextmanager
def _sigint_flag(flag: Any) -> Any:
    """While active, Ctrl-C (SIGINT) and SIGTERM set ``flag[0]`` instead of ending the process.

    A KeyboardInterrupt raised inside a pythonfmu callback would become an FMI error (or a
    fatal state); the master instead stops at the end of the current step and keeps the rows.
    SIGTERM (``kill``, a CI job's timeout) is handled the same way, so a run ended from outside
    renames its result files into place instead of leaving temporary files behind.
    """
    import signal
    import threading

    flag[0] = False
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        flag[0] = True

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


def _stopped_by(error: Exception) -> str:
    """The reason of a run an exception in the master's own work stopped."""
    return f"{STOPPED_BY_ERROR}{type(error).__name__}: {error}"


def _close(bar: Any) -> None:
    """Close a progress bar (None: none); a stderr that can no longer be written (a closed
    pipe) does not turn the end of a run into an error."""
    if bar is not None:
        with contextlib.suppress(OSError):
            bar.close()


def _stderr_is_tty() -> bool:
    import sys

    return sys.stderr.isatty()


def _progress(total: int, show: bool, description: str) -> Any:
    """A tqdm bar that appears only after one second (runs shorter than that show none)."""
    if not show:
        return None
    from tqdm import tqdm

    return tqdm(total=total, delay=1.0, desc=description, unit="step", unit_scale=True)


def _step_counts(
    t0: float, stop: float, h: float, output_interval: float | None
) -> tuple[int, int]:
    """Number of steps and of steps per recorded row, validated."""
    if not (math.isfinite(h) and h > 0):
        raise ScenarioError("simulation.step_size", f"must be > 0, got {h!r}")
    if not (math.isfinite(stop) and stop > t0):
        raise ScenarioError("simulation.stop_time", f"must be > start time {t0}, got {stop!r}")
    n = round((stop - t0) / h)
    if abs(n * h - (stop - t0)) > 1e-9 * max(1.0, abs(stop)):
        raise ScenarioError("simulation.stop_time", f"{stop} is not a whole number of steps {h}")
    interval = h if output_interval is None else float(output_interval)
    every = round(interval / h)
    if every < 1 or abs(every * h - interval) > 1e-9 * max(1.0, interval):
        raise ScenarioError(
            "simulation.output_interval", f"{interval} is not a whole multiple of the step {h}"
        )
    return n, every


def run_system(
    system: System,
    stop_time: float,
    step_size: float,
    output_interval: float | None = None,
    **options: Any,
) -> RunOutcome:
    """Load ``system``, run it once and free it (see :meth:`Master.run` for the options)."""
    with Master(system) as master:
        return master.run(stop_time, step_size, output_interval, **options)


def simulate_system(
    system: System,
    stop_time: float,
    step_size: float,
    output_interval: float | None = None,
    **options: Any,
) -> np.ndarray:
    """Co-simulate ``system`` and return the recorded signals (fmpy's result convention).

    Parameters
    ----------
    system : System
        The system description.
    stop_time, step_size : float
        End time and fixed communication step (s).
    output_interval : float, optional
        Recording interval, a multiple of ``step_size`` (default ``step_size``).
    **options
        ``start_time``, ``algorithm`` ("gauss-seidel" or "jacobi"), ``parameters``,
        ``ssp_compatible``, ``progress`` -- see :meth:`Master.run`.

    Returns
    -------
    numpy.ndarray
        Structured array with a ``time`` field and one field per recorded signal
        (``plant.theta[1]``, ``reference.theta[2]``, ...). If the run diverged the array ends
        at the divergence time and a :class:`DivergenceWarning` is issued; use
        :func:`run_system` to get the status as data.
    """
    outcome = run_system(system, stop_time, step_size, output_interval, **options)
    if outcome.diverged:
        warnings.warn(
            f"run stopped at t = {outcome.diverged_at}: {outcome.reason}",
            DivergenceWarning,
            stacklevel=2,
        )
    return outcome.result


PROBE_TIMEOUT = 120.0
"""Seconds :func:`check_loadable` waits for its child before leaving the FMUs to the run."""


def check_loadable(system: System, start_time: float, step_size: float) -> None:
    """Load, initialise and step every FMU of ``system`` once in a child process first.

    An FMU whose binary is damaged (a valid zip whose library is truncated) kills the process
    that maps it, with SIGBUS or SIGSEGV and no message. Probed in a forked child, such a crash
    becomes a :class:`SimulationError` naming the component and its FMU, and this process goes
    on. Failures that are not crashes (a rejected parameter, an unconnected input) are left to
    the run, which reports them in full; so is a child still busy after
    :data:`PROBE_TIMEOUT`. Without ``os.fork`` nothing is probed.
    """
    import os
    import signal
    import tempfile

    if not hasattr(os, "fork"):  # pragma: no cover - not on Linux or macOS
        return
    with tempfile.TemporaryDirectory(prefix="neurofmu-probe-") as scratch:
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: never returns, whatever happens (Ctrl-C included)
            try:
                os.close(read)
                tempfile.tempdir = scratch  # a crashed child's unpacked FMUs go with it
                _probe_components(system, start_time, step_size, write)
            finally:
                os._exit(0)
        os.close(write)
        status = _wait(pid, PROBE_TIMEOUT)
        with os.fdopen(read) as reached:
            names = reached.read().split()
    if status is None or not os.WIFSIGNALED(status):
        return
    name = names[-1] if names else system.components[0].name
    fmu = system.component(name).fmu
    crash = signal.Signals(os.WTERMSIG(status)).name
    raise SimulationError(
        f"components.{name}.fmu: {fmu}: its code crashed the process that loaded it ({crash}); "
        "the FMU's binary is damaged or not built for this machine: rebuild it"
    )


def _probe_components(system: System, start_time: float, step_size: float, fd: int) -> None:
    """The child of :func:`check_loadable`: write each component's name to ``fd``, then load,
    initialise and step it alone (results and errors ignored, nothing freed)."""
    import os

    messages: list[str] = []
    for component in system.components:
        os.write(fd, f"{component.name}\n".encode())
        with contextlib.suppress(Exception):
            slave = _Slave(component, messages)
            slave.start(start_time, slave.parameter_values(component.parameters))
            slave.fmu.exitInitializationMode()
            slave.do_step(slave.fmu.component, start_time, step_size, 1)


def _wait(pid: int, timeout: float) -> int | None:
    """The wait status of child ``pid``; None when ``timeout`` passes (the child is killed, as
    when Ctrl-C interrupts the wait)."""
    import os
    import signal

    deadline = _time.monotonic() + timeout
    status = None
    try:
        while status is None and _time.monotonic() < deadline:
            done, code = os.waitpid(pid, os.WNOHANG)
            if done:
                status = code
            else:
                _time.sleep(0.02)
    finally:
        if status is None:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
    return status
