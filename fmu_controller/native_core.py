"""ctypes binding of the native controller core (``fmu_controller/csrc/neurofmu_core.h``).

The C core is the per-sample computation of :func:`fmu_controller.controller.controller_step`
for any n (control (39)–(40) with its compensator, identifier (2)/(84), (15)–(17)); the NumPy
modules stay the readable reference and the tests hold the two equal. This module

- compiles the core into a shared library (:func:`compile_core`, cached by
  :func:`default_library`), with daqp's C sources for the constrained compensator (77) when they
  can be obtained (:func:`daqp_sources`: ``pip download`` of daqp's source distribution into a
  cache folder, never into the repository);
- fills the core's design struct from a :class:`~fmu_controller.controller_config.ControllerConfig`
  (:func:`design_arrays`): every parameter and the design-time quantities the per-sample code
  needs (η/λmin(Q0), k P3⁻¹, the LQ gain K, the weight of Ψ);
- wraps an instance (:class:`NativeCore`) with preallocated ctypes arrays (or the caller's), so
  one step costs one foreign call on top of writing the inputs and reading the outputs.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import subprocess
import sys
import tarfile
import warnings
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path

import numpy as np

from fmu_controller.control_law import InverseMethod
from fmu_controller.controller import FLAT_OUTPUTS
from fmu_controller.controller_config import Compensator, ControllerConfig

__all__ = [
    "CORE_SOURCES",
    "CSRC",
    "STATUS_NAMES",
    "NativeCore",
    "NativeCoreError",
    "Sizes",
    "check_contract",
    "compile_core",
    "daqp_sources",
    "default_library",
    "design_arrays",
    "flat_state",
    "load_library",
    "robust_inverse",
    "state_dict",
]

CSRC = Path(__file__).resolve().parent / "csrc"
#: The core's C sources (the header is ``neurofmu_core.h``).
CORE_SOURCES = (
    "neurofmu_core.c",
    "neurofmu_identifier.c",
    "neurofmu_control.c",
    "neurofmu_qp.c",
    "neurofmu_contract.c",
)
STATUS_NAMES = {
    0: "ok",
    1: "bad argument",
    2: "bad design",
    3: "bad input",
    4: "diverged",
    5: "history capacity exceeded",
    6: "bad state",
    7: "out of memory",
    8: "unsupported",
    9: "not ready",
}
#: The core's status codes (NEUROFMU_OK, NEUROFMU_E_*), checked against the library at load.
_STATUS_CODES = {"OK": 0, "E_ARGUMENT": 1, "E_DESIGN": 2, "E_INPUT": 3, "E_DIVERGED": 4}
_STATUS_CODES |= {"E_HISTORY": 5, "E_STATE": 6, "E_MEMORY": 7, "E_UNSUPPORTED": 8, "E_NOT_READY": 9}
_HISTORY_STATUS = _STATUS_CODES["E_HISTORY"]
_INVERSE_METHODS = {InverseMethod.CUTOFF: 0, InverseMethod.DAMPED: 1, InverseMethod.PSEUDO: 2}


def state_dict(flat: Sequence[float], n: int) -> dict[str, object]:
    """The core's flat state (``neurofmu_core.h``: x̂, W1, W2, u_prev, time, L, the L history
    times, the L history samples) as :meth:`ControllerState.to_dict
    <fmu_controller.controller.ControllerState.to_dict>` writes it.

    Raises
    ------
    ValueError
        When ``flat`` is too short for ``n`` or its history length L does not fit.
    """
    s, nn = [float(v) for v in flat], n * n
    t0 = 2 * n + 2 * nn + 2
    if len(s) < t0:
        raise ValueError(f"a core state of n = {n} has at least {t0} values, got {len(s)}")
    length = s[t0 - 1]
    if not (length == int(length) and length >= 0 and len(s) == t0 + int(length) * (n + 1)):
        raise ValueError("the history length of the core state does not fit its size")
    length = int(length)
    history_x = s[t0 + length :]
    return {
        "identifier": {
            "x_hat": s[0:n],
            "w1": [s[n + i * n : n + (i + 1) * n] for i in range(n)],
            "w2": [s[n + nn + i * n : n + nn + (i + 1) * n] for i in range(n)],
        },
        "u_prev": s[n + 2 * nn : 2 * n + 2 * nn],
        "time": s[2 * n + 2 * nn],
        "history_t": s[t0 : t0 + length],
        "history_x": [history_x[i * n : (i + 1) * n] for i in range(length)],
    }


def flat_state(data: dict) -> list[float]:
    """The core's flat state of a :meth:`ControllerState.to_dict
    <fmu_controller.controller.ControllerState.to_dict>` (the inverse of :func:`state_dict`)."""
    ident = data["identifier"]
    return [
        *ident["x_hat"],
        *(v for row in ident["w1"] for v in row),
        *(v for row in ident["w2"] for v in row),
        *data["u_prev"],
        data["time"],
        len(data["history_t"]),
        *data["history_t"],
        *(v for row in data["history_x"] for v in row),
    ]


class NativeCoreError(RuntimeError):
    """A call of the native core failed; ``status`` is its code, the message the core's."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


# --------------------------------------------------------------------------------------------
# building the library
# --------------------------------------------------------------------------------------------


def daqp_sources(cache: Path | None = None) -> Path | None:
    """daqp's ``csrc`` folder from its source distribution, downloaded once into ``cache``.

    The version is the installed ``daqp`` package's (the one the NumPy reference solves (77)
    with). Returns None (with a warning) when the download fails: the core is then built without
    the QP and rejects ``n_constraints > 0``.
    """
    from fmukit.compiler import cache_folder

    try:
        version = metadata.version("daqp")
    except metadata.PackageNotFoundError:
        return None
    folder = (cache or cache_folder() / "daqp") / version
    csrc = folder / f"daqp-{version}" / "csrc"
    if (csrc / "include" / "api.h").is_file():
        return csrc
    folder.mkdir(parents=True, exist_ok=True)
    command = [
        sys.executable, "-m", "pip", "download", "--no-binary", ":all:", "--no-deps",
        "--disable-pip-version-check", "-q", "-d", str(folder), f"daqp=={version}",
    ]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    archives = sorted(folder.glob(f"daqp-{version}.tar.gz"))
    if done.returncode != 0 or not archives:
        warnings.warn(
            f"could not obtain daqp {version}'s C sources ({done.stderr.strip()[-200:]}); the "
            "native core is built without the QP of (77) and rejects n_constraints > 0",
            RuntimeWarning,
            stacklevel=2,
        )
        return None
    with tarfile.open(archives[0]) as archive:
        members = [m for m in archive.getmembers() if m.name.startswith(f"daqp-{version}/")]
        archive.extractall(folder, members=members, filter="data")
    return csrc if (csrc / "include" / "api.h").is_file() else None


def compile_core(
    output: Path,
    *,
    daqp: Path | None = None,
    sanitize: bool = False,
    extra: Sequence[str] = (),
    shared: bool = True,
) -> Path:
    """Compile the core (and daqp's sources, when given) into the shared library ``output``
    (or, with ``shared=False``, an executable whose ``main`` is among the ``extra`` sources).

    Raises
    ------
    NativeCoreError
        Without a compiler, or when compilation fails (the compiler's message included).
    """
    from fmukit.compiler import CFLAGS, SANITIZE_FLAGS, CompilerError, run_compiler

    flags = [*CFLAGS, *(SANITIZE_FLAGS if sanitize else ())]
    sources = [str(CSRC / name) for name in CORE_SOURCES]
    if daqp is not None:
        flags += ["-DNEUROFMU_WITH_DAQP", f"-I{daqp / 'include'}"]
        sources += [str(p) for p in sorted((daqp / "src").glob("*.c"))]
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_name(f".{output.name}.{os.getpid()}.tmp")
    link = ["-shared"] if shared else []
    try:
        run_compiler([*flags, *link, "-o", str(tmp), *sources, *extra, "-lm"], "the native core")
    except CompilerError as exc:
        raise NativeCoreError(7, str(exc)) from exc
    tmp.replace(output)
    return output


def _source_digest(daqp: Path | None, sanitize: bool) -> str:
    from fmukit.compiler import CFLAGS

    digest = hashlib.sha256(repr((CFLAGS, sanitize, str(daqp))).encode())
    for name in (*CORE_SOURCES, "neurofmu_core.h", "neurofmu_core_internal.h"):
        digest.update((CSRC / name).read_bytes())
    return digest.hexdigest()[:16]


def default_library(*, sanitize: bool = False) -> Path:
    """The core compiled once per source version into the cache folder (``$NEUROFMU_CACHE``,
    default ``~/.cache/neurofmu``), with the QP when daqp's sources are available."""
    from fmukit.compiler import cache_folder

    daqp = daqp_sources()
    name = f"libneurofmu_core-{_source_digest(daqp, sanitize)}.so"
    path = cache_folder() / "native-core" / name
    if not path.is_file():
        compile_core(path, daqp=daqp, sanitize=sanitize)
    return path


# --------------------------------------------------------------------------------------------
# the C API
# --------------------------------------------------------------------------------------------

_P = ctypes.POINTER(ctypes.c_double)


class Sizes(ctypes.Structure):
    """``neurofmu_sizes``: n, m and the history capacity, fixed at creation."""

    _fields_ = (
        ("n", ctypes.c_size_t),
        ("n_constraints", ctypes.c_size_t),
        ("history_capacity", ctypes.c_size_t),
    )


_INT_FIELDS = (
    "mode",
    "compensator",
    "level",
    "inverse_method",
    "series_parallel",
    "learning",
    "identifier_uses_dx",
    "qp_on_input",
    "substeps",
)
_SCALAR_FIELDS = (
    "r",
    "dead_zone_threshold",
    "boundary_layer",
    "difference_interval",
    "inverse_threshold",
)
_ARRAY_FIELDS = (
    "a_matrix",
    "act_a",
    "act_b",
    "act_c",
    "k1p",
    "k2p",
    "w1_0",
    "w2_0",
    "kp",
    "kd",
    "lambda_outer",
    "sliding_gain",
    "local_optimal_gain",
    "local_optimal_weight",
    "r4",
    "a0",
    "b0",
    "input_bound",
    "torque_limit",
)


class _Design(ctypes.Structure):
    _fields_ = (
        *((name, ctypes.c_int) for name in _INT_FIELDS),
        *((name, ctypes.c_double) for name in _SCALAR_FIELDS),
        *((name, _P) for name in _ARRAY_FIELDS),
    )


class _Layout(ctypes.Structure):
    # the FMU's outputs (their order), then the extras
    _fields_ = tuple(
        (name, ctypes.c_size_t)
        for name in (
            *FLAT_OUTPUTS,
            "position_error",
            "qp_exitflag",
            "delta_star",
            "status_flags",
            "count",
            "fmu_count",
        )
    )


class _ContractEntry(ctypes.Structure):
    _fields_ = (("name", ctypes.c_char_p), ("value", ctypes.c_size_t))


#: The ctypes mirrors of the core's structs, by C type name (checked at load).
MIRRORED_STRUCTS: dict[str, type[ctypes.Structure]] = {
    "neurofmu_sizes": Sizes,
    "neurofmu_design": _Design,
    "neurofmu_output_layout": _Layout,
}


def _mirrored_constants() -> dict[str, int]:
    """Every enumeration value this module and the configuration assume of the core."""
    constants = {f"NEUROFMU_COMP_{c.name}": int(c) for c in Compensator}
    constants |= {f"NEUROFMU_INVERSE_{m.name}": v for m, v in _INVERSE_METHODS.items()}
    constants |= {f"NEUROFMU_{name}": code for name, code in _STATUS_CODES.items()}
    return constants


def check_contract(
    lib: ctypes.CDLL,
    structs: dict[str, type[ctypes.Structure]] | None = None,
    constants: dict[str, int] | None = None,
) -> None:
    """Compare the ctypes mirrors (``structs``, default :data:`MIRRORED_STRUCTS`) and the
    enumeration values (``constants``) with the library's own contract table.

    Raises
    ------
    NativeCoreError
        On the first difference: a size, a field offset, a field only one side has, or a
        constant, named with both values.
    """
    entries = ctypes.POINTER(_ContractEntry)()
    lib.neurofmu_core_contract.restype = ctypes.c_size_t
    lib.neurofmu_core_contract.argtypes = [ctypes.POINTER(ctypes.POINTER(_ContractEntry))]
    count = lib.neurofmu_core_contract(ctypes.byref(entries))
    table = {entries[i].name.decode(): entries[i].value for i in range(count)}
    expected: dict[str, int] = {}
    for c_name, mirror in (structs if structs is not None else MIRRORED_STRUCTS).items():
        expected[f"sizeof {c_name}"] = ctypes.sizeof(mirror)
        for field, _ in mirror._fields_:
            expected[f"{c_name}.{field}"] = getattr(mirror, field).offset
        extra = [name for name in table if name.startswith(f"{c_name}.") and name not in expected]
        if extra:
            raise NativeCoreError(2, f"contract mismatch: the core has {extra[0]}, the binding not")
    expected |= constants if constants is not None else _mirrored_constants()
    for name, value in expected.items():
        if name not in table:
            raise NativeCoreError(2, f"contract mismatch: the binding has {name}, the core not")
        if table[name] != value:
            raise NativeCoreError(
                2, f"contract mismatch: {name} is {table[name]} in the core, {value} in the binding"
            )


_LIBRARIES: dict[str, ctypes.CDLL] = {}
#: neurofmu_core_step_bound called by address with the handle as a plain int: the cheapest
#: foreign call ctypes makes (one argument; the arrays and the step size are bound).
_STEP_BOUND_BY_ADDRESS = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p)


def load_library(path: Path | str | None = None) -> ctypes.CDLL:
    """Load the core's library (``path``, default :func:`default_library`) with prototypes."""
    key = str(Path(path).resolve()) if path is not None else str(default_library())
    if key in _LIBRARIES:
        return _LIBRARIES[key]
    lib = ctypes.CDLL(key)
    if not hasattr(lib, "neurofmu_core_create"):
        raise NativeCoreError(8, f"{key} does not contain the native core")
    vp, sz, i = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int
    prototypes = {
        "neurofmu_core_create": (vp, [ctypes.POINTER(Sizes), vp, vp, ctypes.POINTER(i)]),
        "neurofmu_core_destroy": (None, [vp]),
        "neurofmu_core_message": (ctypes.c_char_p, [vp]),
        "neurofmu_core_has_qp": (i, []),
        "neurofmu_core_configure": (i, [vp, ctypes.POINTER(_Design)]),
        "neurofmu_core_reset": (i, [vp, _P]),
        "neurofmu_core_step": (i, [vp, _P, ctypes.c_double, _P]),
        "neurofmu_core_bind": (i, [vp, _P, _P, _P]),
        "neurofmu_core_step_bound": (i, [vp]),
        "neurofmu_core_outputs": (i, [vp, _P, _P]),
        "neurofmu_core_output_layout": (_Layout, [sz]),
        "neurofmu_core_state_capacity": (sz, [vp]),
        "neurofmu_core_state_count": (sz, [vp]),
        "neurofmu_core_get_state": (i, [vp, _P, sz, ctypes.POINTER(sz)]),
        "neurofmu_core_set_state": (i, [vp, _P, sz]),
        "neurofmu_robust_inverse": (ctypes.c_double, [sz, _P, ctypes.c_double, i, _P, _P]),
    }
    for name, (restype, argtypes) in prototypes.items():
        function = getattr(lib, name)
        function.restype = restype
        function.argtypes = argtypes
    check_contract(lib)
    _LIBRARIES[key] = lib
    return lib


def robust_inverse(
    matrix: np.ndarray, threshold: float, method: InverseMethod, library: ctypes.CDLL | None = None
) -> tuple[np.ndarray, float]:
    """The native core's robust inverse of a square matrix and its condition number (the same
    definitions as :func:`fmu_controller.control_law.robust_inverse`)."""
    lib = library if library is not None else load_library()
    m = np.ascontiguousarray(matrix, dtype=float)
    n = m.shape[0]
    inverse = np.zeros((n, n))
    work = np.zeros(3 * n * n + 2 * n)
    condition = lib.neurofmu_robust_inverse(
        n,
        m.ctypes.data_as(_P),
        float(threshold),
        _INVERSE_METHODS[InverseMethod(method)],
        inverse.ctypes.data_as(_P),
        work.ctypes.data_as(_P),
    )
    return inverse, float(condition)


def design_arrays(config: ControllerConfig) -> tuple[dict[str, int], dict[str, float], dict]:
    """The core's design fields for ``config``: ``(ints, scalars, arrays)``.

    Arrays are C-contiguous float64 NumPy arrays (row-major matrices); every design-time
    quantity comes from the configuration's own solvers: ``dead_zone_threshold`` = η/λmin(Q0)
    (17), ``sliding_gain`` = k P3⁻¹ with P3 of (59) (or k I, (90)), ``local_optimal_gain`` = K
    of (78) (R4⁻¹P4 from (70)/(76), or k I), ``local_optimal_weight`` = P of Ψ (72).
    """
    idc = config.identifier
    p = idc.activation
    ints = {
        "mode": int(config.mode),
        "compensator": int(config.compensator),
        "level": int(config.level),
        "inverse_method": _INVERSE_METHODS[config.inverse_method],
        "series_parallel": int(idc.series_parallel),
        "learning": int(idc.learning),
        "identifier_uses_dx": int(config.identifier_uses_dx),
        "qp_on_input": int(config.qp_on_input),
        "substeps": int(idc.substeps),
    }
    scalars = {
        "r": float(idc.r),
        "dead_zone_threshold": float(idc.dead_zone_threshold),
        "boundary_layer": float(config.boundary_layer),
        "difference_interval": float(config.difference_interval),
        "inverse_threshold": float(config.inverse_threshold),
    }
    values = {
        "a_matrix": idc.a_matrix,
        "act_a": p.a,
        "act_b": p.b,
        "act_c": p.c,
        "k1p": idc.k1p,
        "k2p": idc.k2p,
        "w1_0": idc.w1_0,
        "w2_0": idc.w2_0,
        "kp": config.kp,
        "kd": config.kd,
        "lambda_outer": config.lambda_outer,
        "sliding_gain": config.sliding_gain_matrix,
        "local_optimal_gain": config.local_optimal_gain,
        "local_optimal_weight": config.local_optimal_weight,
        "r4": config.r4,
        "a0": config.a0,
        "b0": config.b0,
        "input_bound": idc.input_bound,
        "torque_limit": config.torque_limit,
    }
    arrays = {k: np.ascontiguousarray(v, dtype=float) for k, v in values.items()}
    return ints, scalars, arrays


def history_capacity_for(config: ControllerConfig, dt: float | None = None) -> int:
    """Samples the (46) history needs: 1 for τ = 0 (or no compensator B), else τ/dt + 3."""
    if config.compensator is not Compensator.APPROXIMATE or config.difference_interval == 0.0:
        return 1
    if dt is None or not dt > 0.0:
        return 64
    return max(4, math.ceil(config.difference_interval / dt) + 3)


def _double_array(array: ctypes.Array | None, count: int, name: str) -> ctypes.Array:
    """``array`` if it is a ctypes array of ``count`` doubles, a new one if None."""
    if array is None:
        return (ctypes.c_double * count)()
    if getattr(array, "_type_", None) is not ctypes.c_double or len(array) != count:
        raise NativeCoreError(1, f"{name} must be a ctypes array of {count} doubles")
    return array


class NativeCore:
    """One instance of the native core for a configuration.

    Parameters
    ----------
    config : ControllerConfig
    library : ctypes.CDLL, optional
        From :func:`load_library` (default: the cached build).
    history_capacity : int
        Samples kept for (46) (grown automatically by :meth:`step` when a step needs more).
    inputs, outputs : ctypes arrays of doubles, optional
        Arrays the core reads its inputs from and writes its outputs to (7n and
        ``layout.count`` doubles), for a caller that keeps its variables in them (the pythonfmu
        facade: nothing is copied per step); default: arrays of this instance's own.

    Attributes
    ----------
    inputs : ctypes array of 7n doubles
        The measurement in :data:`fmu_controller.controller.FLAT_INPUTS` order; write into it
        and call :meth:`step_inputs` (or pass a sequence to :meth:`step`).
    outputs : ctypes array
        The outputs of the last step (layout :attr:`layout`; the first ``layout.fmu_count`` are
        the FMU's outputs in :data:`fmu_controller.controller.FLAT_OUTPUTS` order).
    dt : ctypes array of one double
        The step size of the next bound step; with :attr:`inputs` and :attr:`outputs` it is
        bound to the instance (``neurofmu_core_bind``).
    handle : int
        The instance (``neurofmu_core *``); replaced when the history capacity grows.
    step_bound_call : ctypes function
        ``step_bound_call(handle)`` is one step from the bound arrays (the facade's ``doStep``:
        a one-argument foreign call costs ctypes about half of a four-argument one).
    """

    def __init__(
        self,
        config: ControllerConfig,
        library: ctypes.CDLL | None = None,
        history_capacity: int = 1,
        *,
        inputs: ctypes.Array | None = None,
        outputs: ctypes.Array | None = None,
    ) -> None:
        self.lib = library if library is not None else load_library()
        self.config = config
        self.n = config.n
        self.layout = self.lib.neurofmu_core_output_layout(self.n)
        self.handle = None
        self.inputs = _double_array(inputs, 7 * self.n, "inputs")
        self.outputs = _double_array(outputs, self.layout.count, "outputs")
        self.dt = (ctypes.c_double * 1)()  # the step size neurofmu_core_step_bound reads
        self._create(max(1, int(history_capacity)))

    # -- life cycle ------------------------------------------------------------------------

    def _create(self, capacity: int) -> None:
        sizes = Sizes(self.n, self.config.n_constraints, capacity)
        status = ctypes.c_int(0)
        handle = self.lib.neurofmu_core_create(ctypes.byref(sizes), None, None, status)
        if not handle:
            raise NativeCoreError(status.value, "neurofmu_core_create failed")
        ints, scalars, arrays = design_arrays(self.config)
        design = _Design(
            **ints,
            **scalars,
            **{k: v.ctypes.data_as(_P) for k, v in arrays.items()},
        )
        code = self.lib.neurofmu_core_configure(handle, ctypes.byref(design))
        if code != 0:
            message = self.lib.neurofmu_core_message(handle).decode()
            self.lib.neurofmu_core_destroy(handle)
            raise NativeCoreError(code, message)
        self._keep = arrays  # (the core copied them; kept for clarity of lifetime)
        self.capacity = capacity
        self._state_buffer = (ctypes.c_double * self.lib.neurofmu_core_state_capacity(handle))()
        self.handle = handle
        self._check(self.lib.neurofmu_core_bind(handle, self.inputs, self.dt, self.outputs))
        address = ctypes.cast(self.lib.neurofmu_core_step_bound, ctypes.c_void_p).value
        self.step_bound_call = _STEP_BOUND_BY_ADDRESS(address)

    def close(self) -> None:
        """Free the instance (also done when the object is collected)."""
        if self.handle:
            self.lib.neurofmu_core_destroy(self.handle)
            self.handle = None

    def __del__(self) -> None:
        self.close()

    def _check(self, code: int) -> None:
        if code != 0:
            raise NativeCoreError(code, self.lib.neurofmu_core_message(self.handle).decode())

    # -- state -----------------------------------------------------------------------------

    def reset(self, x0: Sequence[float]) -> None:
        """x̂ = x0, W1 = W1⁰, W2 = W2⁰, no history, time 0."""
        values = (ctypes.c_double * self.n)(*np.asarray(x0, dtype=float).tolist())
        self._check(self.lib.neurofmu_core_reset(self.handle, values))

    def get_state(self) -> list[float]:
        """The flat state (header ``neurofmu_core.h``): x̂, W1, W2, u_prev, time, L, history."""
        count = ctypes.c_size_t(0)
        buffer = self._state_buffer
        self._check(self.lib.neurofmu_core_get_state(self.handle, buffer, len(buffer), count))
        return buffer[: count.value]

    def set_state(self, values: Sequence[float]) -> None:
        """Restore a flat state (grows the history capacity when it holds more samples)."""
        values = [float(v) for v in values]
        n = self.n
        fixed = 2 * n + 2 * n * n + 2
        if len(values) >= fixed and values[fixed - 1] > self.capacity:
            length = values[fixed - 1]
            if length == int(length) and length <= 1 << 24:
                self._grow(int(length))
        array = (ctypes.c_double * len(values))(*values)
        self._check(self.lib.neurofmu_core_set_state(self.handle, array, len(values)))

    def _grow(self, needed: int) -> None:
        state = self.get_state()
        old = self.handle
        self.handle = None
        try:
            self._create(max(needed, 2 * self.capacity))
        except BaseException:
            self.handle = old
            raise
        self.lib.neurofmu_core_destroy(old)
        array = (ctypes.c_double * len(state))(*state)
        self._check(self.lib.neurofmu_core_set_state(self.handle, array, len(state)))

    def state_dict(self) -> dict[str, object]:
        """The state as :meth:`fmu_controller.controller.ControllerState.to_dict` writes it."""
        return state_dict(self.get_state(), self.n)

    def load_state_dict(self, data: dict) -> None:
        """Restore a state written by :meth:`state_dict` (or ``ControllerState.to_dict``)."""
        self.set_state(flat_state(data))

    # -- samples ---------------------------------------------------------------------------

    def step_inputs(self, dt: float) -> int:
        """One sample from :attr:`inputs`; outputs in :attr:`outputs`. Returns the status code
        (0 = ok; on an error the state is unchanged and :meth:`message` says why)."""
        self.dt[0] = dt
        return self.recover(self.step_bound_call(self.handle), dt)

    def recover(self, code: int, dt: float) -> int:
        """The status of a step from :attr:`inputs` that returned ``code``: after a full
        history of (46) (which changed nothing), the step again with twice the capacity."""
        if code == _HISTORY_STATUS:
            self._grow(2 * self.capacity)  # rebinds the arrays to the new instance
            self.dt[0] = dt
            code = self.step_bound_call(self.handle)
        return code

    def step(self, inputs: Sequence[float], dt: float) -> list[float]:
        """One sample; returns all outputs (raises :class:`NativeCoreError` on failure)."""
        self.inputs[:] = inputs
        self._check(self.step_inputs(dt))
        return self.outputs[:]

    def initial_outputs(self, inputs: Sequence[float]) -> list[float]:
        """Outputs at the current state without advancing (after initialisation)."""
        self.inputs[:] = inputs
        self._check(self.lib.neurofmu_core_outputs(self.handle, self.inputs, self.outputs))
        return self.outputs[:]

    def message(self) -> str:
        """The core's last message."""
        return self.lib.neurofmu_core_message(self.handle).decode()

    @property
    def has_qp(self) -> bool:
        """Whether the library includes daqp (constraints (77) with m > 0)."""
        return bool(self.lib.neurofmu_core_has_qp())
