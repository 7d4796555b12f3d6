"""pythonfmu slave of ``NeuroController.fmu``: a thin FMI facade over the controller core.

The class :class:`NeuroController` only maps FMI variables onto the core of
:mod:`fmu_controller` (identifier (2)/(84) with the learning law (15)–(17), control law
(39)–(40), compensators (43), (47), (61), (77)–(78), PD (87)); it contains no control maths.

FMI timing (co-simulation): ``doStep(t, h)`` reads the inputs set for time ``t``, computes the
control ``u(t)`` (held over ``[t, t + h]``) and advances the identifier to ``t + h`` with that
``u`` (:func:`controller_step` of the core). The outputs after ``doStep`` are ``u(t)``, ``u1``,
``u2``, ``tracking_error`` at ``t`` and ``x_hat``, ``w1``, ``w2``, ``identification_error`` at
``t + h``. After ``exitInitializationMode`` all outputs are valid: they are computed from the
parameters and the inputs set during initialization.

Error handling: no exception ever escapes a callback
(pythonfmu would turn it into ``fmi2Fatal`` and later crash the host). Errors are logged through
the FMI logger with status ``fmi2Error`` and a message naming the offending variable; ``do_step``
then returns ``False`` and leaves the state unchanged. pythonfmu 0.7.0 alone reports that as
``fmi2Discard`` (and cannot fail other calls at all); the FMU's linux64 binary, the status shim
``neurofmu_status_shim.c``, turns every call that logged an ``fmi2Error`` message into an
``fmi2Error`` status.

The bundled copy of this module is named ``neurofmu_controller_slave_<hash>`` and imports the
core from ``neurofmu_core_<hash>``; :mod:`fmu_controller.build` rewrites ``_CORE_PACKAGE``.
"""

from __future__ import annotations

import ctypes
import importlib
import json
import math
import sys
from pathlib import Path
from typing import Any, ClassVar
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, ScalarVariable

from fmukit.state import Phase, StateFormatError, decode_state, encode_state
from fmukit.text import xml_double

_CORE_PACKAGE = "fmu_controller"
_errors = importlib.import_module(f"{_CORE_PACKAGE}.errors")
_identifier = importlib.import_module(f"{_CORE_PACKAGE}.identifier")
_controller = importlib.import_module(f"{_CORE_PACKAGE}.controller")
_native_core = importlib.import_module(f"{_CORE_PACKAGE}.native_core")
_variables = importlib.import_module(f"{_CORE_PACKAGE}.variables")
ParameterError = _variables.ParameterError

BUILD_INFO_FILE = "neurofmu_controller_build.json"
MAX_STATE_BYTES = 64 * 1024 * 1024  # far above any real snapshot (history of (46) included)

# Log categories (FMI 2.0 LogCategories); the host selects them with fmi2SetDebugLogging.
LOG_ERROR = "logStatusError"
LOG_WARNING = "logStatusWarning"
LOG_EVENTS = "logEvents"

# ------------------------------------------------------------------------------------------
# Variables (the table is fmu_controller.variables; this is pythonfmu's side of it)
# ------------------------------------------------------------------------------------------


#: Logged once at initialization when the paper preset runs its printed configuration.
PRINTED_CONFIGURATION_WARNING = _variables.PRINTED_CONFIGURATION_WARNING


def printed_position_level(config: Any, paper: Any) -> bool:
    """Is ``config`` the paper's printed position-level neurocontrol (A, W1⁰, W2⁰ of ``paper``)?"""
    ident, printed = config.identifier, paper.identifier
    return bool(
        config.level == _controller.ControlLevel.POSITION
        and config.mode == _controller.Mode.CONTROL
        and config.compensator != _controller.Compensator.PD
        and np.array_equal(ident.a_matrix, printed.a_matrix)
        and np.array_equal(ident.w1_0, printed.w1_0)
        and np.array_equal(ident.w2_0, printed.w2_0)
    )


class _RealVariable(Real):
    """pythonfmu ``Real`` with a ``unit`` attribute and exact start values."""

    def __init__(self, name: str, unit: str | None = None, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self) -> Element:
        """The ``ScalarVariable`` element with its ``Real`` child (unit, exact start)."""
        parent = ScalarVariable.to_xml(self)
        attrib = {}
        if self.unit is not None:
            attrib["unit"] = self.unit
        if self.start is not None:
            attrib["start"] = xml_double(self.start)
        SubElement(parent, "Real", attrib)
        return parent


