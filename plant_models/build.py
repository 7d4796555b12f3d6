"""Build the plant FMUs (FMI 2.0 co-simulation) from the C sources in ``csrc/``.

Each plant is a :class:`PlantSpec`: a model file on the FMU kit's plumbing (``fmi2_cosim.c``,
with the plant life cycle of ``plant_model.c``) and a
variable table. ``TwoLinkRobot.fmu`` comes from :data:`plant_models.variables.VARIABLES`; a
serial arm from a URDF (:func:`build_arm_fmu`, table :func:`plant_models.arm_variables.
arm_variables`). Steps: generate the C variable header and ``modelDescription.xml`` from the
table, compile with the system C compiler (``$CC``, else ``cc``) into
``binaries/<platform>/<identifier>.<ext>``, ship the sources in ``sources/`` and zip everything
with fixed timestamps, so the build is deterministic and idempotent (building twice gives
byte-identical FMUs on one machine).
"""

from __future__ import annotations

import hashlib
import tempfile
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

from fmukit import FMI_HEADERS, PLUMBING_SOURCES, common_sources
from fmukit.archive import platform_folder, write_fmu_zip
from fmukit.compiler import CFLAGS, CompilerError, run_compiler
from fmukit.text import c_double, xml_double
from plant_models.arm_variables import arm_variables, baseline_variables
from plant_models.reference_variables import reference_variables
from plant_models.urdf import SerialChain, read_urdf
from plant_models.variables import UNITS, VARIABLES, Variable, base_name

#: The plumbing and the FMI headers every plant FMU ships.
COMMON_SOURCES = ("plant_model.c", "plant_model.h", *PLUMBING_SOURCES, *FMI_HEADERS)
_CSRC = Path(__file__).resolve().parent / "csrc"
#: Units beyond the two-link robot's (SI base-unit exponents).
_EXTRA_UNITS = {
    "kg.m2": {"kg": 1, "m": 2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "1/s": {"s": -1},
}
_RULE_ENUM = {
    "any": "FMU_RULE_ANY",
    "positive": "FMU_RULE_POSITIVE",
    "nonnegative": "FMU_RULE_NONNEGATIVE",
    "finite": "FMU_RULE_FINITE",
    "not_nan": "FMU_RULE_NOT_NAN",
    "nonnegative_or_inf": "FMU_RULE_NONNEGATIVE_OR_INF",
}
_CAUSALITY_ENUM = {"output": "FMU_OUTPUT", "input": "FMU_INPUT", "parameter": "FMU_PARAMETER"}
_TYPE_ENUM = {"Real": "FMU_REAL", "Integer": "FMU_INTEGER"}


class PlantBuildError(RuntimeError):
    """The plant FMU could not be compiled or packed."""


@dataclass(frozen=True)
class PlantSpec:
    """What differs between two plant FMUs: the model file, its table, its description.

    Attributes
    ----------
    identifier : str
        FMI model identifier (file names, the library).
    description : str
        The model description's ``description``.
    variables : tuple of Variable
        The variable table (Reals numbered 0, 1, …; Integers are fixed parameters).
    model_sources : tuple of str
        The model's C files and headers in ``csrc/`` (compiled: the ``.c`` ones).
    prefix : str
        Prefix of the generated C names (``TLR_REALS``, ``SA_REALS``, …).
    generated : dict of str to str
        Generated files shipped beside the sources (the variable header is added).
    header_name : str
        Name of the generated variable header.
    """

    identifier: str
    description: str
    variables: tuple[Variable, ...]
    model_sources: tuple[str, ...]
    prefix: str
    header_name: str
    generated: dict[str, str] = field(default_factory=dict)
    step_size: float = 0.01

    @property
    def source_files(self) -> tuple[str, ...]:
        return (*self.model_sources, *COMMON_SOURCES)


TWO_LINK = PlantSpec(
    identifier="TwoLinkRobot",
    description="Planar two-link robot arm, Rodriguez &amp; Yu (2012) eq. (79), with the "
    "robustness change at t_change; fixed-step RK4",
    variables=VARIABLES,
    model_sources=("twolinkrobot.c", "twolinkrobot.h"),
    prefix="TLR",
    header_name="twolinkrobot_variables.h",
)


def _source_text(name: str) -> str:
    kit = common_sources()
    return kit[name].decode() if name in kit else (_CSRC / name).read_text(encoding="utf-8")


def _c_offset(field: str) -> str:
    if "[" in field:
        member, index = field.rstrip("]").split("[")
        return f"offsetof(ModelData, {member}) + {index} * sizeof(double)"
    return f"offsetof(ModelData, {field})"


def _fmu_guid(spec: PlantSpec) -> str:
    digest = hashlib.sha256()
    for name in spec.source_files:
        digest.update(_source_text(name).encode())
    for name, text in sorted(spec.generated.items()):
        digest.update(name.encode() + text.encode())
    digest.update(repr(spec.variables).encode())
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "neurofmu:" + digest.hexdigest())) + "}"


