"""Export a :class:`~cosim.system.System` as an SSP 1.0 archive (``.ssp``).

The archive holds ``SystemStructure.ssd``, the FMUs under ``resources/`` and the parameter
values as ``resources/parameters.ssv`` bound at the system level (names ``component.variable``).
Every connected FMU input and every connected or recorded FMU output is declared as a component
connector; each signal source output becomes a system-level input connector (named like the
source signal, ``reference.theta[1]``) because SSP has no signal generators. The definitions of
the sources are kept in the metadata JSON beside the archive.

fmpy's SSP master (:func:`fmpy.ssp.simulation.simulate_ssp`) runs the archive with its own
conventions, which :func:`ssp_inputs` and ``Master.run(..., algorithm="jacobi",
ssp_compatible=True)`` reproduce:

- it is a Jacobi master (each connection adds one step of delay) that starts every connector
  at 0 and calls getReal/setReal once per variable;
- it does not apply ``ParameterBindings``: pass ``parameter_set=read_ssv(...)`` (see
  :func:`read_parameter_set`); it sets a Boolean parameter to True for any value string;
- it ignores ``DefaultExperiment`` (pass ``stop_time`` and ``step_size``), accumulates time as
  ``t += h``, and its row at t holds the values after the step [t, t + h];
- system inputs come from ``input={connector: f(t)}``, reaching the FMUs one step late;
- every declared component input must be connected (else ``UnboundLocalError: start_p``).
"""

from __future__ import annotations

import json
import math
import zipfile
from collections.abc import Callable
from pathlib import Path
from xml.sax.saxutils import quoteattr

from fmpy import read_model_description

from .master import Master, _flatten_parameter, _typed
from .system import System, split_signal

_NS = (
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
)
PARAMETERS_FILE = "resources/parameters.ssv"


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


def _parameter_set(system: System) -> str:
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssv:ParameterSet {_NS} version="1.0" name="parameters">',
        "  <ssv:Parameters>",
    ]
    for component in system.components:
        md = read_model_description(str(component.fmu), validate=False)
        variables = {v.name: v for v in md.modelVariables}
        for name, value in component.parameters.items():
            for flat, item in _flatten_parameter(name, value, variables).items():
                where = f"components.{component.name}.parameters.{flat}"
                kind = variables[flat].type if flat in variables else "Real"
                typed = _typed(kind, item, where)
                lines.append(
                    f"    <ssv:Parameter name={quoteattr(component.name + '.' + flat)}>"
                    f"{_value_element(kind, typed)}</ssv:Parameter>"
                )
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
) -> Path:
    """Write ``system`` as an SSP 1.0 archive.

    Parameters
    ----------
    system : System
        The system (FMUs, parameters, connections; sources become system inputs).
    path : Path
        The ``.ssp`` file to write.
    name : str
        System name in the SSD.
    start_time, stop_time : float
        ``DefaultExperiment`` of the SSD (informative: fmpy ignores it).
    step_size : float, optional
        Stored in the metadata JSON ``<path>.json`` with the source definitions.

    Returns
    -------
    Path
        ``path``.
    """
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
    system_inputs = [
        s for s in dict.fromkeys(connections.values()) if split_signal(s)[0] in system.sources
    ]

    def connector(cname: str, kind: str, ctype: str = "Real") -> str:
        attrs = f'name={quoteattr(cname)} kind="{kind}"'
        return f"<ssd:Connector {attrs}><ssc:{ctype}/></ssd:Connector>"

    xml = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssd:SystemStructureDescription {_NS} version="1.0" name={quoteattr(name)}>',
        f"  <ssd:System name={quoteattr(name)}>",
    ]
    if system_inputs:
        xml.append("    <ssd:Connectors>")
        xml += [f"      {connector(s, 'input')}" for s in system_inputs]
        xml.append("    </ssd:Connectors>")
    xml += [
        "    <ssd:ParameterBindings>",
        f'      <ssd:ParameterBinding source="{PARAMETERS_FILE}"/>',
        "    </ssd:ParameterBindings>",
        "    <ssd:Elements>",
    ]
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
        xml.append("      </ssd:Component>")
    xml += ["    </ssd:Elements>", "    <ssd:Connections>"]
    for end, start in connections.items():
        end_element, end_connector = split_signal(end)
        start_element, start_connector = split_signal(start)
        if start_element in system.sources:
            start_attrs = f"startConnector={quoteattr(start)}"
        else:
            start_attrs = (
                f"startElement={quoteattr(start_element)} "
                f"startConnector={quoteattr(start_connector)}"
            )
        xml.append(
            f"      <ssd:Connection {start_attrs} endElement={quoteattr(end_element)} "
            f"endConnector={quoteattr(end_connector)}/>"
        )
    xml += [
        "    </ssd:Connections>",
        "  </ssd:System>",
        f'  <ssd:DefaultExperiment startTime="{start_time!r}" stopTime="{stop_time!r}"/>',
        "</ssd:SystemStructureDescription>",
        "",
    ]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", "\n".join(xml))
        archive.writestr(PARAMETERS_FILE, _parameter_set(system))
        for component in system.components:
            archive.write(component.fmu, f"resources/{component.name}.fmu")
    meta = {
        "name": name,
        "start_time": start_time,
        "stop_time": stop_time,
        "step_size": step_size,
        "sources": {n: s.settings() for n, s in system.sources.items()},
        "system_inputs": system_inputs,
    }
    path.with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n")
    return path


def read_parameter_set(path: Path):
    """The archive's parameter set, to pass as ``simulate_ssp(..., parameter_set=...)``."""
    from fmpy.ssp.ssd import read_ssv

    return read_ssv(str(path), resource=PARAMETERS_FILE)


def ssp_inputs(system: System) -> dict[str, Callable[[float], float]]:
    """``input`` functions for ``simulate_ssp``: one per source output (system connector)."""
    out: dict[str, Callable[[float], float]] = {}
    for sname, source in system.sources.items():
        for i, signal in enumerate(source.names):
            out[f"{sname}.{signal}"] = lambda t, s=source, i=i: s.values(t)[i]
    return out