# ------------------------------------------------------------------------------------------
# The slave
# ------------------------------------------------------------------------------------------


class NeuroController(Fmi2Slave):
    """Robust adaptive neurocontroller of Rodríguez & Yu (2012) as an FMI 2.0 co-simulation slave.

    Variables, defaults and timing are documented in ``docs/fmu.md``. State handling: the FMU
    state (``fmi2GetFMUstate``/``fmi2SetFMUstate``, serialisation) covers every variable value
    plus the whole core ``ControllerState`` (x̂, W1, W2, compensator memory); it is serialised
    as JSON, never pickled.
    """

    author = "neurofmu"
    description = (
        "Robust adaptive control via neural linearization and compensation "
        "(Rodriguez & Yu 2012): dynamic neural identifier (2)/(84), learning law (15)-(17), "
        "control law (39)-(40), compensators (43), (47), (61), (77)-(78), PD (87)"
    )
    log_categories: ClassVar[dict[str, str]] = {
        LOG_ERROR: "Errors: invalid inputs, parameters, designs or FMU states.",
        LOG_WARNING: "Warnings: questionable but accepted configurations.",
        LOG_EVENTS: "Events (one-off, never per step): initialization summary, state restores.",
        "logAll": "All messages.",
        "logStatusFatal": "Fatal: the FMU cannot start (e.g. no Python interpreter).",
    }

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._values: list[Any] = []  # values of the parameters and constants (None: in _io)
        self._io_array: Any = None  # the C doubles the inputs and outputs live in
        self._io: Any = memoryview(b"").cast("d")  # ... as a memoryview of doubles
        self._io_end = 0  # value references below it live in _io (inputs, then outputs)
        self._io_booleans: tuple[int, ...] = ()  # ... of them the Booleans (stored 0.0/1.0)
        self._core_buffers: tuple[Any, Any] = (None, None)  # the core's views of _io
        self._library: Any = None  # the native core's library (None: the NumPy core steps)
        self._kind: list[str] = []
        self._settable: list[str] = []  # "input" | "parameter" | ""
        self._slices: dict[str, tuple[int, int, tuple[int, ...]]] = {}
        self._phase = "instantiated"
        self._error: str | None = None
        self._config: Any = None
        self._config_key: tuple | None = None
        self._state: Any = None  # the NumPy core's ControllerState (when there is no native core)
        self._core: Any = None  # the native core (fmu_controller/csrc) doStep calls
        self._core_has_state = False  # the native core holds the controller state
        self._time = 0.0
        self._coarse_above = math.inf  # a step above it logs COARSE_STEP_WARNING (once)
        self._state_identity = ""  # who may restore our saved states (the build's, both FMUs)
        self._n = 0
        self._m = 0
        self._groups: list[Any] = []
        self._real_refs: frozenset[int] = frozenset()  # value references of all Reals
        self._input_refs: frozenset[int] = frozenset()  # ... of the (Real) inputs
        self._io_real_refs: frozenset[int] = frozenset()  # ... of the Reals living in _io
        try:
            _forget_duplicate_path(self.resources)
            info = self._read_build_info()
            self._n = int(info["n"])
            self._state_identity = str(info.get("state_identity", ""))
            self._setup_variables(
                info.get("n_constraints"), info.get("preset", "paper"), info.get("compensator")
            )
        except Exception as exc:  # never let an exception reach pythonfmu
            self._error = f"instantiation failed: {type(exc).__name__}: {exc}"
            self._log_error(self._error)

    # -- construction ---------------------------------------------------------------------

    def _read_build_info(self) -> dict:
        candidates = []
        if self.resources:
            candidates.append(Path(self.resources) / BUILD_INFO_FILE)
        candidates.append(Path(__file__).resolve().parent / BUILD_INFO_FILE)
        for path in candidates:
            if path.is_file():
                return json.loads(path.read_text())
        return {"n": 2, "n_constraints": None}

    def _setup_variables(
        self, n_constraints: int | None, preset: str, compensator: str | None = None
    ) -> None:
        """Register every variable of the shared table (:mod:`fmu_controller.variables`)."""
        table = _variables.variable_table(self._n, n_constraints, preset, compensator)
        self._preset = preset
        # the step the preset was designed for; an instance attribute (set with the variables),
        # since pythonfmu's to_xml reads a class attribute first
        self.default_experiment = DefaultExperiment(0.0, 10.0, _variables.DESIGN_STEP[preset])
        self._base = table.config
        self._m = table.n_constraints
        self._groups = list(table.groups)
        for group in self._groups:
            refs = table.group_range(group.name)
            self._slices[group.name] = (refs.start, refs.stop, group.shape)
        self._input_span = (self._slices["x"][0], self._slices["q_ref"][1])
        self._output_span = (self._slices["u"][0], self._slices["w2"][1])
        self._setup_io()
        for variable in table.variables:
            self._register(variable)
        self._real_refs = frozenset(vr for vr, kind in enumerate(self._kind) if kind == "real")
        self._input_refs = frozenset(range(*self._input_span))
        self._io_real_refs = self._real_refs.intersection(range(self._io_end))
        self._io_booleans = tuple(vr for vr in range(self._io_end) if self._kind[vr] == "boolean")
        # position of w2phi_condition (may be inf) in the flat outputs; dead_zone_active is
        # a bool just before it and is finite by construction
        self._condition_index = self._slices["w2phi_condition"][0] - self._output_span[0]

    def _setup_io(self) -> None:
        """The C array the inputs and outputs live in (value references 0 … end of outputs).

        The native core reads its inputs from it and writes its outputs into it (the extras
        after the FMU's outputs included): ``doStep`` copies nothing, the getters and setters
        read and write it directly.
        """
        (in_start, in_stop), (out_start, out_stop) = self._input_span, self._output_span
        if in_start != 0 or in_stop != out_start:
            raise RuntimeError("the inputs and outputs must be the first value references")
        self._library = _native_library(self.resources)
        count = out_stop - out_start
        if self._library is not None:
            layout = self._library.neurofmu_core_output_layout(self._n)
            if layout.fmu_count != count:
                raise RuntimeError(f"the native core has {layout.fmu_count} outputs, not {count}")
            count = layout.count
        self._io_array = (ctypes.c_double * (out_start + count))()
        self._io = memoryview(self._io_array).cast("B").cast("d")
        self._io_end = out_stop
        self._core_buffers = (
            (ctypes.c_double * (in_stop - in_start)).from_buffer(self._io_array, 8 * in_start),
            (ctypes.c_double * count).from_buffer(self._io_array, 8 * out_start),
        )

    def _register(self, variable: Any) -> None:
        group, name, vr = variable.group, variable.name, variable.value_reference
        self._kind.append(group.kind)
        self._settable.append(group.causality if group.causality in ("input", "parameter") else "")
        store: Any = self._values  # where the value lives: the list or the C array
        if vr < self._io_end:
            self._io[vr] = variable.start
            store = self._io
        self._values.append(None if store is self._io else variable.start)
        as_bool = group.kind == "boolean" and store is self._io  # stored as 0.0/1.0
        common: dict[str, Any] = {
            "description": group.description,
            # closures over the value store, not over self: no reference cycle, so the instance
            # is freed as soon as pythonfmu drops it (fmi2FreeInstance), without waiting for gc
            "getter": (
                (lambda vr=vr, store=store: store[vr] != 0.0)
                if as_bool
                else (lambda vr=vr, store=store: store[vr])
            ),
            "setter": lambda v, vr=vr, store=store: store.__setitem__(vr, v),
        }
        if group.causality == "input":
            common.update(causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)
        elif group.causality == "output":
            variability = (
                Fmi2Variability.discrete if group.kind == "boolean" else Fmi2Variability.continuous
            )
            common.update(
                causality=Fmi2Causality.output,
                variability=variability,
                initial=Fmi2Initial.calculated,  # listed in InitialUnknowns (to_xml)
            )
        elif group.causality == "parameter":
            common.update(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        else:  # structural constant
            common.update(
                causality=Fmi2Causality.local,
                variability=Fmi2Variability.constant,
                initial=Fmi2Initial.exact,
            )
            common.pop("setter")
        if group.kind == "real":
            variable = _RealVariable(name, unit=group.unit, **common)
        elif group.kind == "integer":
            variable = Integer(name, **common)
        else:
            variable = Boolean(name, **common)
        self.register_variable(variable, nested=False)

    # -- model description ----------------------------------------------------------------

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """pythonfmu's model description plus the ``UnitDefinitions`` the variables use and
        the dependencies of the outputs (``Outputs`` and ``InitialUnknowns``)."""
        root = super().to_xml(model_options or {})
        structure = _variables.model_structure(self._groups)
        for unknown in root.iterfind("ModelStructure/Outputs/Unknown"):
            unknown.set("dependencies", "")
        initial = SubElement(root.find("ModelStructure"), "InitialUnknowns")
        for index, knowns in structure.items():
            SubElement(
                initial, "Unknown", index=str(index), dependencies=" ".join(map(str, knowns))
            )
        units = SubElement(root, "UnitDefinitions")
        for name, exponents in _variables.UNITS.items():
            unit = SubElement(units, "Unit", {"name": name})
            SubElement(unit, "BaseUnit", exponents)
        # FMI 2.0 element order: CoSimulation, UnitDefinitions, ..., LogCategories
        root.remove(units)
        index = [child.tag for child in root].index("CoSimulation") + 1
        root.insert(index, units)
        return root

    # -- logging --------------------------------------------------------------------------

    # pythonfmu hands the text to the FMI logger as its printf format: a '%' (e.g. inside a
    # hostile FMU state echoed in a message) would make a C host read arguments that are not
    # there. It is replaced by the look-alike U+FF05.

    def _log_error(self, message: str) -> None:
        self.log(message.replace("%", "\uff05"), status=Fmi2Status.error, category=LOG_ERROR)

    def _log_warning(self, message: str) -> None:
        self.log(message.replace("%", "\uff05"), status=Fmi2Status.warning, category=LOG_WARNING)

    def _log_event(self, message: str) -> None:
        self.log(message.replace("%", "\uff05"), status=Fmi2Status.ok, category=LOG_EVENTS)

    # -- value access (never raises) ------------------------------------------------------

    def _get(self, vrs: list[int], kind: str, default: Any) -> list:
        try:
            kinds = self._kind
            size = len(kinds)
            out = []
            for vr in vrs:
                if 0 <= vr < size and kinds[vr] == kind:
                    out.append(self._value(vr))
                else:
                    self._log_error(f"get: value reference {vr} is not a {kind} variable")
                    out.append(default)
            return out
        except Exception as exc:
            self._log_error(f"get: {type(exc).__name__}: {exc}")
            return [default] * len(vrs)

    def _set(self, vrs: list[int], values: list, kind: str) -> None:
        try:
            kinds, settable = self._kind, self._settable
            size = len(kinds)
            parameters_open = self._phase in ("instantiated", "initialization")
            for vr, value in zip(vrs, values, strict=False):
                if not (0 <= vr < size) or kinds[vr] != kind:
                    self._log_error(f"set: value reference {vr} is not a {kind} variable")
                elif settable[vr] == "input" or (settable[vr] == "parameter" and parameters_open):
                    self._store(vr, value)
                elif settable[vr] == "parameter":
                    self._log_error(
                        f"set: parameter {self.vars[vr].name} is fixed; it can only be set "
                        "before exitInitializationMode (value ignored)"
                    )
                else:
                    self._log_error(
                        f"set: {self.vars[vr].name} is not an input or parameter (value ignored)"
                    )
        except Exception as exc:
            self._log_error(f"set: {type(exc).__name__}: {exc}")

    def _value(self, vr: int) -> Any:
        """The value of the (valid) value reference ``vr``."""
        if vr < self._io_end:
            value = self._io[vr]
            return value != 0.0 if self._kind[vr] == "boolean" else value
        return self._values[vr]

    def _store(self, vr: int, value: Any) -> None:
        """Set the (valid) value reference ``vr``."""
        if vr < self._io_end:
            self._io[vr] = value
        else:
            self._values[vr] = value

    def _all_values(self) -> list:
        """Every variable's value in value-reference order (Booleans as bool)."""
        values = list(self._values)
        end = self._io_end
        values[:end] = self._io[:end].tolist()
        for vr in self._io_booleans:
            values[vr] = values[vr] != 0.0
        return values

    def _load_values(self, values: list) -> None:
        """Set every variable's value (the inverse of :meth:`_all_values`)."""
        io, end = self._io, self._io_end
        for vr in range(end):
            io[vr] = values[vr]
        self._values[:] = [None] * end + list(values[end:])

    def get_real(self, vrs: list[int]) -> list[float]:
        if self._io_real_refs.issuperset(vrs):  # bulk path: inputs and outputs (the C array)
            io = self._io
            return [io[vr] for vr in vrs]
        return self._get(vrs, "real", math.nan)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get(vrs, "integer", 0)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get(vrs, "boolean", False)

    def get_string(self, vrs: list[int]) -> list[str]:
        self._log_error("get: the FMU has no String variables")
        return [""] * len(vrs)

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        if len(vrs) == len(values) and self._input_refs.issuperset(vrs):  # bulk path: inputs
            try:  # straight into the array the native core reads
                io = self._io
                for vr, value in zip(vrs, values, strict=True):
                    io[vr] = value
            except Exception as exc:
                self._log_error(f"set: {type(exc).__name__}: {exc}")
            return
        self._set(vrs, values, "real")

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set(vrs, values, "integer")

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set(vrs, values, "boolean")

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._log_error("set: the FMU has no String variables")

    # -- group helpers --------------------------------------------------------------------

    def _group(self, name: str) -> Any:
        start, stop, shape = self._slices[name]
        return _group_value_shape(shape, self._values[start:stop])

    def _parameter_values(self) -> dict[str, Any]:
        return {g.name: self._group(g.name) for g in self._groups if g.causality == "parameter"}

    def _parameter_key(self) -> tuple:
        key = []
        for g in self._groups:
            if g.causality == "parameter":
                start, stop, _ = self._slices[g.name]
                key.extend(self._values[start:stop])
        return tuple(key)

    def _read_inputs(self) -> list[float] | None:
        """The current inputs in ``_INPUTS`` order, or None (logged) if one is not finite."""
        start, stop = self._input_span
        values = self._io[start:stop].tolist()
        if not all(map(math.isfinite, values)):
            bad = [start + i for i, v in enumerate(values) if not math.isfinite(v)]
            shown = ", ".join(f"{self.vars[vr].name} = {self._io[vr]}" for vr in bad)
            self._log_error(
                f"input {self.vars[bad[0]].name} is not finite ({shown}); step rejected"
            )
            return None
        return values

    def _read_measurement(self) -> Any:
        """The core ``Measurement`` of the current inputs, or None (logged) if not finite."""
        values = self._read_inputs()
        if values is None:
            return None
        rows = np.array(values).reshape(len(_INPUTS), self._n)
        return _controller.Measurement(*rows)  # field order of _INPUTS

    # -- FMI callbacks --------------------------------------------------------------------

    def setup_experiment(
        self, start_time: float, stop_time: float | None = None, tolerance: float | None = None
    ) -> None:
        try:
            self._time = float(start_time)
        except Exception as exc:
            self._log_error(f"setupExperiment: {exc}")

    def enter_initialization_mode(self) -> None:
        if self._phase == "instantiated":
            self._phase = "initialization"

    def exit_initialization_mode(self) -> None:
        """Validate the parameters, build the core configuration and the initial outputs.

        An invalid parameter or an infeasible design is logged (status ``fmi2Error``, naming the
        parameter and the rule; the status shim makes the call return ``fmi2Error``) and the
        instance is put into a failed state in which every ``doStep`` fails with the same
        message. Never raises (pythonfmu would turn an exception into ``fmi2Fatal``).
        """
        try:
            if self._error is not None:
                self._log_error(self._error)
                return
            self._phase = "step"
            if not self._configure():
                return
            measurement = self._read_measurement()
            if measurement is None:
                self._error = "exitInitializationMode: inputs are not finite"
                return
            state = _initial_state(self._config, measurement)
            # the initial outputs from the NumPy reference (once; they are the model
            # description's start values exactly), the steps from the native core
            output = _controller.initial_output(self._config, state, measurement)
            self._publish(_controller.flat_outputs(output))
            if self._core is not None:
                self._core.reset(measurement.x)
                self._state = None
                self._core_has_state = True
            else:
                self._state = state
            if self._preset == "paper" and printed_position_level(self._config, self._base):
                self._log_warning(PRINTED_CONFIGURATION_WARNING)
            design = float(self._group("design_step_size"))
            self._coarse_above = design * (1.0 + 1e-9) if design > 0.0 else math.inf
            self._log_event(
                f"initialized: n = {self._n}, compensator = {self._config.compensator.name}, "
                f"mode = {_enum_name(self._config.mode)}, level = {self._config.level.name}, "
                f"dead-zone threshold ‖Δ‖² ≤ {self._config.identifier.dead_zone_threshold:.6g}"
            )
        except Exception as exc:
            self._error = f"exitInitializationMode failed: {type(exc).__name__}: {exc}"
            self._log_error(self._error)

    def _configure(self) -> bool:
        """(Re)build the core configuration from the parameters; log and flag on failure."""
        key = self._parameter_key()
        if key == self._config_key and self._config is not None:
            return True
        values = self._parameter_values()
        # the rules of PARAMETER_RULES first, in their order and words, as the C FMU checks them
        self._error = _broken_rule(values)
        if self._error is None:
            try:
                config, messages = _variables.configuration(self._base, values)
            except ParameterError as exc:
                self._error = f"invalid {exc}"
            except _errors.InfeasibleDesignError as exc:
                self._error = f"infeasible design: {exc}"
            except _errors.ConfigurationError as exc:
                self._error = f"invalid configuration: {exc}"
            else:
                for message in messages:
                    self._log_warning(f"configuration: {message}")
                self._core = self._native_core(config)
                self._config = config
                self._config_key = key
                return True
        self._log_error(self._error)
        return False

    def _native_core(self, config: Any) -> Any:
        """The native core for ``config`` in the FMU's own library, or None (NumPy core).

        The library is the FMU's binary (the status shim compiled with the core's C sources);
        an FMU built without a compiler, or constraints (77) in a library built without daqp,
        fall back to the NumPy core (logged once).
        """
        library = self._library
        if library is None:
            self._log_event("native core not in this FMU's library: the NumPy core steps")
            return None
        try:
            inputs, outputs = self._core_buffers
            return _native_core.NativeCore(
                config,
                library,
                _native_core.history_capacity_for(config),
                inputs=inputs,
                outputs=outputs,
            )
        except _native_core.NativeCoreError as exc:
            self._log_event(f"native core unavailable ({exc}): the NumPy core steps")
            return None

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Compute u(t) from the inputs at ``current_time`` and advance to ``t + h``."""
        try:
            if self._error is not None:
                self._log_error(f"doStep rejected: {self._error}")
                return False
            if self._phase != "step":
                self._log_error(f"doStep rejected: called in phase {self._phase!r}")
                return False
            if not (step_size > 0.0 and math.isfinite(step_size)):
                self._log_error(f"doStep rejected: communication step size {step_size} <= 0")
                return False
            if step_size > self._coarse_above:
                self._warn_coarse_step(step_size)
            core = self._core
            if core is not None:  # one foreign call: inputs, outputs, step size are bound arrays
                core.dt[0] = step_size
                code = core.step_bound_call(core.handle)
                if code != 0 and core.recover(code, step_size) != 0:
                    # the core checked the inputs and outputs and changed nothing
                    self._log_error(f"doStep at t = {current_time}: {core.message()}")
                    return False
                self._time = current_time + step_size
                return True
            measurement = self._read_measurement()
            if measurement is None:
                return False
            with np.errstate(all="ignore"):  # overflow shows up as a non-finite output
                state, output = _controller.controller_step(
                    self._config, self._state, measurement, step_size
                )
            if not self._publish(_controller.flat_outputs(output)):
                return False
            self._state = state
            self._time = current_time + step_size
            return True
        except Exception as exc:
            self._log_error(f"doStep failed at t = {current_time}: {type(exc).__name__}: {exc}")
            return False

    def _warn_coarse_step(self, step_size: float) -> None:
        """Log :data:`COARSE_STEP_WARNING` once per instance."""
        design = float(self._group("design_step_size"))
        self._log_warning(_variables.COARSE_STEP_WARNING.format(h=step_size, design=design))
        self._coarse_above = math.inf

    def _publish(self, flat: list) -> bool:
        """Write the core's flat outputs (``flat_outputs`` order = value-reference order of the
        outputs) to the FMU outputs; refuse (logged) non-finite values.

        ``w2phi_condition`` may be ``inf`` (a singular W2φ, handled by the robust inverse);
        every other output must be finite.
        """
        condition = self._condition_index
        if (
            not all(map(math.isfinite, flat))
            and not (  # one pass in the usual all-finite case
                all(map(math.isfinite, flat[:condition]))
                and not math.isnan(flat[condition])
                and all(map(math.isfinite, flat[condition + 1 :]))
            )
        ):
            bad = [
                g.name
                for g in self._groups
                if g.causality == "output"
                and _has_nonfinite(g, flat, self._slices, self._output_span[0])
            ]
            self._log_error(f"outputs {', '.join(bad)} would not be finite; step rejected")
            return False
        io, start = self._io, self._output_span[0]
        for i, value in enumerate(flat):
            io[start + i] = value
        return True

    def terminate(self) -> None:
        self._phase = "terminated"

    # -- FMU state ------------------------------------------------------------------------

    def _get_fmu_state(self) -> bytes:
        """Snapshot in the saved-state format of every neurofmu FMU (:mod:`fmukit.state`): the
        phase, the error message, the time, every variable value and the core's flat state, as
        ``NeuroControllerNative.fmu`` writes it (a snapshot of one restores into the other)."""
        try:
            initialized = self._phase in ("step", "terminated") and self._error is None
            model_state = self._flat_controller_state() if initialized else []
            return encode_state(
                self._state_identity,
                _SAVED_PHASE[self._phase] if initialized or self._error is None else Phase.ERROR,
                self._error or "",
                self._time,
                [float(v) for v in self._all_values()],
                model_state,
            )
        except Exception as exc:
            self._log_error(f"getFMUstate failed: {type(exc).__name__}: {exc}")
            return b""  # setFMUstate refuses it ("not a neurofmu FMU state")

    def _flat_controller_state(self) -> list[float]:
        """The core's flat state (``neurofmu_core.h``) of whichever core steps."""
        if self._core is not None and self._core_has_state:
            return list(self._core.get_state())
        return _native_core.flat_state(self._state.to_dict())

    def _decode_fmu_state(self, blob: bytes) -> dict[str, Any]:
        """The snapshot in ``blob`` as the fields :meth:`_set_fmu_state` applies.

        Raises
        ------
        StateFormatError
            For bytes that are not a snapshot of this FMU, or values of the wrong type.
        """
        saved = decode_state(blob, self._state_identity, len(self._kind))
        values = []
        for value, kind in zip(saved.values, self._kind, strict=True):
            if kind == "integer" and not (value == math.floor(value) and abs(value) < 2**31):
                raise StateFormatError("an Integer value is not an integer")
            if kind == "boolean" and value not in (0.0, 1.0):
                raise StateFormatError("a Boolean value is not 0 or 1")
            values.append({"integer": int, "boolean": bool}.get(kind, float)(value))
        failed = saved.phase is Phase.ERROR
        if failed or saved.phase not in (Phase.STEP_COMPLETE, Phase.TERMINATED):
            controller_state = None
        else:
            if not saved.model_state:
                raise StateFormatError("model state missing")
            controller_state = _native_core.state_dict(list(saved.model_state), self._n)
        return {
            "phase": "step" if failed else _RESTORED_PHASE[saved.phase],
            "error": (saved.message or "exitInitializationMode failed") if failed else None,
            "time": saved.time,
            "values": values,
            "controller_state": controller_state,
        }

    def _set_fmu_state(self, blob: bytes) -> None:
        """Restore a snapshot atomically; an invalid one is logged and changes nothing."""
        try:
            try:
                state = self._decode_fmu_state(blob)
            except StateFormatError as exc:
                self._log_error(f"setFMUstate: invalid FMU state ({exc}); state unchanged")
                return
            controller_state = None
            if state["controller_state"] is not None:
                controller_state = _controller.ControllerState.from_dict(
                    state["controller_state"], self._n
                )
            previous = (
                self._all_values(),
                self._config,
                self._config_key,
                self._error,
                self._core,
                self._controller_state_dict(),
            )
            self._load_values(state["values"])
            self._error = state["error"]
            if state["phase"] == "step" and self._error is None and not self._configure():
                self._restore(previous)
                self._log_error("setFMUstate: its parameters are invalid; state unchanged")
                return
            if controller_state is not None and self._core is not None:
                try:  # the values parsed by from_dict, exactly
                    self._core.load_state_dict(controller_state.to_dict())
                except _native_core.NativeCoreError as exc:
                    self._restore(previous)
                    self._log_error(f"setFMUstate: {exc}; state unchanged")
                    return
                controller_state = None
                self._core_has_state = True
            else:
                self._core_has_state = False
            self._phase = state["phase"]
            self._time = float(state["time"])
            self._state = controller_state
            self._log_event(f"FMU state restored (t = {self._time})")
        except Exception as exc:
            self._log_error(
                f"setFMUstate: invalid FMU state ({type(exc).__name__}: {exc}); state unchanged"
            )

    def _controller_state_dict(self) -> dict[str, Any] | None:
        """``ControllerState.to_dict`` of the state of whichever core steps (None before
        initialisation)."""
        if self._core is not None and self._core_has_state:
            return self._core.state_dict()
        return None if self._state is None else self._state.to_dict()

    def _restore(self, previous: tuple) -> None:
        """Undo a partly applied setFMUstate (values, configuration, core and its state)."""
        values, self._config, self._config_key, self._error, self._core, saved = previous
        self._load_values(values)
        if self._core is not None and self._core_has_state and saved is not None:
            self._core.load_state_dict(saved)

    @staticmethod
    def _fmu_state_to_bytes(state: bytes) -> bytes:
        """A snapshot is its own serialisation (never pickle)."""
        return bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> bytes:
        """The bytes, checked when the state is set (hostile input is refused there)."""
        return bytes(data) if len(data) <= MAX_STATE_BYTES else b""


