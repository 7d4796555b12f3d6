"""Scenario files (TOML): a system, its run settings, metrics and report settings as data.

Scenario files are parsed with :mod:`tomllib` and validated key by key; they are data, never
code. Every error is one line naming the file and the dotted key (``pd.toml:
simulation.stop_time: must be a number, got 'x'``). ``docs/cosim.md`` lists every key; in short::

    name = "neuro_b"                 # default: the file stem
    description = "..."
    extends = "_position.toml"       # optional base: a file beside it or a built-in scenario
                                     # ("pd_b"), merged key by key
    kind = "run"                     # "run" | "weight_search" | "matched_pd"

    [simulation]                     # stop_time, step_size, output_interval, start_time,
    stop_time = 3000.0               # algorithm ("gauss-seidel" | "jacobi"), order, seed
    [components.plant]               # fmu (relative to the dist folder) and parameters
    fmu = "TwoLinkRobot.fmu"
    parameters = { D = 1.0 }
    [sources.reference]              # type = "reference" | "sine" | "constant" + its fields
    type = "reference"
    [connections]                    # "input" = "output", vector shorthand allowed
    "controller.x" = "plant.theta"
    [record]                         # signals = [...] extra FMU outputs to record
    [divergence]                     # bounds = { "plant.theta" = 100.0 }
    [metrics]                        # which signals the metrics read, t_change
    [report]                         # group, baseline, title; compensator, variant (ablation)
    [weight_search]                  # window, loops, init, scale (kind = "weight_search")
    [matched_pd]                     # probe settings (kind = "matched_pd")

Overrides (``--set a.b=value``): ``a`` is a top-level table (``simulation.stop_time=100``,
``sources.reference.period=50``) or a component name (``plant.D=2`` sets
``components.plant.parameters.D``; ``controller.W1_0[1,2]=0.5``). The value is read as a TOML
value (``2``, ``2.5``, ``true``, ``[1, 2]``, ``"text"``); anything that is not valid TOML is taken
as a string (``simulation.algorithm=jacobi``).
"""

from __future__ import annotations

import copy
import functools
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ScenarioError
from .sources import Source, make_source
from .system import Component, Connection, System

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
KINDS = ("run", "weight_search", "matched_pd")
_TOP_KEYS = {
    "name",
    "description",
    "extends",
    "kind",
    "simulation",
    "components",
    "sources",
    "connections",
    "record",
    "divergence",
    "metrics",
    "report",
    "weight_search",
    "matched_pd",
}
_TABLES = _TOP_KEYS - {"name", "description", "extends", "kind"}
_SIMULATION_KEYS = {
    "stop_time",
    "step_size",
    "output_interval",
    "start_time",
    "algorithm",
    "order",
    "seed",
    "loop",
}
_METRIC_KEYS = {"theta", "theta_ref", "torque", "w2_distance", "dead_zone", "t_change"}
_REPORT_KEYS = {
    "group",
    "baseline",
    "title",
    "figure",
    "compensator",
    "variant",
}
_WEIGHT_SEARCH_KEYS = {"window", "loops", "init", "scale", "controller"}
_MATCHED_PD_KEYS = {"reference", "controller", "probe", "delta"}


@dataclass(frozen=True)
class Simulation:
    """Run settings of a scenario (the ``[simulation]`` table)."""

    stop_time: float
    step_size: float
    output_interval: float
    start_time: float = 0.0
    algorithm: str = "gauss-seidel"
    seed: int = 0
    loop: str = "auto"  # the stepping loop: "auto" (the C loop when it can), "fast", "python"


@dataclass(frozen=True)
class MetricsSpec:
    """Which recorded signals the metrics read (the ``[metrics]`` table)."""

    theta: str = "plant.theta"
    theta_ref: str = "reference.theta"
    torque: str = "controller.u"
    w2_distance: str = "controller.w2_distance"
    dead_zone: str = "controller.dead_zone_active"
    t_change: float | None = None


