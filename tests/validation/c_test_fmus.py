"""Small C co-simulation FMUs for the validator's tests, built from ``c_fmu/vt_lag.c``.

All variants are a first-order lag ``tau·y' = u − y`` (input ``u`` = 1 V, fixed parameter
``tau`` = 0.1 s, output ``y``), integrated exactly per step. Each variant compiles the source
with one ``VT_*`` macro (a behaviour or a defect) or changes the model description:

``sound``
    follows the FMI 2.0 co-simulation state machine; refuses calls out of sequence, steps that are
    not positive and finite, non-finite inputs and a fixed parameter after initialization.
``terminates``
    sound: ends the run at t = 0.305 s with ``fmi2Discard`` and ``fmi2Terminated`` = true (the way
    the Reference-FMUs' Stair ends its run).
``discards``
    sound: a step past t = 0.305 s is completed only up to 0.305 s (``fmi2Discard`` without
    ``fmi2Terminated``); it claims no variable step size, so a master cannot retry the step
    with a smaller one: every check whose runs go past 0.305 s is inconclusive.
``feedthrough``
    sound but without units: ``y = u``, non-finite inputs passed on with ``fmi2OK`` (the way the
    Reference-FMUs' Feedthrough behaves).
``globals``
    ``fmi2Terminate`` keeps ``y`` in a static variable that the next instance starts from.
``guid``
    the binary was built with another GUID: ``fmi2Instantiate`` logs the mismatch, returns NULL.
``no_serialize``
    claims ``canSerializeFMUstate`` but exports none of the three serialisation functions.
``exit_crash``
    the library aborts in its ELF destructor (unload or process exit) once it was instantiated.
``step_before_init``, ``fixed_applied``, ``any_step_size``, ``step_after_terminate``
    accept, with ``fmi2OK``, ``fmi2DoStep`` before initialization, ``fmi2SetReal`` on the fixed
    ``tau`` after initialization (applied), a step size of 0, −h or NaN, ``fmi2DoStep`` after
    ``fmi2Terminate``, respectively.
``crash_before_init``
    ``fmi2DoStep`` before initialization dereferences NULL (SIGSEGV).
``structure_unknown``, ``structure_missing_output``
    the ``<ModelStructure>`` names variable 7 (there are 3), or omits the output.
``start_mismatch``
    starts from ``tau`` = 0.2 while its start value is 0.1.
``exact_output_changes``
    ``y`` is declared ``initial="exact"`` with start 0, but initialization sets it to u/2.
``parameter_ignored``
    accepts ``fmi2SetReal`` of ``tau`` before initialization with ``fmi2OK`` and ignores it.
``fixed_drifts``
    the fixed parameter ``tau`` grows by 0.1 % in every step.
``undeclared_feedthrough``, ``undeclared_initial_dependence``
    ``y = u`` (with units, refusing NaN) but its ``Outputs`` entry, or its ``InitialUnknowns``
    entry, says ``dependencies=""``.
``null_category``, ``undeclared_category``
    logs an information message at instantiation with a NULL category, or with ``logVerbose``,
    which ``<LogCategories>`` does not declare.
``leaks``
    ``fmi2FreeInstance`` forgets a 1 MB buffer that ``fmi2Instantiate`` allocated and filled.
``serialize_overrun``
    ``fmi2SerializeFMUstate`` writes a zero one byte past the size it announced.
``discard_new_size``
    claims ``canHandleVariableCommunicationStepSize`` but answers every step of a new size with
    ``fmi2Discard`` (not terminated).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from fmpy import platform, sharedLibraryExtension

from fmukit import INCLUDE_DIR
from fmukit.archive import write_fmu_zip
from fmukit.compiler import find_compiler

SOURCE = Path(__file__).with_name("c_fmu") / "vt_lag.c"
GUID = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"

MACROS: dict[str, list[str]] = {
    "sound": [],
    "terminates": ["VT_TERMINATES"],
    "discards": ["VT_DISCARDS"],
    "feedthrough": ["VT_FEEDTHROUGH", "VT_PASS_NAN"],
    "globals": ["VT_GLOBALS"],
    "guid": [],
    "no_serialize": ["VT_NO_SERIALIZE"],
    "exit_crash": ["VT_EXIT_CRASH"],
    "step_before_init": ["VT_STEP_BEFORE_INIT"],
    "fixed_applied": ["VT_FIXED_APPLIED"],
    "any_step_size": ["VT_ANY_STEP_SIZE"],
    "step_after_terminate": ["VT_STEP_AFTER_TERMINATE"],
    "crash_before_init": ["VT_CRASH_BEFORE_INIT"],
    "structure_unknown": [],
    "structure_missing_output": [],
    "start_mismatch": ["VT_START_MISMATCH"],
    "exact_output_changes": ["VT_EXACT_OUTPUT_CHANGES"],
    "parameter_ignored": ["VT_PARAMETER_IGNORED"],
    "fixed_drifts": ["VT_FIXED_DRIFTS"],
    "undeclared_feedthrough": ["VT_FEEDTHROUGH"],
    "undeclared_initial_dependence": ["VT_FEEDTHROUGH"],
    "null_category": ["VT_INFO_CATEGORY=NULL"],
    "undeclared_category": ['VT_INFO_CATEGORY="logVerbose"'],
    "leaks": ["VT_LEAKS"],
    "serialize_overrun": ["VT_SERIALIZE_OVERRUN"],
    "discard_new_size": ["VT_DISCARD_NEW_SIZE"],
}
#: The variants with y = u (calculated from u, also during initialization)
FEEDTHROUGH = ("feedthrough", "undeclared_feedthrough", "undeclared_initial_dependence")
#: The variants whose one defect is a mismatch of behaviour and declaration, by the check that
#: must find it (and no other).
FAILED_BY = {
    "start_mismatch": "start-values-read-back",
    "exact_output_changes": "initial-exact-outputs",
    "parameter_ignored": "parameters-take-effect",
    "fixed_drifts": "fixed-values-unchanged",
    "undeclared_feedthrough": "dependencies",
    "undeclared_initial_dependence": "initial-dependencies",
    "null_category": "logger-calls",
    "undeclared_category": "logger-calls",
    "leaks": "memory-freed",
    "serialize_overrun": "state-serialize-bounds",
    "discard_new_size": "variable-step",
}
VARIANTS = tuple(MACROS)


def model_identifier(variant: str) -> str:
    """``VtLag`` for the sound variant, else e.g. ``VtLagStepBeforeInit``."""
    suffix = "" if variant == "sound" else "".join(p.capitalize() for p in variant.split("_"))
    return f"VtLag{suffix}"


def model_description(variant: str) -> str:
    """The ``modelDescription.xml`` of ``variant``."""
    units = variant != "feedthrough"

    def unit(name: str) -> str:
        return f' unit="{name}"' if units else ""

    definitions = (
        "  <UnitDefinitions>\n"
        '    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/></Unit>\n'
        '    <Unit name="s"><BaseUnit s="1"/></Unit>\n'
        "  </UnitDefinitions>\n"
        if units
        else ""
    )
    if variant in FEEDTHROUGH:
        output = f"<Real{unit('V')}/></ScalarVariable>"
        y_attributes = 'initial="calculated"'
        initial = "" if variant == "undeclared_initial_dependence" else "1"
        initial_unknowns = (
            f'    <InitialUnknowns><Unknown index="3" dependencies="{initial}"/>'
            "</InitialUnknowns>\n"
        )
        dependencies = (
            ' dependencies=""' if variant == "undeclared_feedthrough" else ' dependencies="1"'
        )
    else:
        output = f'<Real start="0"{unit("V")}/></ScalarVariable>'
        y_attributes = 'initial="exact"'
        initial_unknowns = ""
        dependencies = ' dependencies=""'
    if variant == "structure_unknown":
        outputs = '    <Outputs><Unknown index="7"/></Outputs>\n'
    elif variant == "structure_missing_output":
        outputs = ""
    else:
        outputs = f'    <Outputs><Unknown index="3"{dependencies}/></Outputs>\n'
    identifier = model_identifier(variant)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="2.0" modelName="{identifier}" guid="{GUID}"\n'
        '  generationTool="neurofmu validator tests" numberOfEventIndicators="0">\n'
        f'  <CoSimulation modelIdentifier="{identifier}" '
        f'canHandleVariableCommunicationStepSize="{str(variant != "discards").lower()}"\n'
        '    canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>\n'
        f"{definitions}"
        "  <LogCategories>\n"
        '    <Category name="logAll" description="information"/>\n'
        '    <Category name="logStatusError" description="calls refused with fmi2Error"/>\n'
        "  </LogCategories>\n"
        '  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>\n'
        "  <ModelVariables>\n"
        '    <ScalarVariable name="u" valueReference="0" causality="input" '
        f'variability="continuous" description="input"><Real start="1"{unit("V")}/>'
        "</ScalarVariable>\n"
        '    <ScalarVariable name="tau" valueReference="1" causality="parameter" '
        'variability="fixed" initial="exact" description="time constant">'
        f'<Real start="0.1" min="1e-6"{unit("s")}/></ScalarVariable>\n'
        '    <ScalarVariable name="y" valueReference="2" causality="output" '
        f'variability="continuous" {y_attributes} description="output">{output}\n'
        "  </ModelVariables>\n"
        "  <ModelStructure>\n"
        f"{outputs}{initial_unknowns}"
        "  </ModelStructure>\n"
        "</fmiModelDescription>\n"
    )


def build(variant: str, folder: Path) -> Path:
    """Compile ``variant`` and pack ``folder/<identifier>.fmu``; return its path."""
    identifier = model_identifier(variant)
    work = folder / f"src_{identifier}"
    library = work / "binaries" / platform / (identifier + sharedLibraryExtension)
    library.parent.mkdir(parents=True, exist_ok=True)
    guid = GUID.replace("f000}", "ffff}") if variant == "guid" else GUID
    compiler = find_compiler()
    assert compiler, "a C compiler is needed to build the test FMUs"
    command = [
        compiler,
        "-std=c99",
        "-O1",
        "-shared",
        "-fPIC",
        "-Wall",
        "-Wextra",
        "-Werror",
        f"-I{INCLUDE_DIR}",
        f'-DVT_GUID="{guid}"',
        *(f"-D{macro}" for macro in MACROS[variant]),
        str(SOURCE),
        "-o",
        str(library),
        "-lm",
    ]
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=120)
    fmu = folder / f"{identifier}.fmu"
    files = {
        "modelDescription.xml": model_description(variant).encode(),
        f"binaries/{platform}/{library.name}": library.read_bytes(),
    }
    write_fmu_zip(fmu, files)
    return fmu