# ------------------------------------------------------------------------------------------
# Helpers (module level so that the class stays a facade)
# ------------------------------------------------------------------------------------------

_INPUTS = _controller.FLAT_INPUTS  # the value-reference order of the inputs
#: The facade's phases in the saved-state format, and back (a failed initialisation is
#: Phase.ERROR with its message).
_SAVED_PHASE = {
    "instantiated": Phase.INSTANTIATED,
    "initialization": Phase.INITIALIZATION,
    "step": Phase.STEP_COMPLETE,
    "terminated": Phase.TERMINATED,
}
_RESTORED_PHASE = {phase: name for name, phase in _SAVED_PHASE.items()}


_RETAINED_NAMESPACES: list[dict] = []


def _native_library(resources: str | None) -> Any:
    """The native core's library: this FMU's own binary (``binaries/linux64/<model>.so``, the
    status shim with the core compiled in), else, outside an FMU, the cached build of
    :func:`fmu_controller.native_core.default_library`; None when neither is available."""
    if resources:
        folder = Path(resources).resolve().parent / "binaries" / "linux64"
        binary = folder / f"{NeuroController.__name__}.so"
        if binary.is_file():
            try:
                return _native_core.load_library(binary)
            except (OSError, _native_core.NativeCoreError):
                return None
        return None
    try:
        return _native_core.load_library()
    except (OSError, _native_core.NativeCoreError):
        return None


