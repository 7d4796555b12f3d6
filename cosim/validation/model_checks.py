"""Checks of the model description and the binary: fmpy's validation plus rules of our own.

Compliance (FMI 2.0): the schema and fmpy's rules, the binary and its exports, start values of
inputs and parameters, a ``ModelStructure`` that refers to existing variables and lists every
output, consistent capability flags (whether they are consistent with what the FMU *does* is
proved by the behaviour checks).

Policy (house rules, warnings unless ``--policy strict``): every Real has a unit or is documented
as dimensionless (the word "dimensionless" in its description) or documents a unit that depends
on the configuration ("unit: ..." in its description: FMI units are static, but a generic
controller's state may be an angle or a rate depending on a parameter); a complete and
consistent default experiment exists.
"""

from __future__ import annotations

import ctypes
import re
import xml.etree.ElementTree as ET
from pathlib import Path

from fmpy import platform, sharedLibraryExtension

from .checks import CheckContext, Outcome, register
from .harness import CheckFailure

FMI2_COMMON = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
]
FMI2_COSIMULATION = [
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
]
_DIMENSIONLESS = re.compile(r"\bdimensionless\b", re.IGNORECASE)
_DOCUMENTED_UNIT = re.compile(r"\bunits?:\s*\S", re.IGNORECASE)


def _listing(names: list[str], limit: int = 8) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


@register(
    "fmpy-validation",
    "model",
    "fmpy's validation of the FMU and its modelDescription.xml",
    clause="FMI 2.0 §2.2 (the model description's schema and rules, as fmpy checks them)",
)
def fmpy_validation(ctx: CheckContext) -> Outcome:
    """Schema, unique names, causality/variability, units defined, model structure complete."""
    from fmpy.validation import validate_fmu

    ctx.tracker.mark("fmpy.validation.validate_fmu")
    problems = validate_fmu(str(ctx.fmu))
    if problems:
        problems = [p.strip() for p in problems]
        raise CheckFailure(f"{len(problems)} problem(s): " + "; ".join(problems), problems=problems)
    return Outcome.ok("no problems (schema, names, causality/variability, units, structure)")


@register(
    "co-simulation-binary",
    "model",
    "FMI 2.0 co-simulation with a binary for this platform",
    clause="FMI 2.0 §2.3 (binaries/<platform>/<modelIdentifier>), §2.1 and §4.2 (the functions "
    "of the co-simulation API; fmi2GetVersion returns fmi2Version)",
)
def co_simulation_binary(ctx: CheckContext) -> Outcome:
    """FMI 2.0, a ``<CoSimulation>`` element, the shared library, every required function."""
    md = ctx.md
    if md.fmiVersion != "2.0":
        raise CheckFailure(f"fmiVersion is {md.fmiVersion!r}, this validator checks FMI 2.0")
    if md.coSimulation is None:
        raise CheckFailure("no <CoSimulation> element: not a co-simulation FMU")
    identifier = md.coSimulation.modelIdentifier
    library = Path(ctx.unzip_dir, "binaries", platform, identifier + sharedLibraryExtension)
    if not library.is_file():
        raise CheckFailure(f"no binary for {platform}: {library.relative_to(ctx.unzip_dir)}")
    ctx.tracker.mark("loading the shared library")
    dll = ctypes.CDLL(str(library))
    missing = [name for name in FMI2_COMMON + FMI2_COSIMULATION if not hasattr(dll, name)]
    if missing:
        raise CheckFailure(f"library does not export {_listing(missing)}")
    for name, expected in (("fmi2GetVersion", b"2.0"), ("fmi2GetTypesPlatform", b"default")):
        function = getattr(dll, name)
        function.restype = ctypes.c_char_p
        ctx.tracker.mark(name)
        value = function()
        if value != expected:
            raise CheckFailure(f"{name}() returned {value!r}, expected {expected!r}")
    n = len(FMI2_COMMON) + len(FMI2_COSIMULATION)
    return Outcome.ok(f"{platform} library exports all {n} FMI 2.0 co-simulation functions")


