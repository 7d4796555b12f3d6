"""Checks of the model description and the binary: fmpy's validation plus our own rules.

Our rules (issue 8): every input and parameter has a start value; every Real has a unit or is
documented as dimensionless (the word "dimensionless" in its description) or documents a unit that
depends on the configuration ("unit: ..." in its description: FMI units are static, but a generic
controller's state may be an angle or a rate depending on a parameter); a default experiment
exists and is consistent; the capability flags are consistent with each other (whether they are
consistent with what the FMU *does* is proved by the behaviour checks).
"""

from __future__ import annotations

import ctypes
import re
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


@register("fmpy-validation", "model", "fmpy's validation of the FMU and its modelDescription.xml")
def fmpy_validation(ctx: CheckContext) -> Outcome:
    """Schema, unique names, causality/variability, units defined, model structure complete."""
    from fmpy.validation import validate_fmu

    ctx.tracker.mark("fmpy.validation.validate_fmu")
    problems = validate_fmu(str(ctx.fmu))
    if problems:
        problems = [p.strip() for p in problems]
        raise CheckFailure(f"{len(problems)} problem(s): " + "; ".join(problems), problems=problems)
    return Outcome.ok("no problems (schema, names, causality/variability, units, structure)")


@register("co-simulation-binary", "model", "FMI 2.0 co-simulation with a binary for this platform")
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


@register("start-values", "model", "every input and parameter has a start value")
def start_values(ctx: CheckContext) -> Outcome:
    """Inputs and parameters without ``start`` leave the importer guessing."""
    needing = [v for v in ctx.md.modelVariables if v.causality in ("input", "parameter")]
    missing = [v.name for v in needing if v.start is None]
    if missing:
        raise CheckFailure(
            f"{len(missing)} without a start value: {_listing(missing)}", missing=missing
        )
    return Outcome.ok(f"all {len(needing)} inputs and parameters have a start value")


@register("units", "model", "every Real has a unit or is documented as dimensionless")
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


@register("default-experiment", "model", "a consistent DefaultExperiment exists")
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


@register("capability-flags", "model", "the capability flags are consistent with each other")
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