@dataclass
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    name, description, kind : str
        Identity and kind ("run", "weight_search" or "matched_pd").
    path : Path or None
        The file it came from.
    system : System
        Components (FMU paths resolved against the dist folder), sources, connections.
    simulation : Simulation
        Run settings.
    metrics : MetricsSpec
        Signals read by the metrics.
    report, weight_search, matched_pd : dict
        The corresponding tables (validated keys).
    data : dict
        The merged data after overrides (recorded in the metadata).
    overrides : list of str
        The ``--set`` items applied.
    notes : list of str
        What loading changed beyond the overrides (a compensator switch's settings), one line
        each, for the command line to show.
    """

    name: str
    description: str
    kind: str
    path: Path | None
    system: System
    simulation: Simulation
    metrics: MetricsSpec
    report: dict[str, Any] = field(default_factory=dict)
    weight_search: dict[str, Any] = field(default_factory=dict)
    matched_pd: dict[str, Any] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict)
    overrides: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def list_scenarios(directory: Path = SCENARIO_DIR) -> list[Path]:
    """The scenario files of ``directory`` (files starting with ``_`` are bases, not listed)."""
    return sorted(p for p in Path(directory).glob("*.toml") if not p.name.startswith("_"))


def find_scenario(name: str | Path, directory: Path = SCENARIO_DIR) -> Path:
    """Resolve a scenario name (``pd``) or path (``my/pd.toml``) to a file."""
    path = Path(name)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(str(path), "no such scenario file")
        return path
    candidate = Path(directory) / f"{name}.toml"
    if not candidate.is_file():
        known = ", ".join(p.stem for p in list_scenarios(directory))
        raise ScenarioError(str(name), f"no such scenario (known: {known})")
    return candidate


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(path.name, f"invalid TOML: {error}") from None
    except OSError as error:
        raise ScenarioError(str(path), f"cannot read: {error.strerror}") from None


def _merge(base: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """Recursive merge of tables (``extra`` wins)."""
    out = copy.deepcopy(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def read_scenario_data(path: Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The raw data of a scenario file with its ``extends`` chain merged in."""
    path = Path(path).resolve()
    if path in _seen:
        raise ScenarioError(path.name, "extends: circular chain of base files")
    data = _read_toml(path)
    base_name = data.pop("extends", None)
    if base_name is None:
        return data
    if not isinstance(base_name, str):
        raise ScenarioError(f"{path.name}: extends", "must be a file name")
    base_path = path.parent / base_name
    if not base_path.is_file():  # a built-in scenario: "pd_b" or "pd_b.toml"
        stem = base_name.removesuffix(".toml")
        base_path = SCENARIO_DIR / f"{stem}.toml"
        if Path(base_name).name != base_name or not base_path.is_file():
            known = ", ".join(p.stem for p in list_scenarios())
            raise ScenarioError(
                f"{path.name}: extends",
                f"no such file {base_name!r} beside it, nor a built-in scenario (known: {known})",
            )
    return _merge(read_scenario_data(base_path, (*_seen, path)), data)


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML if it parses (``2``, ``true``, ``[1, 2]``), else the string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    # TOML spells the special floats in lower case only; NaN, Inf, -INF mean the same
    special = text.strip().lower()
    if special.lstrip("+-") in ("nan", "inf", "infinity"):
        return float(special.replace("infinity", "inf"))
    return text


def parse_override(item: str) -> tuple[list[str], Any]:
    """Split ``a.b.c=value`` into the key path and the parsed value."""
    key, eq, text = item.partition("=")
    key = key.strip()
    if not eq or not key:
        raise ScenarioError(f"--set {item}", "expected KEY=VALUE, e.g. plant.D=2")
    head, dot, rest = key.partition(".")
    if not dot or not rest:
        if head in ("name", "description", "kind"):
            return [head], parse_value(text.strip())
        raise ScenarioError(f"--set {item}", "expected TABLE.KEY=VALUE or COMPONENT.NAME=VALUE")
    return [head, rest], parse_value(text.strip())


def format_overrides(parameters: Mapping[str, Any]) -> list[str]:
    """``{"plant.D": 2.0}`` as ``["plant.D=2.0"]``: the inverse of :func:`parse_override`.

    Values are written as TOML literals (``repr`` of a float is one, ``inf`` and ``nan``
    included), so the override parses back to the same value.
    """
    return [f"{key}={_toml_literal(value)}" for key, value in parameters.items()]


def _toml_literal(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_literal(v) for v in value) + "]"
    return repr(value)


def apply_overrides(data: dict[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Apply ``--set`` items to raw scenario data (returns a new dict)."""
    out = copy.deepcopy(data)
    components = out.get("components", {})
    for item in overrides:
        path, value = parse_override(item)
        if len(path) == 1:
            out[path[0]] = value
            continue
        head, rest = path
        if isinstance(components, dict) and head in components and head not in _TABLES:
            target = components[head].setdefault("parameters", {})
            target[rest] = value
        elif head in _TABLES:
            node = out.setdefault(head, {})
            if head == "connections":  # keys are signal names, with dots
                keys = [rest]
            elif head == "divergence" and rest.startswith("bounds."):
                keys = ["bounds", rest[len("bounds.") :]]
            else:
                keys = rest.split(".")
            for key in keys[:-1]:
                if not isinstance(node.get(key, {}), dict):
                    raise ScenarioError(f"--set {item}", f"{key} is not a table")
                node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise ScenarioError(f"--set {item}", f"{head} is not a table")
            node[keys[-1]] = value
        else:
            known = sorted(components) if isinstance(components, dict) else []
            raise ScenarioError(
                f"--set {item}", f"{head!r} is neither a table nor a component {known}"
            )
    return out


def _number(where: str, value: Any, *, positive: bool = False, integer: bool = False) -> Any:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(where, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ScenarioError(where, f"must be finite, got {value!r}")
    if positive and value <= 0:
        raise ScenarioError(where, f"must be > 0, got {value!r}")
    if integer:
        if value != int(value):
            raise ScenarioError(where, f"must be an integer, got {value!r}")
        return int(value)
    return float(value)


def _table(where: str, value: Any, keys: set[str] | None = None) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(where, f"must be a table, got {value!r}")
    if keys is not None:
        for key in value:
            if key not in keys:
                raise ScenarioError(f"{where}.{key}", f"unknown key (known: {sorted(keys)})")
    return value


def _signal_name(where: str, value: Any) -> str:
    if not isinstance(value, str) or "." not in value:
        raise ScenarioError(where, f"must be a signal name like 'plant.theta', got {value!r}")
    return value


def build_scenario(
    data: Mapping[str, Any],
    *,
    name: str,
    path: Path | None = None,
    dist: Path = Path("dist"),
    overrides: Sequence[str] = (),
) -> Scenario:
    """Validate raw scenario data and build the :class:`Scenario`.

    Raises
    ------
    ScenarioError
        On the first bad key or value, naming it (without the file name; see
        :func:`load_scenario`).
    """
    for key in data:
        if key not in _TOP_KEYS:
            raise ScenarioError(key, f"unknown top-level key (known: {sorted(_TOP_KEYS)})")
    name = data.get("name", name)
    if not isinstance(name, str) or not name:
        raise ScenarioError("name", f"must be a non-empty string, got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError("description", "must be a string")
    kind = data.get("kind", "run")
    if kind not in KINDS:
        raise ScenarioError("kind", f"must be one of {list(KINDS)}, got {kind!r}")

    sim = _table("simulation", data.get("simulation", {}), _SIMULATION_KEYS)
    for key in ("stop_time", "step_size"):
        if key not in sim:
            raise ScenarioError(f"simulation.{key}", "is required")
    stop = _number("simulation.stop_time", sim["stop_time"], positive=True)
    step = _number("simulation.step_size", sim["step_size"], positive=True)
    interval = _number(
        "simulation.output_interval", sim.get("output_interval", step), positive=True
    )
    start = _number("simulation.start_time", sim.get("start_time", 0.0))
    algorithm = sim.get("algorithm", "gauss-seidel")
    if algorithm not in ("gauss-seidel", "jacobi"):
        raise ScenarioError(
            "simulation.algorithm", f"must be 'gauss-seidel' or 'jacobi', got {algorithm!r}"
        )
    seed = _number("simulation.seed", sim.get("seed", 0), integer=True)
    loop = sim.get("loop", "auto")
    if loop not in ("auto", "fast", "python"):
        raise ScenarioError("simulation.loop", f"must be 'auto', 'fast' or 'python', got {loop!r}")
    if stop <= start:
        raise ScenarioError("simulation.stop_time", f"must be > start_time {start}")
    ratio = interval / step
    if round(ratio) < 1 or abs(round(ratio) - ratio) > 1e-9 * max(1.0, ratio):
        raise ScenarioError(
            "simulation.output_interval", f"{interval} is not a whole multiple of {step}"
        )
    simulation = Simulation(stop, step, interval, start, algorithm, seed, loop)

    components_data = _table("components", data.get("components", {}))
    if not components_data:
        raise ScenarioError("components", "at least one component is required")
    components = []
    for cname, cdata in components_data.items():
        where = f"components.{cname}"
        cdata = _table(where, cdata, {"fmu", "parameters"})
        fmu = cdata.get("fmu")
        if not isinstance(fmu, str) or not fmu:
            raise ScenarioError(f"{where}.fmu", "must be the FMU file name")
        fmu_path = Path(fmu) if Path(fmu).is_absolute() else Path(dist) / fmu
        parameters = _table(f"{where}.parameters", cdata.get("parameters", {}))
        for pname, value in parameters.items():
            _parameter_value(f"{where}.parameters.{pname}", value)
        components.append(Component(cname, fmu_path, dict(parameters)))

    sources: dict[str, Source] = {}
    for sname, sdata in _table("sources", data.get("sources", {})).items():
        sources[sname] = make_source(_table(f"sources.{sname}", sdata), f"sources.{sname}")

    connections = []
    for end, start_signal in _table("connections", data.get("connections", {})).items():
        connections.append(
            Connection(
                _signal_name(f"connections.{end}", start_signal),
                _signal_name(f"connections.{end}", end),
            )
        )

    record = _table("record", data.get("record", {}), {"signals"})
    signals = record.get("signals", [])
    if not isinstance(signals, list):
        raise ScenarioError("record.signals", "must be a list of signal names")
    outputs = [_signal_name("record.signals", s) for s in signals]

    divergence = _table("divergence", data.get("divergence", {}), {"bounds"})
    bounds = {}
    for signal, bound in _table("divergence.bounds", divergence.get("bounds", {})).items():
        bounds[_signal_name(f"divergence.bounds.{signal}", signal)] = _number(
            f"divergence.bounds.{signal}", bound, positive=True
        )

    order = sim.get("order")
    if order is not None and (
        not isinstance(order, list) or not all(isinstance(o, str) for o in order)
    ):
        raise ScenarioError("simulation.order", "must be a list of component names")
    system = System(components, connections, sources, order, outputs, bounds)

    mdata = _table("metrics", data.get("metrics", {}), _METRIC_KEYS)
    mkw: dict[str, Any] = {}
    for key, value in mdata.items():
        if key == "t_change":
            mkw[key] = _number("metrics.t_change", value)
        else:
            mkw[key] = _signal_name(f"metrics.{key}", value)
    if "t_change" not in mkw:
        for component in components:
            if "t_change" in component.parameters:
                mkw["t_change"] = float(component.parameters["t_change"])
    metrics = MetricsSpec(**mkw)

    report = dict(_table("report", data.get("report", {}), _REPORT_KEYS))
    weight_search = dict(
        _table("weight_search", data.get("weight_search", {}), _WEIGHT_SEARCH_KEYS)
    )
    if kind == "weight_search":
        weight_search["window"] = _number(
            "weight_search.window", weight_search.get("window", 100.0), positive=True
        )
        weight_search["loops"] = _number(
            "weight_search.loops", weight_search.get("loops", 5), positive=True, integer=True
        )
        weight_search["scale"] = _number(
            "weight_search.scale", weight_search.get("scale", 3.0), positive=True
        )
        init = weight_search.get("init", "random")
        if init not in ("random", "parameters"):
            raise ScenarioError(
                "weight_search.init", f"must be 'random' or 'parameters', got {init!r}"
            )
        weight_search["init"] = init
        weight_search["controller"] = weight_search.get("controller", "controller")
        if weight_search["controller"] not in components_data:
            raise ScenarioError("weight_search.controller", "must name a component")
    matched_pd = dict(_table("matched_pd", data.get("matched_pd", {}), _MATCHED_PD_KEYS))
    if kind == "matched_pd":
        ref = matched_pd.get("reference", "neuro_b")
        if not isinstance(ref, str):
            raise ScenarioError("matched_pd.reference", "must name a scenario")
        matched_pd["reference"] = ref
        matched_pd["controller"] = matched_pd.get("controller", "controller")
        matched_pd["delta"] = _number(
            "matched_pd.delta", matched_pd.get("delta", 1e-4), positive=True
        )
        probe = matched_pd.get("probe", [3.0, 1.0])
        if not isinstance(probe, list) or not all(
            isinstance(p, int | float) and not isinstance(p, bool) for p in probe
        ):
            raise ScenarioError("matched_pd.probe", "must be a list of numbers (θ at the probe)")
        matched_pd["probe"] = [float(p) for p in probe]
    return Scenario(
        name=name,
        description=description,
        kind=kind,
        path=path,
        system=system,
        simulation=simulation,
        metrics=metrics,
        report=report,
        weight_search=weight_search,
        matched_pd=matched_pd,
        data=dict(data),
        overrides=list(overrides),
    )


def _parameter_value(where: str, value: Any) -> None:
    """Parameter values are numbers, booleans, strings or (nested) lists of numbers."""
    if isinstance(value, bool | int | float | str):
        if isinstance(value, float) and math.isnan(value):
            raise ScenarioError(where, "must not be NaN")
        return
    if isinstance(value, list):
        for item in value:
            _parameter_value(where, item)
        return
    raise ScenarioError(where, f"must be a number, boolean, string or list, got {value!r}")


def load_scenario(
    name: str | Path,
    overrides: Sequence[str] = (),
    *,
    stop_time: float | None = None,
    dist: Path = Path("dist"),
    directory: Path = SCENARIO_DIR,
) -> Scenario:
    """Read, override and validate a scenario.

    Parameters
    ----------
    name : str or Path
        Scenario name (file stem in ``directory``) or path of a TOML file.
    overrides : sequence of str
        ``--set`` items (``plant.D=2``), applied in order.
    stop_time : float, optional
        ``--stop-time`` (applied after the overrides).
    dist : Path
        Folder of the FMUs named by relative ``fmu`` keys.
    directory : Path
        Folder of the named scenarios.

    Raises
    ------
    ScenarioError
        One line naming the file and the bad key or value.
    """
    path = find_scenario(name, directory)
    original = read_scenario_data(path)
    items = list(overrides)
    if stop_time is not None:
        items.append(f"simulation.stop_time={stop_time!r}")
    try:
        data = apply_overrides(original, items)
        notes = bring_compensator_settings(original, data, items, dist)
        scenario = build_scenario(data, name=path.stem, path=path, dist=dist, overrides=items)
        scenario.notes = notes
        return scenario
    except ScenarioError as error:
        if error.field.startswith("--set"):
            raise
        raise ScenarioError(f"{path.name}: {error.field}", error.reason) from None


# -- a compensator switched by --set brings its settings -----------------------------------------


def _overridden(overrides: Sequence[str]) -> dict[str, set[str]]:
    """``{component: {parameter group, ...}}`` set by ``NAME.KEY=`` or
    ``components.NAME.parameters.KEY=`` overrides (``W2_0[1,1]`` counts as ``W2_0``)."""
    out: dict[str, set[str]] = {}
    for item in overrides:
        path, _ = parse_override(item)
        if len(path) != 2:
            continue
        head, rest = path
        if head == "components":
            head, _, rest = rest.partition(".parameters.")
        out.setdefault(head, set()).add(rest.split("[")[0])
    return out


def _controller_interface(fmu: Path) -> tuple[int, int] | None:
    """(n, the FMU's default ``level``) of a neurocontroller FMU, None for any other FMU."""
    from fmpy import read_model_description

    if not fmu.is_file():
        return None  # the run itself says how to build it
    try:
        variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    except Exception:  # not readable: the run reports it, naming the component
        return None
    n = sum(1 for name in variables if name.startswith("x_hat["))
    if not n or "compensator" not in variables or "level" not in variables:
        return None
    return n, int(variables["level"].start)


@functools.cache
def velocity_settings(n: int) -> dict[int, dict[str, Any]]:
    """The velocity preset's settings that depend on the compensator, per compensator number.

    Parameter groups (``A``, ``W2_0``, ``r``, ``k_sliding``, ...) whose default in the velocity
    preset (``ControllerConfig.velocity_level(compensator, n=n)``, the defaults of
    ``build_fmu.py --preset velocity --compensator NAME``) is not the same for every compensator,
    as scenario values (nested lists for matrices).
    """
    from fmu_controller.controller_config import Compensator
    from fmu_controller.variables import default_configuration, interface, parameter_defaults

    values = {}
    for compensator in Compensator:
        config = default_configuration(n, "velocity", compensator.name.lower())
        groups = [g for g in interface(n, config.n_constraints) if g.causality == "parameter"]
        flat = parameter_defaults(config, groups)
        values[int(compensator)] = {
            g.name: flat[g.name][0] if not g.shape else _nested(flat[g.name], g.shape)
            for g in groups
        }
    first = values[0]
    varying = {
        k for k in first if k != "compensator" and any(v[k] != first[k] for v in values.values())
    }
    return {c: {k: v[k] for k in sorted(varying)} for c, v in values.items()}


def _nested(flat: list[Any], shape: tuple[int, ...]) -> list[Any]:
    """A flat row-major list as the nested list of ``shape`` (1 or 2 dimensions)."""
    if len(shape) == 1:
        return list(flat)
    cols = shape[1]
    return [list(flat[i : i + cols]) for i in range(0, len(flat), cols)]


def bring_compensator_settings(
    original: Mapping[str, Any], data: dict[str, Any], overrides: Sequence[str], dist: Path
) -> list[str]:
    """Give a controller whose compensator ``--set`` switched the settings of the new one.

    At velocity level (``level = 1``) each compensator has settings of its own (the velocity
    preset's ``A``, ``W2_0``, ``r``, ``k_sliding``, ... of :func:`velocity_settings`):
    ``--set controller.compensator=3`` on ``velocity`` would otherwise run the sliding mode
    (61) with the weights tuned for the exact compensator (43). So for each neurocontroller
    component whose ``compensator`` the overrides change, those parameters of ``data`` are set
    to the preset's values for the new compensator at the FMU's n, except the ones the
    overrides set themselves. At position level the paper's settings are the same for every
    compensator and nothing is changed. Returns one note per switch: what was set, what stays.
    """
    notes = []
    for name, keys in _overridden(overrides).items():
        note = _bring(name, keys, original, data, dist) if "compensator" in keys else None
        if note:
            notes.append(note)
    return notes


def _bring(
    name: str, keys: set[str], original: Mapping[str, Any], data: dict[str, Any], dist: Path
) -> str | None:
    """One component's switch (:func:`bring_compensator_settings`): its note, or None."""
    component = data.get("components", {}).get(name)
    if not isinstance(component, dict):
        return None
    params = component.setdefault("parameters", {})
    before = original.get("components", {}).get(name, {}).get("parameters", {})
    new = params.get("compensator")
    if new == before.get("compensator") or not isinstance(new, int):
        return None
    fmu = Path(str(component.get("fmu", "")))
    interface = _controller_interface(fmu if fmu.is_absolute() else Path(dist) / fmu)
    if interface is None:
        return None
    n, default_level = interface
    settings = velocity_settings(n).get(new)
    if params.get("level", default_level) != 1 or settings is None:
        return None  # position level: the paper's settings serve every compensator
    brought = {k: v for k, v in settings.items() if k not in keys}
    params.update(brought)
    kept = sorted(set(before) - set(brought) - keys)
    yours = sorted(keys & set(settings))
    return (
        f"{name}.compensator = {new}: {', '.join(brought)} set to the velocity preset's values "
        f"for it; kept from the scenario: {', '.join(kept) or 'nothing'}"
        + (f"; yours: {', '.join(yours)}" if yours else "")
    )
