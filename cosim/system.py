"""System description: FMU components, signal sources, connections by variable name.

The description is plain data. It names FMUs by path and variables by their FMI names; the
master resolves names against each FMU's ``modelDescription.xml`` (through fmpy) when it loads
the system, so any FMI 2.0 co-simulation FMU can take part.

Signal names are ``<element>.<variable>`` where ``<element>`` is a component or a source name
(``plant.theta[1]``, ``reference.theta[2]``). A connection ``end <- start`` drives the input
``end`` of a component from the output ``start`` of a component or source. Vector shorthand: a
connection between ``controller.x`` and ``plant.theta`` expands to ``x[i] <- theta[i]`` for every
index the two sides share (checked when the FMUs are loaded).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ScenarioError
from .sources import Source

ParameterValue = float | int | bool | str


def split_signal(name: str) -> tuple[str, str]:
    """Split ``element.variable`` at the first dot.

    Raises
    ------
    ScenarioError
        The name has no dot or an empty part.
    """
    element, dot, variable = name.partition(".")
    if not dot or not element or not variable:
        raise ScenarioError(name, "a signal must be named <component or source>.<variable>")
    return element, variable


@dataclass
class Component:
    """An FMU instance in the system.

    Parameters
    ----------
    name : str
        Instance name (no dots).
    fmu : Path
        Path of the ``.fmu`` archive.
    parameters : dict
        Start values applied before initialization, by FMI variable name (``kp[1,1]``). A list
        value (or list of lists) for a name that is not itself a variable expands to its indexed
        elements (``kp = [[10, 0], [0, 5]]`` sets ``kp[1,1]`` ... ``kp[2,2]``).
    """

    name: str
    fmu: Path
    parameters: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.name or "." in self.name:
            raise ScenarioError(f"components.{self.name}", "a component name must have no dots")
        self.fmu = Path(self.fmu)


@dataclass
class Connection:
    """Drive the component input ``end`` from the output ``start`` (``element.variable``)."""

    start: str
    end: str

    def __post_init__(self) -> None:
        split_signal(self.start)
        split_signal(self.end)


@dataclass
class System:
    """A co-simulation system.

    Parameters
    ----------
    components : sequence of Component
        The FMUs. Their order is the Gauss–Seidel stepping order unless ``order`` is given.
    connections : sequence of Connection
        Input ← output routes. Every input not listed keeps its start value.
    sources : mapping of str to Source
        Signal sources by name.
    order : sequence of str, optional
        Gauss–Seidel stepping order (component names). For a sampled-data loop list the
        controller before the plant: its step at t reads x(t) and its output drives the plant
        over [t, t + h] with no delay.
    outputs : sequence of str
        Extra FMU outputs to record besides the connected signals (``controller.w2_distance``);
        the vector shorthand applies.
    bounds : mapping of str to float
        Divergence bounds: the run stops, marked diverged, when ``|signal| > bound`` (the vector
        shorthand applies). Non-finite values of any recorded signal always stop the run.
    """

    components: Sequence[Component]
    connections: Sequence[Connection] = ()
    sources: Mapping[str, Source] = field(default_factory=dict)
    order: Sequence[str] | None = None
    outputs: Sequence[str] = ()
    bounds: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.components = list(self.components)
        self.connections = list(self.connections)
        self.sources = dict(self.sources)
        self.outputs = list(self.outputs)
        self.bounds = dict(self.bounds)
        names = [c.name for c in self.components]
        if not names:
            raise ScenarioError("components", "a system needs at least one component")
        seen: set[str] = set()
        for name in [*names, *self.sources]:
            if name in seen:
                raise ScenarioError(name, "component and source names must be unique")
            seen.add(name)
        for source in self.sources:
            if not source or "." in source:
                raise ScenarioError(f"sources.{source}", "a source name must have no dots")
        if self.order is None:
            self.order = names
        else:
            self.order = list(self.order)
            if sorted(self.order) != sorted(names):
                raise ScenarioError(
                    "simulation.order", f"must list every component once: {sorted(names)}"
                )
        for connection in self.connections:
            end, _ = split_signal(connection.end)
            start, _ = split_signal(connection.start)
            if end not in names:
                raise ScenarioError(connection.end, "the end of a connection must be a component")
            if start not in seen:
                raise ScenarioError(connection.start, f"unknown component or source {start!r}")
        for signal, bound in self.bounds.items():
            split_signal(signal)
            if isinstance(bound, bool) or not isinstance(bound, int | float) or not bound > 0:
                raise ScenarioError(f"divergence.bounds.{signal}", f"must be > 0, got {bound!r}")
            if math.isnan(bound):
                raise ScenarioError(f"divergence.bounds.{signal}", "must not be NaN")

    def component(self, name: str) -> Component:
        """The component called ``name``."""
        for component in self.components:
            if component.name == name:
                return component
        raise ScenarioError(name, "no such component")

    def with_parameters(self, parameters: Mapping[str, Mapping[str, Any]]) -> System:
        """A copy with ``parameters[component][name]`` added to (overriding) the components'."""
        components = []
        for c in self.components:
            merged = {**c.parameters, **dict(parameters.get(c.name, {}))}
            components.append(Component(c.name, c.fmu, merged))
        unknown = set(parameters) - {c.name for c in self.components}
        if unknown:
            raise ScenarioError(sorted(unknown)[0], "no such component")
        return System(
            components, self.connections, self.sources, self.order, self.outputs, self.bounds
        )