def variables_header(spec: PlantSpec, guid: str) -> str:
    """C header with the GUID and the variable table (sorted by value reference)."""
    variables = sorted(spec.variables, key=lambda v: v.value_reference)
    reals = [v for v in variables if v.type == "Real"]
    assert [v.value_reference for v in reals] == list(range(len(reals)))
    rows = [
        f'    {{"{v.name}", {v.value_reference}u, {_TYPE_ENUM[v.type]}, '
        f"{_CAUSALITY_ENUM[v.causality]}, {_RULE_ENUM[v.rule]}, {_c_offset(v.field)}, "
        f"{c_double(v.start) if v.start is not None else '0.0'}}},"
        for v in variables
    ]
    p, guard = spec.prefix, spec.header_name.upper().replace(".", "_")
    return "\n".join(
        [
            "/* Generated by plant_models/build.py from the plant's variables: do not edit. */",
            f"#ifndef {guard}",
            f"#define {guard}",
            "#include <math.h>",
            "#include <stddef.h>",
            f'#include "{spec.model_sources[1]}"',
            f'#define {p}_GUID "{guid}"',
            f'#define {p}_MODEL_NAME "{spec.identifier}"',
            f"#define {p}_N_VARIABLES {len(variables)}u",
            f"static const FmuVariable {p}_VARIABLES[{p}_N_VARIABLES] = {{",
            *rows,
            "};",
            "#endif",
            "",
        ]
    )


def _xml_start(v: Variable) -> str:
    if v.start is None:
        return ""
    if v.type == "Integer":
        return f' start="{int(v.start)}"'
    return f' start="{xml_double(v.start)}"'