@register(
    "start-values",
    "model",
    "every input and parameter has a start value",
    clause="FMI 2.0 §2.2.7 (start is required for causality = input and for initial = exact, "
    "the only initial of a parameter)",
)
def start_values(ctx: CheckContext) -> Outcome:
    """Inputs and parameters without ``start`` leave the importer guessing."""
    needing = [v for v in ctx.md.modelVariables if v.causality in ("input", "parameter")]
    missing = [v.name for v in needing if v.start is None]
    if missing:
        raise CheckFailure(
            f"{len(missing)} without a start value: {_listing(missing)}", missing=missing
        )
    return Outcome.ok(f"all {len(needing)} inputs and parameters have a start value")


@register(
    "units", "model", "every Real has a unit or is documented as dimensionless", kind="policy"
)
def units(ctx: CheckContext) -> Outcome:
    """A unit on the variable or its declared type; else "dimensionless" or "unit: ..." in its
    description (a unit that depends on the configuration, documented for the reader)."""
    reals = [v for v in ctx.md.modelVariables if v.type in ("Real", "Float64", "Float32")]
    missing = []
    dimensionless = documented = 0
    for v in reals:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        if unit:
            continue
        if v.description and _DIMENSIONLESS.search(v.description):
            dimensionless += 1
            continue
        if v.description and _DOCUMENTED_UNIT.search(v.description):
            documented += 1
            continue
        missing.append(v.name)
    if missing:
        raise CheckFailure(
            f"{len(missing)} of {len(reals)} Reals have neither a unit nor a description "
            f"saying 'dimensionless' or 'unit: ...': {_listing(missing)}",
            missing=missing,
        )
    return Outcome.ok(
        f"all {len(reals)} Reals have a unit ({dimensionless} documented dimensionless, "
        f"{documented} with a configuration-dependent unit in the description)"
    )


@register("default-experiment", "model", "a consistent DefaultExperiment exists", kind="policy")
def default_experiment(ctx: CheckContext) -> Outcome:
    """``startTime < stopTime``; ``0 < stepSize <= stopTime - startTime``; ``tolerance > 0``."""
    de = ctx.md.defaultExperiment
    if de is None:
        raise CheckFailure("no <DefaultExperiment> element")
    if de.stopTime is None:
        raise CheckFailure("<DefaultExperiment> has no stopTime")
    start = float(de.startTime) if de.startTime is not None else 0.0
    stop = float(de.stopTime)
    if not start < stop:
        raise CheckFailure(f"startTime={start} is not before stopTime={stop}")
    text = f"startTime={start:g}, stopTime={stop:g}"
    if de.stepSize is not None:
        step = float(de.stepSize)
        if not 0.0 < step <= stop - start:
            raise CheckFailure(f"stepSize={step} is not in (0, stopTime - startTime]")
        text += f", stepSize={step:g}"
    if de.tolerance is not None:
        if not float(de.tolerance) > 0.0:
            raise CheckFailure(f"tolerance={de.tolerance} is not positive")
        text += f", tolerance={float(de.tolerance):g}"
    return Outcome.ok(text)