def retain_entry_module(namespace: dict) -> None:
    """Keep one reference to the entry module's globals per execution of that module.

    pythonfmu 0.7.0's ``findClass`` executes the entry module's source again on every
    ``fmi2Instantiate`` and then calls ``Py_DECREF`` on the module dictionary it only borrowed;
    without this compensating reference the dictionary is freed after the first instantiation
    and the host crashes. Costs one list slot (8 bytes) per instantiation.
    """
    _RETAINED_NAMESPACES.append(namespace)


def _forget_duplicate_path(resources: str | None) -> None:
    """Keep one ``sys.path`` entry for this FMU's resources.

    pythonfmu inserts the resources folder into ``sys.path`` on every instantiation (and on
    every reset); without this, 1,000 instantiations leave 1,000 entries behind.
    """
    if not resources:
        return
    while sys.path.count(resources) > 1:
        del sys.path[len(sys.path) - 1 - sys.path[::-1].index(resources)]


def _broken_rule(values: dict[str, Any]) -> str | None:
    """The message of the first parameter (in :data:`PARAMETER_RULES` order) breaking its rule."""
    for name, rule in _variables.PARAMETER_RULES.items():
        flat = np.ravel(np.asarray(values[name], dtype=float)).tolist()
        message = _variables.rule_violation(name, rule, flat)
        if message is not None:
            return message
    return None


def _group_value_shape(shape: tuple[int, ...], flat: list) -> Any:
    if not shape:
        return flat[0]
    return np.array(flat, dtype=float).reshape(shape)


def _enum_name(value: Any) -> str:
    return getattr(value, "name", str(value))


def _initial_state(config: Any, measurement: Any) -> Any:
    """The core's initial ``ControllerState``: x̂(0) = x(0), W1 = W1⁰, W2 = W2⁰."""
    return _controller.ControllerState.initial(config, measurement.x)


def _has_nonfinite(group: Any, flat: list, slices: dict, offset: int) -> bool:
    start, stop, _ = slices[group.name]
    if group.name == "w2phi_condition":
        return math.isnan(flat[start - offset])
    return not all(map(math.isfinite, flat[start - offset : stop - offset]))
