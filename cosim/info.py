"""``neurofmu info FMU``: the interface of any FMI 2.0 FMU, read from its model description.

Variables are listed by causality (inputs, outputs, parameters, calculated parameters,
independent, locals), each with its type, unit, start value and description. Elements of an
array (``A[1,1]`` … ``A[2,2]``) form one group: one line ``A[2×2]`` with the start values as a
matrix. Its description is the elements' when they share it, with the element's number as
``i`` when that is all that differs ("angle of joint i"); otherwise each element's description is
listed under the table. Enumerations are decoded: the items of an FMI ``Enumeration`` type, and
for an ``Integer`` whose description lists its values as ``0 = PD, 1 = exact, …`` (after a
``:``, a ``(``, a ``,`` or a ``;``) those values.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: The order of the sections (FMI 2.0 causalities).
CAUSALITIES = ("input", "output", "parameter", "calculatedParameter", "independent", "local")
_TITLES = {
    "input": "Inputs",
    "output": "Outputs",
    "parameter": "Parameters",
    "calculatedParameter": "Calculated parameters",
    "independent": "Independent variable",
    "local": "Local variables and constants",
}
_ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<index>\d+(?:,\d+)*)\]$")
_ITEM = re.compile(r"(?:^|[,;:(]\s*)(-?\d+)\s*=\s*([^,;]+?)(?=\s*(?:[,;]\s*-?\d+\s*=|$))")


@dataclass
class Group:
    """One scalar variable or all elements of one array variable."""

    name: str
    shape: tuple[int, ...]
    causality: str
    variability: str
    type: str
    unit: str
    starts: list[Any]
    description: str
    items: dict[int, str]
    elements: dict[str, str] = field(default_factory=dict)
    """Each element's own description, when they differ by more than the element's number."""

    @property
    def label(self) -> str:
        return self.name if not self.shape else f"{self.name}[{'×'.join(map(str, self.shape))}]"


def _unit(variable: Any) -> str:
    unit = getattr(variable, "unit", None)
    declared = getattr(variable, "declaredType", None)
    if not unit and declared is not None:
        unit = getattr(declared, "unit", None)
    return unit or ""


def enumeration_items(variable: Any) -> dict[int, str]:
    """``{value: label}`` of an Enumeration, or of an Integer whose description lists them."""
    declared = getattr(variable, "declaredType", None)
    items = getattr(declared, "items", None) or []
    if items:
        return {int(i.value): str(i.name) for i in items}
    if variable.type != "Integer" or not variable.description:
        return {}
    found = {int(k): _closed(v.strip()) for k, v in _ITEM.findall(variable.description)}
    return found if len(found) >= 2 else {}


def _closed(label: str) -> str:
    """``label`` without the ``)`` that closes the list it ends (``none (U2 = 0)`` keeps its)."""
    if label.endswith(")") and label.count(")") > label.count("("):
        return label[:-1].rstrip()
    return label


def _element_descriptions(
    group: Group, names: list[str], indices: list[tuple[int, ...]], texts: list[str]
) -> None:
    """Set ``group.description`` (and ``group.elements``) from its elements' descriptions."""
    if len(set(texts)) <= 1:
        group.description = texts[0] if texts else ""
        return
    shared = _numbered(texts, [ix[0] for ix in indices]) if len(group.shape) == 1 else None
    if shared is not None:
        group.description = shared
        return
    group.description = "per element, below"
    group.elements = dict(zip(names, texts, strict=True))


def _numbered(texts: list[str], numbers: list[int]) -> str | None:
    """The one description of which each text is an instance with its element's number as
    ``i`` ("angle of joint 1", "angle of joint 2" -> "angle of joint i"), or None."""
    parts = [re.split(r"(\d+)", text) for text in texts]
    if len({len(p) for p in parts}) != 1:
        return None
    out = []
    for column in zip(*parts, strict=True):
        if len(set(column)) == 1:
            out.append(column[0])
        elif list(column) == [str(k) for k in numbers]:
            out.append("i")
        else:
            return None
    return "".join(out)


