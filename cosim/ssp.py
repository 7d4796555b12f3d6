"""Export a :class:`~cosim.system.System` as a self-contained SSP 1.0 archive (``.ssp``).

The archive holds ``SystemStructure.ssd``, the FMUs under ``resources/<component>.fmu`` and
each component's parameter values in ``resources/<component>.ssv``, bound to that component
(names as the FMU's variables: the form libcosim, ecos and OMSimulator apply).
Every connected FMU input and every connected or recorded FMU output is declared as a component
connector, named as the FMU's variable. SSP has no signal generators, so every signal source
becomes a component of the reference-trajectory FMU (:func:`sources_as_fmus`; its outputs are
the source's, bit for bit): the archive has no system-level connectors and needs no side file.
The step size and the algorithm the scenario was run with are in an annotation of the SSD's
``DefaultExperiment`` (type ``org.neurofmu.experiment``); SSP 1.0's ``DefaultExperiment`` has
only the start and stop times.

fmpy's SSP master (:func:`fmpy.ssp.simulation.simulate_ssp`) runs the archive with its own
conventions, which :func:`ssp_inputs` and ``Master.run(..., algorithm="jacobi",
ssp_compatible=True)`` reproduce:

- it is a Jacobi master (each connection adds one step of delay) that starts every connector
  at 0 and calls getReal/setReal once per variable;
- it does not apply ``ParameterBindings``: pass ``parameter_set=read_ssv(...)`` (see
  :func:`read_parameter_set`); it sets a Boolean parameter to True for any value string;
- it ignores ``DefaultExperiment`` (pass ``stop_time`` and ``step_size``), accumulates time as
  ``t += h``, and its row at t holds the values after the step [t, t + h];
- every declared component input must be connected (else ``UnboundLocalError: start_p``).
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from fmpy import read_model_description

from .errors import ScenarioError
from .master import Master, _flatten_parameter, _typed
from .source_fmus import reference_fmus, source_joints
from .system import Component, System, split_signal

_NS = (
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
)
#: The annotation of the SSD's DefaultExperiment that carries the step size and algorithm.
EXPERIMENT_ANNOTATION = "org.neurofmu.experiment"
_NEUROFMU_NS = "https://github.com/neurofmu/neurofmu/ssp"


def sources_as_fmus(system: System, dist: Path) -> System:
    """``system`` with every signal source replaced by a component of the same name: the
    reference-trajectory FMU of ``dist`` for its number of joints, with the parameters that
    reproduce the source (:meth:`cosim.sources.Source.fmu_parameters`), stepped after the
    other components (so that, with Gauss–Seidel too, they read it at t_k).

    Raises
    ------
    ScenarioError
        For a source the FMU does not provide, or when ``dist`` has no reference FMU for its n.
    """
    available = reference_fmus(dist)
    components = list(system.components)
    for name, source in system.sources.items():
        n = source_joints(source)
        if n not in available:
            raise ScenarioError(
                f"sources.{name}",
                f"an SSP needs the reference-trajectory FMU for n = {n} in {dist} (python "
                "build_fmu.py writes ReferenceTrajectory.fmu for --n, --plant URDF writes "
                "<robot>_reference.fmu)",
            )
        try:
            parameters = source.fmu_parameters()
        except ScenarioError as error:
            raise ScenarioError(f"sources.{name}", error.reason) from None
        components.append(Component(name, available[n], parameters))
    order = [*(system.order or []), *system.sources]
    return System(components, system.connections, {}, order, system.outputs, system.bounds)


def _value_element(kind: str, value: object) -> str:
    if kind == "Real":
        number = float(value)  # type: ignore[arg-type]
        text = "NaN" if math.isnan(number) else repr(number).replace("inf", "INF")
        return f'<ssv:Real value="{text}"/>'  # an exact xs:double: INF, -INF, NaN spelled so
    if kind in ("Integer", "Enumeration"):
        return f'<ssv:Integer value="{int(value)}"/>'  # type: ignore[call-overload]
    if kind == "Boolean":
        return f'<ssv:Boolean value="{"true" if value else "false"}"/>'
    return f"<ssv:String value={quoteattr(str(value))}/>"


def _parameter_values(component: Component) -> list[tuple[str, str, object]]:
    """(variable, FMI type, value) of every parameter the component sets, expanded."""
    md = read_model_description(str(component.fmu), validate=False)
    variables = {v.name: v for v in md.modelVariables}
    values = []
    for name, value in component.parameters.items():
        for flat, item in _flatten_parameter(name, value, variables).items():
            kind = variables[flat].type if flat in variables else "Real"
            values.append((flat, kind, _typed(kind, item, f"components.{component.name}.{flat}")))
    return values


def _parameter_set(component: Component) -> str:
    """The component's ``.ssv`` file."""
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssv:ParameterSet {_NS} version="1.0" name={quoteattr(component.name)}>',
        "  <ssv:Parameters>",
    ]
    lines += [
        f"    <ssv:Parameter name={quoteattr(flat)}>{_value_element(kind, value)}</ssv:Parameter>"
        for flat, kind, value in _parameter_values(component)
    ]
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def export_ssp(
    system: System,
    path: Path,
    *,
    name: str = "system",
    start_time: float = 0.0,
    stop_time: float = 1.0,
    step_size: float | None = None,
    algorithm: str = "jacobi",
) -> Path:
    """Write ``system`` (without sources: see :func:`sources_as_fmus`) as an SSP 1.0 archive.

    Parameters
    ----------
    system : System
        The system: FMUs, parameters, connections.
    path : Path
        The ``.ssp`` file to write.
    name : str
        System name in the SSD.
    start_time, stop_time : float
        ``DefaultExperiment`` of the SSD (fmpy ignores it: pass them to ``simulate_ssp``).
    step_size : float, optional
        The communication step, with ``algorithm`` in the DefaultExperiment's annotation.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ScenarioError
        When the system still has signal sources (they would need system-level connectors,
        which several SSP importers reject).
    """
    if system.sources:
        raise ScenarioError(
            "sources", "make the sources FMUs first (sources_as_fmus): the SSP is self-contained"
        )
    with Master(system) as master:
        connections = dict(master.connections)
        outputs = {s: list(route.out_names) for s, route in master.routes.items()}
        types = {
            s: {v: slave.variables[v].type for v in slave.variables}
            for s, slave in master.slaves.items()
        }
    inputs: dict[str, list[str]] = {c.name: [] for c in system.components}
    for end in connections:
        element, variable = split_signal(end)
        inputs[element].append(variable)

    def connector(cname: str, kind: str, ctype: str = "Real") -> str:
        attrs = f'name={quoteattr(cname)} kind="{kind}"'
        return f"<ssd:Connector {attrs}><ssc:{ctype}/></ssd:Connector>"

    xml = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssd:SystemStructureDescription {_NS} version="1.0" name={quoteattr(name)}>',
        f"  <ssd:System name={quoteattr(name)}>",
    ]
    xml.append("    <ssd:Elements>")
    for component in system.components:
        xml.append(
            f"      <ssd:Component name={quoteattr(component.name)} "
            f'source="resources/{component.name}.fmu" type="application/x-fmu-sharedlibrary">'
        )
        xml.append("        <ssd:Connectors>")
        xml += [f"          {connector(v, 'input')}" for v in inputs[component.name]]
        ctypes = types[component.name]
        xml += [f"          {connector(v, 'output', ctypes[v])}" for v in outputs[component.name]]
        xml.append("        </ssd:Connectors>")
        xml += [
            "        <ssd:ParameterBindings>",
            f'          <ssd:ParameterBinding source="resources/{component.name}.ssv"/>',
            "        </ssd:ParameterBindings>",
        ]
        xml.append("      </ssd:Component>")
    xml += ["    </ssd:Elements>", "    <ssd:Connections>"]
    for end, start in connections.items():
        end_element, end_connector = split_signal(end)
        start_element, start_connector = split_signal(start)
        xml.append(
            f"      <ssd:Connection startElement={quoteattr(start_element)} "
            f"startConnector={quoteattr(start_connector)} endElement={quoteattr(end_element)} "
            f"endConnector={quoteattr(end_connector)}/>"
        )
    xml += [
        "    </ssd:Connections>",
        "  </ssd:System>",
        f'  <ssd:DefaultExperiment startTime="{start_time!r}" stopTime="{stop_time!r}">',
        "    <ssd:Annotations>",
        f'      <ssc:Annotation type="{EXPERIMENT_ANNOTATION}">',
        f'        <neurofmu:Experiment xmlns:neurofmu="{_NEUROFMU_NS}"'
        + (f' stepSize="{step_size!r}"' if step_size is not None else "")
        + f" algorithm={quoteattr(algorithm)}/>",
        "      </ssc:Annotation>",
        "    </ssd:Annotations>",
        "  </ssd:DefaultExperiment>",
        "</ssd:SystemStructureDescription>",
        "",
    ]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", "\n".join(xml))
        for component in system.components:
            archive.write(component.fmu, f"resources/{component.name}.fmu")
            archive.writestr(f"resources/{component.name}.ssv", _parameter_set(component))
    return path


