"""The master's stepping loop at C speed (``csrc/fast_loop.c``), bit for bit the Python loop.

fmpy stays the FMI library: it loads, instantiates and initialises every FMU, and
:class:`cosim.master.Master` keeps its Python loops as the readable reference. The C loop only
runs the steps, through the FMI functions fmpy resolved, following the master's plan: the
same calls in the same order with the same arguments, the same divergence test, the same
recorded rows. It returns to Python once per block of steps (the progress bar, Ctrl-C, a full
recording buffer handed to the sink).

The signal sources are Python objects; in the C loop each is computed by an instance of the
reference-trajectory FMU found beside the system's FMUs (bit for bit the Python source,
``docs/reference_fmu.md``), stepped after the components: its outputs after the step ending at
t_k are the source's values at t_k. A constant source needs no FMU.

The library is compiled on first use into the cache folder (:func:`fmukit.compiler.
cache_folder`), once per source version, with the flags of every C build here.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

SOURCE = Path(__file__).resolve().parent / "csrc" / "fast_loop.c"

# how a call of neurofmu_loop_run ended (fast_loop.c)
DONE, BUFFER_FULL, STOPPED, DIVERGED, FMU_FAILED, READ_FAILED = range(6)
#: Extra flags of the benchmark's build that times the FMU calls.
TIMING_FLAGS = ("-DNEUROFMU_LOOP_TIMING",)
#: The failed call's name, as the Python loop reports it.
CALLS = ("setReal", "doStep", "getReal", "get")

_P_DOUBLE = ctypes.POINTER(ctypes.c_double)
_P_VR = ctypes.POINTER(ctypes.c_uint)
_P_INT = ctypes.POINTER(ctypes.c_int)
_P_SIZE = ctypes.POINTER(ctypes.c_size_t)


class LoopGroup(ctypes.Structure):
    """Integer, Enumeration or Boolean outputs of one FMU, recorded as doubles."""

    _fields_ = (
        ("boolean", ctypes.c_int),
        ("n", ctypes.c_size_t),
        ("vr", _P_VR),
        ("buffer", _P_INT),
        ("offset", ctypes.c_size_t),
    )


class LoopComponent(ctypes.Structure):
    """One FMU of the stepping order: its functions, inputs and outputs."""

    _fields_ = (
        ("component", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("get_integer", ctypes.c_void_p),
        ("get_boolean", ctypes.c_void_p),
        ("n_in", ctypes.c_size_t),
        ("in_vr", _P_VR),
        ("in_index", _P_SIZE),
        ("in_buffer", _P_DOUBLE),
        ("n_step", ctypes.c_size_t),
        ("n_recorded", ctypes.c_size_t),
        ("out_vr", _P_VR),
        ("out_offset", ctypes.c_size_t),
        ("n_groups", ctypes.c_size_t),
        ("groups", ctypes.POINTER(LoopGroup)),
    )


class LoopSource(ctypes.Structure):
    """A signal source computed by a reference-trajectory FMU (or a constant: no FMU)."""

    _fields_ = (
        ("component", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("n", ctypes.c_size_t),
        ("vr", _P_VR),
        ("stage", _P_DOUBLE),
        ("offset", ctypes.c_size_t),
    )


class Loop(ctypes.Structure):
    """The whole plan of a run: components, sources, signals, bounds, recording buffer."""

    _fields_ = (
        ("n_components", ctypes.c_size_t),
        ("components", ctypes.POINTER(LoopComponent)),
        ("n_sources", ctypes.c_size_t),
        ("sources", ctypes.POINTER(LoopSource)),
        ("signals", _P_DOUBLE),
        ("inverse_bounds", _P_DOUBLE),
        ("n_signals", ctypes.c_size_t),
        ("n_step_signals", ctypes.c_size_t),
        ("step_signals", _P_SIZE),
        ("t0", ctypes.c_double),
        ("h", ctypes.c_double),
        ("every", ctypes.c_longlong),
        ("records", _P_DOUBLE),
        ("capacity", ctypes.c_size_t),
        ("jacobi", ctypes.c_int),
        ("stop", _P_INT),
    )


class LoopResult(ctypes.Structure):
    """How a call ended: steps completed, ending, the failed FMU and call, rows recorded."""

    _fields_ = (
        ("steps", ctypes.c_longlong),
        ("ending", ctypes.c_int),
        ("component", ctypes.c_size_t),
        ("call", ctypes.c_int),
        ("status", ctypes.c_int),
        ("row", ctypes.c_size_t),
    )


_STRUCTURES = (Loop, LoopComponent, LoopSource, LoopGroup, LoopResult)


class FastLoopError(RuntimeError):
    """The C loop cannot be built or loaded here (the master then runs its Python loop)."""


def _digest(flags: Sequence[str]) -> str:
    from fmukit import INCLUDE_DIR

    digest = hashlib.sha256(repr(tuple(flags)).encode())
    digest.update(SOURCE.read_bytes())
    digest.update((INCLUDE_DIR / "fmi2FunctionTypes.h").read_bytes())
    return digest.hexdigest()[:16]


def build_library(*, sanitize: bool = False, timing: bool = False) -> Path:
    """The loop's shared library, compiled once per source version into the cache folder
    (with ``sanitize``: the AddressSanitizer/UndefinedBehaviorSanitizer build of the tests;
    with ``timing``: the benchmark's build, which times every FMU call, see
    ``neurofmu_loop_call_seconds``).

    Raises
    ------
    FastLoopError
        Without a C compiler, when the compilation fails, or when the cache folder cannot be
        written.
    """
    from fmukit import INCLUDE_DIR
    from fmukit.compiler import CFLAGS, SANITIZE_FLAGS, CompilerError, cache_folder, run_compiler

    flags = [*CFLAGS, *(SANITIZE_FLAGS if sanitize else ()), *(TIMING_FLAGS if timing else ())]
    path = cache_folder() / "fast-loop" / f"libneurofmu_loop-{_digest(flags)}.so"
    if path.is_file():
        return path
    partial = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    arguments = [*flags, "-shared", f"-I{INCLUDE_DIR}", "-o", str(partial), str(SOURCE), "-lm"]
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        run_compiler(arguments, "the co-simulation loop")
        partial.replace(path)  # atomic: processes compiling at once all end with one whole file
    except (CompilerError, OSError) as error:  # no compiler, a cache folder we cannot write
        raise FastLoopError(f"cannot build the C loop in {path.parent}: {error}") from None
    return path


_LIBRARY: dict[str, Any] = {}


def load_library(path: Path | None = None) -> Any:
    """Load the loop (``path``, default :func:`build_library`) and make it the one the master
    uses in this process; its structures' sizes are checked against the ctypes layout.

    Raises
    ------
    FastLoopError
        When it cannot be built, or ``path`` is not the loop of this source version.
    """
    if path is None and "library" in _LIBRARY:
        return _LIBRARY["library"]
    path = Path(path) if path is not None else build_library()
    try:
        library = ctypes.CDLL(str(path))
        run, sizeof = library.neurofmu_loop_run, library.neurofmu_loop_sizeof
    except (OSError, AttributeError) as error:
        raise FastLoopError(f"{path} is not the co-simulation loop: {error}") from None
    sizeof.argtypes, sizeof.restype = [ctypes.c_int], ctypes.c_size_t
    for which, structure in enumerate(_STRUCTURES):
        if sizeof(which) != ctypes.sizeof(structure):
            raise FastLoopError(f"{path}: {structure.__name__} does not match its ctypes layout")
    run.argtypes = [
        ctypes.POINTER(Loop),
        ctypes.c_longlong,
        ctypes.c_longlong,
        ctypes.POINTER(LoopResult),
    ]
    run.restype = ctypes.c_int
    _LIBRARY["library"] = library
    return library


def _address(function: Any) -> int | None:
    """The address of a ctypes foreign function (None for a missing one)."""
    return ctypes.cast(function, ctypes.c_void_p).value if function is not None else None


@dataclass
class SourcePlan:
    """One source of the C loop: where its values go and the FMU computing them.

    ``slave`` is the initialised reference-trajectory FMU (None for a constant), ``vr`` the
    value references of the source's outputs in it, ``values`` the source's values at t0.
    """

    slave: Any
    vr: list[int]
    offset: int
    values: Sequence[float]


class FastLoop:
    """A run's plan as the C loop's structures (they keep every buffer they point to alive).

    Parameters
    ----------
    components : sequence
        Per FMU in stepping order, a tuple ``(slave, route)`` of the master's
        :class:`~cosim.master._Slave` and its :class:`~cosim.master._Route`.
    sources : sequence of SourcePlan
        The sources, in the master's signal order.
    signals : ctypes double array
        The master's signal vector (the C loop reads and writes it in place).
    inverse_bounds : numpy.ndarray
        1/bound per signal (0 when unbounded).
    records : numpy.ndarray
        The recording buffer, ``(capacity, 1 + n_signals)``, C-contiguous float64.
    stop : ctypes int array
        The master's stop flag (set by Ctrl-C, SIGTERM or :meth:`Master.stop`).
    """

    def __init__(
        self,
        components: Sequence[tuple[Any, Any]],
        sources: Sequence[SourcePlan],
        signals: Any,
        inverse_bounds: np.ndarray,
        records: np.ndarray,
        stop: Any,
        *,
        t0: float,
        h: float,
        every: int,
        jacobi: bool,
    ) -> None:
        self._run = load_library().neurofmu_loop_run
        self._keep: list[Any] = [inverse_bounds, records]
        self.names = [slave.name for slave, _route in components]
        # a failing source FMU is named as its instance, which its log messages carry
        self.names += [plan.slave.name if plan.slave else "" for plan in sources]
        entries = [self._component(slave, route) for slave, route in components]
        self.components = (LoopComponent * max(len(entries), 1))(*entries)
        staged = [self._source(plan) for plan in sources]
        self.sources = (LoopSource * max(len(staged), 1))(*staged)
        for array in (inverse_bounds, records):  # the C loop indexes them as flat arrays
            if array.dtype != np.float64 or not array.flags.c_contiguous:
                raise ValueError("the bounds and the recording buffer must be C-ordered float64")
        changing = [
            i for plan in sources for i in range(plan.offset, plan.offset + len(plan.values))
        ]
        for _slave, route in components:
            changing += range(route.out_offset, route.out_offset + route.n_step)
        step_signals = (ctypes.c_size_t * max(len(changing), 1))(*changing)
        self._keep.append(step_signals)
        self.loop = Loop(
            n_components=len(entries),
            components=self.components,
            n_sources=len(staged),
            sources=self.sources,
            signals=ctypes.cast(signals, _P_DOUBLE),
            inverse_bounds=inverse_bounds.ctypes.data_as(_P_DOUBLE),
            n_signals=len(inverse_bounds),
            n_step_signals=len(changing),
            step_signals=step_signals,
            t0=t0,
            h=h,
            every=every,
            records=records.ctypes.data_as(_P_DOUBLE),
            capacity=len(records),
            jacobi=int(jacobi),
            stop=ctypes.cast(stop, _P_INT),
        )
        self.result = LoopResult()

    def _component(self, slave: Any, route: Any) -> LoopComponent:
        dll = slave.fmu.dll
        for kind, *_rest in route.other:  # never call a getter the FMU does not export
            getter = "fmi2GetBoolean" if kind == "Boolean" else "fmi2GetInteger"
            if getattr(dll, getter, None) is None:
                raise FastLoopError(f"{slave.name} records {kind} outputs but has no {getter}")
        in_index = (ctypes.c_size_t * max(len(route.in_index), 1))(*route.in_index.tolist())
        groups = [
            LoopGroup(
                boolean=int(kind == "Boolean"),
                n=len(buffer),
                vr=ctypes.cast(vr, _P_VR),
                buffer=ctypes.cast(buffer, _P_INT),
                offset=slot.start,
            )
            for kind, vr, buffer, _view, slot in route.other
        ]
        group_array = (LoopGroup * max(len(groups), 1))(*groups)
        self._keep += [in_index, group_array, route]
        return LoopComponent(
            component=slave.fmu.component,
            set_real=_address(dll.fmi2SetReal),
            do_step=_address(dll.fmi2DoStep),
            get_real=_address(dll.fmi2GetReal),
            # called only for outputs of their type (checked above)
            get_integer=_address(getattr(dll, "fmi2GetInteger", None)),
            get_boolean=_address(getattr(dll, "fmi2GetBoolean", None)),
            n_in=len(route.in_names),
            in_vr=ctypes.cast(route.in_vr, _P_VR),
            in_index=in_index,
            in_buffer=ctypes.cast(route.in_buf, _P_DOUBLE),
            n_step=route.n_step,
            n_recorded=len(route.out_names) - route.n_step,
            out_vr=ctypes.cast(route.out_vr, _P_VR),
            out_offset=route.out_offset,
            n_groups=len(groups),
            groups=group_array,
        )

    def _source(self, plan: SourcePlan) -> LoopSource:
        stage = (ctypes.c_double * max(len(plan.values), 1))(*plan.values)
        vr = (ctypes.c_uint * max(len(plan.vr), 1))(*plan.vr)
        self._keep += [stage, vr]
        slave = plan.slave
        return LoopSource(
            component=slave.fmu.component if slave else None,
            do_step=_address(slave.fmu.dll.fmi2DoStep) if slave else None,
            get_real=_address(slave.fmu.dll.fmi2GetReal) if slave else None,
            n=len(plan.values),
            vr=vr,
            stage=stage,
            offset=plan.offset,
        )

    def run(self, k_begin: int, k_end: int, row: int) -> LoopResult:
        """Run the steps ``k_begin`` … ``k_end − 1`` with ``row`` rows in the buffer."""
        self.result.row = row
        self._run(ctypes.byref(self.loop), k_begin, k_end, ctypes.byref(self.result))
        return self.result