def model_description(spec: PlantSpec, guid: str) -> str:
    """The FMI 2.0 ``modelDescription.xml`` of a plant FMU."""
    variables = spec.variables
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    units = {**UNITS, **_EXTRA_UNITS}
    used = {v.unit for v in variables}
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<fmiModelDescription",
        '  fmiVersion="2.0"',
        f'  modelName="{spec.identifier}"',
        f'  guid="{guid}"',
        f'  description="{spec.description}"',
        '  generationTool="neurofmu plant_models.build"',
        '  variableNamingConvention="structured"',
        '  numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{spec.identifier}"',
        '    canHandleVariableCommunicationStepSize="true"',
        '    canInterpolateInputs="false"',
        '    canRunAsynchronuously="false"',
        '    canBeInstantiatedOnlyOncePerProcess="false"',
        '    canNotUseMemoryManagementFunctions="false"',
        '    canGetAndSetFMUstate="true"',
        '    canSerializeFMUstate="true"',
        '    providesDirectionalDerivative="false">',
        "    <SourceFiles>",
        *(f'      <File name="{name}"/>' for name in spec.source_files if name.endswith(".c")),
        "    </SourceFiles>",
        "  </CoSimulation>",
        "  <UnitDefinitions>",
    ]
    for name, exponents in units.items():
        if name not in used:
            continue
        attrs = " ".join(f'{k}="{e}"' for k, e in exponents.items())
        lines += [f"    <Unit name={quoteattr(name)}>", f"      <BaseUnit {attrs}/>", "    </Unit>"]
    lines += [
        "  </UnitDefinitions>",
        "  <LogCategories>",  # the categories of the FMI plumbing's messages
        '    <Category name="logStatusError" description="bad inputs, parameters, states"/>',
        '    <Category name="logStatusWarning" description="questionable but accepted"/>',
        '    <Category name="logEvents" description="one-off events: FMU state restored"/>',
        '    <Category name="logAll" description="all messages"/>',
        "  </LogCategories>",
        f'  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="{spec.step_size!r}"/>',
        "  <ModelVariables>",
    ]
    for i, v in enumerate(variables):
        variability = {"output": "continuous", "input": "continuous", "parameter": "fixed"}[
            v.causality
        ]
        initial = {"output": ' initial="calculated"', "parameter": ' initial="exact"'}.get(
            v.causality, ""
        )
        lines.append(
            f"    <!-- index {i + 1} -->"
            f"\n    <ScalarVariable name={quoteattr(v.name)} valueReference="
            f'"{v.value_reference}" causality="{v.causality}" variability="{variability}"'
            f"{initial} description={quoteattr(v.description)}>"
        )
        unit = f" unit={quoteattr(v.unit)}" if v.unit else ""
        lines.append(f"      <{v.type}{unit}{_xml_start(v)}/>")
        lines.append("    </ScalarVariable>")
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    outputs = [v for v in variables if v.causality == "output"]
    for v in outputs:
        feedthrough = [
            index[w.name]
            for w in variables
            if w.causality == "input" and base_name(w.name) in v.depends
        ]
        deps = " ".join(map(str, feedthrough))
        lines.append(f'      <Unknown index="{index[v.name]}" dependencies="{deps}"/>')
    lines += ["    </Outputs>", "    <InitialUnknowns>"]
    for v in outputs:
        deps = [
            str(index[w.name])
            for w in variables
            if w.causality in ("input", "parameter") and base_name(w.name) in v.depends
        ]
        # the joint-wise initial values only drive their own joint's outputs
        if base_name(v.name) in ("theta", "dtheta"):
            own = v.name[v.name.index("[") :]
            deps = [
                d
                for d in deps
                if not variables[int(d) - 1].name.endswith("]")
                or variables[int(d) - 1].name.endswith(own)
            ]
        lines.append(f'      <Unknown index="{index[v.name]}" dependencies="{" ".join(deps)}"/>')
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def compile_library(workdir: Path, output: Path, sources: tuple[str, ...]) -> None:
    """Compile the C ``sources`` of ``workdir`` (headers beside them) into the library ``output``.

    Raises
    ------
    PlantBuildError
        Without a C compiler, or when compilation fails.
    """
    arguments = [*CFLAGS, "-shared", "-I.", "-o", str(output), *sources, "-lm"]
    try:
        run_compiler(arguments, output.name, cwd=workdir)
    except CompilerError as exc:
        raise PlantBuildError(str(exc)) from exc


def build_plant_fmu(dist: Path) -> Path:
    """Build ``dist/TwoLinkRobot.fmu`` and return its path.

    Parameters
    ----------
    dist : Path
        Output folder (created if missing).

    Returns
    -------
    Path
        The FMU (FMI 2.0 co-simulation, ``binaries/<platform>/TwoLinkRobot.<ext>``, sources
        in ``sources/``).

    Raises
    ------
    PlantBuildError
        If there is no C compiler for this platform or compilation fails.
    """
    return build_fmu(TWO_LINK, dist)


def arm_spec(chain: SerialChain) -> PlantSpec:
    """The plant FMU of a serial arm: ``serial_arm_fmu.c`` on the chain's variable table."""
    return _chain_spec(
        chain,
        "",
        f"Serial arm {chain.name!r} with {chain.n} revolute joints from its URDF: rigid-body "
        "dynamics (RNEA, CRBA, Cholesky), joint friction, a payload that changes at t_change, "
        "optional disturbance; fixed-step RK4",
        "serial_arm_fmu",
        arm_variables(chain),
    )


def baseline_spec(chain: SerialChain) -> PlantSpec:
    """The model-based reference controllers of a serial arm (``arm_baseline_fmu.c``)."""
    return _chain_spec(
        chain,
        "_baseline",
        f"Model-based reference controllers of {chain.name!r} from its URDF (the nominal "
        "model, no payload): law 0 = PD with gravity compensation, 1 = computed torque",
        "arm_baseline_fmu",
        baseline_variables(chain),
    )