def groups(variables: Iterable[Any]) -> list[Group]:
    """Scalars and arrays (``x[1]``, ``x[2]`` → ``x[2]``), in model-description order."""
    out: dict[str, Group] = {}
    indices: dict[str, list[tuple[int, ...]]] = {}
    texts: dict[str, list[tuple[str, str]]] = {}
    for v in variables:
        match = _ELEMENT.match(v.name)
        base = match["base"] if match else v.name
        key = f"{base}\0{v.causality}"
        if key not in out:
            out[key] = Group(
                base,
                (),
                v.causality,
                v.variability,
                v.type,
                _unit(v),
                [],
                v.description or "",
                enumeration_items(v),
            )
            indices[key] = []
            texts[key] = []
        out[key].starts.append(v.start)
        texts[key].append((v.name, v.description or ""))
        if match:
            indices[key].append(tuple(int(i) for i in match["index"].split(",")))
    for key, group in out.items():
        if indices[key]:
            group.shape = tuple(
                max(ix[d] for ix in indices[key]) for d in range(len(indices[key][0]))
            )
        names, descriptions = zip(*texts[key], strict=True)
        _element_descriptions(group, list(names), indices[key], list(descriptions))
    return list(out.values())


def _start(group: Group) -> str:
    def one(value: Any) -> str:
        if value is None:
            return ""
        text = str(value)
        if group.items:
            try:
                label = group.items.get(int(value))
            except ValueError:
                label = None
            return f"{text} ({label})" if label else text
        return text

    values = [one(s) for s in group.starts]
    if not group.shape:
        return values[0]
    if len(set(values)) == 1:
        return f"all {values[0]}" if values[0] else ""
    if len(group.shape) == 2 and len(values) == group.shape[0] * group.shape[1]:
        cols = group.shape[1]
        rows = [", ".join(values[r * cols : (r + 1) * cols]) for r in range(group.shape[0])]
        return "[" + "; ".join(rows) + "]"
    return "[" + ", ".join(values) + "]"


def _table(rows: Sequence[Sequence[str]]) -> list[str]:
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]) - 1)]
    return [
        "  "
        + "  ".join(cell.ljust(w) for cell, w in zip(r[:-1], widths, strict=True))
        + "  "
        + r[-1]
        for r in rows
    ]


def describe(path: Path) -> str:
    """The text ``neurofmu info`` prints for the FMU at ``path``."""
    from fmpy import read_model_description

    md = read_model_description(str(path), validate=False)
    kinds = [
        k
        for k, present in (("co-simulation", md.coSimulation), ("model exchange", md.modelExchange))
        if present
    ]
    lines = [
        f"{Path(path).name}: {md.modelName} "
        f"(FMI {md.fmiVersion}, {', '.join(kinds) or 'no interface'})",
        f"  GUID {md.guid}; generated by {md.generationTool or 'unknown tool'}",
    ]
    if md.description:
        lines.append(f"  {md.description}")
    experiment = md.defaultExperiment
    if experiment is not None:
        parts = [
            f"{label} {value}"
            for label, value in (
                ("start", experiment.startTime),
                ("stop", experiment.stopTime),
                ("step", experiment.stepSize),
                ("tolerance", experiment.tolerance),
            )
            if value is not None
        ]
        if parts:
            lines.append("  default experiment: " + ", ".join(parts))
    by_causality: dict[str, list[Group]] = {}
    for group in groups(md.modelVariables):
        by_causality.setdefault(group.causality, []).append(group)
    header = ("name", "type", "variability", "unit", "start", "description")
    for causality in [*CAUSALITIES, *sorted(set(by_causality) - set(CAUSALITIES))]:
        members = by_causality.get(causality)
        if not members:
            continue
        lines += ["", f"{_TITLES.get(causality, causality)} ({len(members)}):"]
        rows = [header] + [
            (g.label, g.type, g.variability, g.unit, _start(g), g.description) for g in members
        ]
        lines += _table(rows)
        for g in members:
            if g.items:
                values = ", ".join(f"{k} = {v}" for k, v in sorted(g.items.items()))
                lines.append(f"    {g.name}: {values}")
            lines += [f"    {name}: {text}" for name, text in g.elements.items()]
    return "\n".join(lines)