@register(
    "capability-flags",
    "model",
    "the capability flags are consistent with each other",
    clause="FMI 2.0 §4.3.1 (canSerializeFMUstate = true requires canGetAndSetFMUstate = true)",
)
def capability_flags(ctx: CheckContext) -> Outcome:
    """``canSerializeFMUstate`` needs ``canGetAndSetFMUstate``; lists what is verified where."""
    cs = ctx.md.coSimulation
    if cs is None:
        raise CheckFailure("no <CoSimulation> element")
    flags = {
        name: bool(getattr(cs, name))
        for name in (
            "canGetAndSetFMUstate",
            "canSerializeFMUstate",
            "canHandleVariableCommunicationStepSize",
            "canBeInstantiatedOnlyOncePerProcess",
            "canInterpolateInputs",
            "needsExecutionTool",
            "providesDirectionalDerivative",
        )
    }
    if flags["canSerializeFMUstate"] and not flags["canGetAndSetFMUstate"]:
        raise CheckFailure("canSerializeFMUstate=true requires canGetAndSetFMUstate=true")
    if int(cs.maxOutputDerivativeOrder or 0) < 0:
        raise CheckFailure("maxOutputDerivativeOrder is negative")
    claimed = [name for name, value in flags.items() if value]
    if not flags["canBeInstantiatedOnlyOncePerProcess"]:
        claimed.insert(0, "several instances per process")
    verified = {
        "several instances per process": "two-instances",
        "canGetAndSetFMUstate": "state-get-set",
        "canSerializeFMUstate": "state-serialize",
        "canHandleVariableCommunicationStepSize": "variable-step",
    }
    notes = [f"{name} (checked by {verified[name]})" for name in claimed if name in verified]
    notes += [name for name in claimed if name not in verified]
    return Outcome.ok(
        "claims " + (", ".join(notes) if notes else "no optional capability"), **flags
    )


def _structure_problems(root: ET.Element) -> list[str]:
    """What is wrong with ``<ModelStructure>`` (indices are 1-based into ``ModelVariables``)."""
    variables = root.findall("ModelVariables/ScalarVariable")
    count = len(variables)
    problems = []
    for section in ("Outputs", "Derivatives", "InitialUnknowns"):
        for unknown in root.findall(f"ModelStructure/{section}/Unknown"):
            index = unknown.get("index", "")
            if not index.isdigit() or not 1 <= int(index) <= count:
                problems.append(
                    f"{section}: Unknown index={index!r} names no variable (there are {count})"
                )
            for entry in (unknown.get("dependencies") or "").split():
                if not entry.isdigit() or not 1 <= int(entry) <= count:
                    problems.append(
                        f"{section}: Unknown index={index!r} depends on {entry!r}, "
                        f"which names no variable"
                    )
    outputs = {str(k) for k, v in enumerate(variables, 1) if v.get("causality") == "output"}
    listed = [u.get("index", "") for u in root.findall("ModelStructure/Outputs/Unknown")]
    missing = sorted(outputs - set(listed), key=int)
    if missing:
        names = [variables[int(k) - 1].get("name", "?") for k in missing]
        problems.append(f"Outputs omits the output(s) {_listing(names)}")
    extra = [k for k in listed if k.isdigit() and k not in outputs and 1 <= int(k) <= count]
    if extra:
        names = [variables[int(k) - 1].get("name", "?") for k in extra]
        problems.append(f"Outputs lists variable(s) that are not outputs: {_listing(names)}")
    if len(listed) != len(set(listed)):
        problems.append("Outputs lists a variable twice")
    return problems


@register(
    "model-structure",
    "model",
    "the ModelStructure refers to existing variables and lists every output",
    clause="FMI 2.0 §2.2.8 (ModelStructure: Outputs has exactly one Unknown per output; index "
    "and dependencies are 1-based indices into ModelVariables)",
    in_process=True,
)
def model_structure(ctx: CheckContext) -> Outcome:
    """Read ``<ModelStructure>`` from the XML itself (fmpy's reader fails on a bad index)."""
    try:
        root = ET.parse(Path(ctx.unzip_dir, "modelDescription.xml")).getroot()
    except ET.ParseError as error:
        raise CheckFailure(f"modelDescription.xml is not well-formed XML: {error}") from error
    problems = _structure_problems(root)
    if problems:
        raise CheckFailure(f"{len(problems)} problem(s): " + "; ".join(problems), problems=problems)
    outputs = len(root.findall("ModelStructure/Outputs/Unknown"))
    return Outcome.ok(f"{outputs} outputs listed; every index and dependency names a variable")