def _chain_spec(
    chain: SerialChain, suffix: str, description: str, model: str, variables: tuple
) -> PlantSpec:
    """An FMU of the chain: the model file ``model.c`` on serial_arm.c and the plumbing."""
    return PlantSpec(
        identifier=_identifier(chain.name) + suffix,
        description=description,
        variables=variables,
        model_sources=(f"{model}.c", f"{model}.h", "serial_arm.c", "serial_arm.h"),
        prefix="SA",
        header_name="serial_arm_variables.h",
        generated={"serial_arm_size.h": f"/* Generated: the joints. */\n#define SA_N {chain.n}\n"},
        step_size=1e-3,
    )


def build_arm_fmu(urdf: Path, dist: Path) -> Path:
    """Build ``dist/<robot>.fmu`` from a URDF (n fixed at build time) and return its path.

    Raises
    ------
    plant_models.urdf.UrdfError
        For a URDF feature the plant cannot honour (one line naming it).
    PlantBuildError
        If compilation fails.
    """
    return build_fmu(arm_spec(read_urdf(urdf)), dist)


def build_baseline_fmu(urdf: Path, dist: Path) -> Path:
    """Build ``dist/<robot>_baseline.fmu``, the arm's model-based reference controllers."""
    return build_fmu(baseline_spec(read_urdf(urdf)), dist)


#: The model identifier of the reference-trajectory FMU (``dist/ReferenceTrajectory.fmu``).
REFERENCE_IDENTIFIER = "ReferenceTrajectory"


def reference_spec(n: int, identifier: str = REFERENCE_IDENTIFIER) -> PlantSpec:
    """The reference-trajectory FMU for ``n`` joints (``reference_fmu.c``)."""
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 32:
        raise ValueError(f"n: must be an integer in [1, 32], got {n!r}")
    return PlantSpec(
        identifier=identifier,
        description=f"Reference and excitation signals for {n} joints: the paper's reference "
        "(36) (theta1 constant, a smoothed square wave) or a joint trajectory, with exact first "
        "and second derivatives, and the identification excitation (sine)",
        variables=reference_variables(n),
        model_sources=("reference_fmu.c", "reference_fmu.h"),
        prefix="RF",
        header_name="reference_variables.h",
        generated={"reference_size.h": f"/* Generated: the joints. */\n#define RF_N {n}\n"},
        step_size=1e-3,
    )


def build_reference_fmu(dist: Path, n: int = 2, identifier: str = REFERENCE_IDENTIFIER) -> Path:
    """Build ``dist/<identifier>.fmu``, the reference and excitation signals for ``n`` joints.

    Raises
    ------
    ValueError
        For ``n`` outside [1, 32].
    PlantBuildError
        If compilation fails.
    """
    return build_fmu(reference_spec(n, identifier), dist)


def build_arm_reference_fmu(urdf: Path, dist: Path) -> Path:
    """Build ``dist/<robot>_reference.fmu``, the reference-trajectory FMU for the arm's n."""
    chain = read_urdf(urdf)
    return build_reference_fmu(dist, n=chain.n, identifier=_identifier(chain.name) + "_reference")


def _identifier(name: str) -> str:
    """A C identifier and file name from a robot's name (``"ur5"``, ``"panda"``)."""
    cleaned = "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in name)
    return cleaned if cleaned and not cleaned[0].isdigit() else f"arm_{cleaned}"


def build_fmu(spec: PlantSpec, dist: Path) -> Path:
    """Build ``dist/<spec.identifier>.fmu`` (see :func:`build_plant_fmu`)."""
    dist = Path(dist)
    dist.mkdir(parents=True, exist_ok=True)
    platform, ext = platform_folder()
    guid = _fmu_guid(spec)
    sources = {name: _source_text(name).encode() for name in spec.source_files}
    sources |= {name: text.encode() for name, text in spec.generated.items()}
    sources[spec.header_name] = variables_header(spec, guid).encode()
    with tempfile.TemporaryDirectory(prefix=f"{spec.identifier}-") as tmp:
        work = Path(tmp)
        for name, content in sources.items():
            (work / name).write_bytes(content)
        library = work / (spec.identifier + ext)
        compile_library(work, library, tuple(n for n in spec.source_files if n.endswith(".c")))
        files = {f"sources/{name}": content for name, content in sources.items()}
        files[f"binaries/{platform}/{spec.identifier}{ext}"] = library.read_bytes()
    files["modelDescription.xml"] = model_description(spec, guid).encode()
    target = dist / f"{spec.identifier}.fmu"
    write_fmu_zip(target, files)
    return target