@dataclass(frozen=True)
class _Parameter:
    name: str
    value: object


@dataclass(frozen=True)
class _ParameterSet:
    parameters: list[_Parameter]


def read_parameter_set(path: Path) -> _ParameterSet:
    """Every component's parameters, named ``component.variable``, to pass as
    ``simulate_ssp(..., parameter_set=...)`` (fmpy applies no ``ParameterBindings``)."""
    from fmpy.ssp.ssd import read_ssv

    parameters = []
    with zipfile.ZipFile(path) as archive:
        files = [n for n in archive.namelist() if n.startswith("resources/") and n.endswith(".ssv")]
    for resource in files:
        component = resource[len("resources/") : -len(".ssv")]
        for parameter in read_ssv(str(path), resource=resource).parameters:
            parameters.append(_Parameter(f"{component}.{parameter.name}", parameter.value))
    return _ParameterSet(parameters)


def export_scenario(scenario, path: Path, dist: Path) -> Path:
    """Write ``scenario`` as a self-contained SSP: its system with the sources as reference
    FMUs from ``dist`` (:func:`sources_as_fmus`), its times, step and algorithm."""
    sim = scenario.simulation
    return export_ssp(
        sources_as_fmus(scenario.system, dist),
        path,
        name=scenario.name,
        start_time=sim.start_time,
        stop_time=sim.stop_time,
        step_size=sim.step_size,
        algorithm=sim.algorithm,
    )
