"""Campaign files: a base scenario plus grid and seeded Monte Carlo axes.

A campaign is data (TOML), in the manner of the scenario files of :mod:`cosim`::

    [campaign]
    name = "mass-and-disturbance"
    scenario = "neuro_b"            # base scenario (name or path); a grid axis "scenario" varies it
    seed = 2012                     # master seed of the Monte Carlo draws
    samples = 8                     # Monte Carlo draws per grid point (needs [random] axes)
    metric = "rms_after"            # metric of the summary and the plots
    group_by = "scenario"           # one summary row / plot panel per value of this axis

    [base]                          # parameter overrides applied to every run (like ``--set``)
    "plant.t_change" = 5.0

    [grid]                          # Cartesian product, first axis varies slowest
    "plant.m_after" = [1.0, 2.0, 4.0]
    "plant.D" = { start = 0.0, stop = 5.0, num = 6 }

    [random]                        # one draw per axis per sample, common to every grid point
    "plant.m[1]" = { distribution = "uniform", low = 0.8, high = 1.2 }
    "plant.noise_seed" = { distribution = "integers", low = 0, high = 1000000 }

Dotted TOML keys (``plant.D = 1``) and quoted keys (``"plant.D" = 1``) name the same parameter.
The Monte Carlo draws are *common random numbers*: sample ``i`` has the same values in every grid
cell, so compensators are compared on the same perturbed robots. Each draw has its own
generator seeded by ``(seed, axis name, sample index)``, so adding an axis or raising ``samples``
leaves earlier draws (and the results already computed for them) unchanged.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "SCENARIO_AXIS",
    "Campaign",
    "CampaignError",
    "GridAxis",
    "RandomAxis",
    "apply_overrides",
    "load_campaign",
    "parse_campaign",
    "parse_override",
]

#: Name of the axis (or ``[base]`` key) that selects the base scenario of a run.
SCENARIO_AXIS = "scenario"

_DISTRIBUTIONS: dict[str, tuple[str, ...]] = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "lognormal": ("mean", "sigma"),
    "integers": ("low", "high"),
    "choice": ("values",),
}
_FORMATS = ("parquet", "csv")


class CampaignError(ValueError):
    """A campaign file or override is invalid.

    Parameters
    ----------
    field : str
        Dotted name of the offending field (e.g. ``"grid.plant.D"``).
    reason : str
        What is wrong with it, including the bad value.
    """

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


@dataclass(frozen=True)
class GridAxis:
    """A parameter swept over explicit values.

    Parameters
    ----------
    name : str
        Dotted parameter name, or ``"scenario"``.
    values : tuple
        The values, in sweep order (at least one).
    """

    name: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class RandomAxis:
    """A parameter drawn at random, once per Monte Carlo sample.

    Parameters
    ----------
    name : str
        Dotted parameter name.
    distribution : str
        ``uniform`` (low, high), ``normal`` (mean, std), ``lognormal`` (mean, sigma of the
        underlying normal), ``integers`` (low, high exclusive) or ``choice`` (values).
    arguments : Mapping[str, Any]
        The distribution's arguments.
    shape : tuple of int
        Shape of one draw; ``()`` (default) draws a scalar, otherwise a nested list.
    """

    name: str
    distribution: str
    arguments: Mapping[str, Any]
    shape: tuple[int, ...] = ()

    def draw(self, seed: int, sample: int) -> Any:
        """Value of this axis in Monte Carlo sample ``sample``.

        Parameters
        ----------
        seed : int
            The campaign's master seed.
        sample : int
            Sample index, ``0 <= sample``.

        Returns
        -------
        float, int, str or list
            Plain Python value(s) (never NumPy scalars, so hashing and tables are exact).
        """
        axis_id = zlib.crc32(self.name.encode())
        rng = np.random.default_rng([seed, axis_id, sample])
        size = self.shape or None
        a = self.arguments
        if self.distribution == "uniform":
            value = rng.uniform(a["low"], a["high"], size)
        elif self.distribution == "normal":
            value = rng.normal(a["mean"], a["std"], size)
        elif self.distribution == "lognormal":
            value = rng.lognormal(a["mean"], a["sigma"], size)
        elif self.distribution == "integers":
            value = rng.integers(a["low"], a["high"], size)
        else:
            values = list(a["values"])
            index = rng.integers(0, len(values), size)
            value = np.asarray(values, dtype=object)[index] if size else values[int(index)]
        return value.tolist() if isinstance(value, np.ndarray | np.generic) else value


@dataclass(frozen=True)
class Campaign:
    """A robustness campaign: base scenario, overrides, axes and output settings.

    Parameters
    ----------
    name : str
        Campaign name (used for the default output file).
    scenario : str
        Base scenario (a name of ``cosim/scenarios`` or a path), unless a ``scenario`` grid axis
        varies it.
    base : Mapping[str, Any]
        Dotted parameter overrides applied to every run.
    grid : tuple of GridAxis
        Grid axes (Cartesian product, first slowest).
    random : tuple of RandomAxis
        Monte Carlo axes.
    samples : int
        Monte Carlo samples per grid point (0 when there are no random axes).
    seed : int
        Master seed of the draws.
    runner : str
        ``"cosim"`` (co-simulation of the scenario with the FMUs), ``"synthetic"`` (pure-Python
        stand-in, :mod:`cosim.sweep.synthetic`) or ``"module:callable"``.
    output : str or None
        Results table path (relative paths are relative to the working directory).
    format : str
        ``"parquet"`` or ``"csv"``; default from the output suffix, else Parquet.
    metric : str
        Metric summarised and plotted.
    group_by : str or None
        Axis whose values give one summary row / plot panel each (default: ``scenario`` or an
        axis named ``*compensator`` when one is swept).
    description : str
        Free text.
    run_timeout : float or None
        Seconds a run may take on a Dask worker; a run still busy then (a hung FMU call) ends
        its worker process, and after the retry it becomes an error row. None: no limit. The
        serial executor never applies it (it would end the user's own process).
    source : Path or None
        File the campaign was read from (scenario paths are resolved relative to it).
    text : str
        The campaign file's text (kept in the results' metadata).
    """

    name: str
    scenario: str
    base: Mapping[str, Any] = field(default_factory=dict)
    grid: tuple[GridAxis, ...] = ()
    random: tuple[RandomAxis, ...] = ()
    samples: int = 0
    seed: int = 0
    runner: str = "cosim"
    output: str | None = None
    format: str = "parquet"
    metric: str = "rms_after"
    group_by: str | None = None
    description: str = ""
    run_timeout: float | None = None
    source: Path | None = None
    text: str = ""

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise CampaignError("campaign.name", f"must be a non-empty string, got {self.name!r}")
        if not isinstance(self.scenario, str) or not self.scenario:
            raise CampaignError(
                "campaign.scenario", f"must be a non-empty string, got {self.scenario!r}"
            )
        if self.output is not None:
            suffix = Path(str(self.output)).suffix
            if suffix not in (".parquet", ".csv"):
                raise CampaignError(
                    "campaign.output",
                    f"{self.output!r}: the table is written as Parquet (.parquet) or CSV "
                    f"(.csv); {suffix or 'no extension'} is neither",
                )
        if self.format not in _FORMATS:
            raise CampaignError(
                "campaign.format", f"must be one of {_FORMATS}, got {self.format!r}"
            )
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise CampaignError("campaign.seed", f"must be an integer >= 0, got {self.seed!r}")
        if not isinstance(self.samples, int) or isinstance(self.samples, bool) or self.samples < 0:
            raise CampaignError(
                "campaign.samples", f"must be an integer >= 0, got {self.samples!r}"
            )
        limit = self.run_timeout
        if limit is not None and (
            isinstance(limit, bool)
            or not isinstance(limit, int | float)
            or not math.isfinite(limit)
            or limit <= 0
        ):
            raise CampaignError(
                "campaign.run_timeout", f"must be a number of seconds > 0, got {limit!r}"
            )
        if self.random and self.samples == 0:
            raise CampaignError("campaign.samples", "must be >= 1 when [random] axes are given")
        if self.samples and not self.random:
            raise CampaignError(
                "campaign.samples", f"is {self.samples} but there is no [random] axis to draw"
            )
        names = [axis.name for axis in self.grid] + [axis.name for axis in self.random]
        for name in names:
            if names.count(name) > 1:
                raise CampaignError(f"axis {name}", "is given more than once (grid and random)")
        if any(axis.name == SCENARIO_AXIS for axis in self.random):
            raise CampaignError(f"random.{SCENARIO_AXIS}", "the scenario can only be a grid axis")
        fixed = {*self.base, SCENARIO_AXIS}  # an axis turned into a fixed value by --set
        if self.group_by is not None and self.group_by not in names and self.group_by not in fixed:
            raise CampaignError(
                "campaign.group_by", f"{self.group_by!r} is not an axis (axes: {names})"
            )

    @property
    def axis_names(self) -> list[str]:
        """Names of all axes, grid first."""
        return [a.name for a in self.grid] + [a.name for a in self.random]

    @property
    def n_runs(self) -> int:
        """Number of runs the campaign expands to."""
        return math.prod(len(a.values) for a in self.grid) * max(self.samples, 1)

    @property
    def group_axis(self) -> str | None:
        """Axis that the summary and plots group by (see ``group_by``)."""
        names = [a.name for a in self.grid]
        if self.group_by is not None:
            return self.group_by if self.group_by in self.axis_names else None
        if SCENARIO_AXIS in names:
            return SCENARIO_AXIS
        for name in names:
            if name.rsplit(".", 1)[-1] == "compensator":
                return name
        return None

    def output_path(self) -> Path:
        """Results table path: ``output`` or ``results/sweeps/<name>.<format>``."""
        if self.output:
            return Path(self.output)
        return Path("results") / "sweeps" / f"{self.name}.{self.format}"

    def resolve_scenario(self, scenario: str) -> str:
        """A scenario reference as given, or made absolute when it is a path beside the file."""
        if self.source is not None and scenario.endswith(".toml"):
            candidate = self.source.parent / scenario
            if candidate.exists():
                return str(candidate.resolve())
        return scenario

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description (for the results' metadata)."""
        return {
            "name": self.name,
            "scenario": self.scenario,
            "base": dict(self.base),
            "grid": {a.name: list(a.values) for a in self.grid},
            "random": {
                a.name: {"distribution": a.distribution, **a.arguments, "shape": list(a.shape)}
                for a in self.random
            },
            "samples": self.samples,
            "seed": self.seed,
            "runner": self.runner,
            "metric": self.metric,
            "group_by": self.group_axis,
            "description": self.description,
            "source": str(Path(self.source).resolve()) if self.source else None,
        }


def _flatten(table: Mapping[str, Any], prefix: str, stop: tuple[str, ...] = ()) -> dict[str, Any]:
    """Flatten nested TOML tables to dotted names; a table holding a ``stop`` key is a leaf."""
    flat: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping) and not any(k in value for k in stop):
            flat.update(_flatten(value, name, stop))
        else:
            flat[name] = value
    return flat


def _grid_axis(name: str, spec: Any) -> GridAxis:
    where = f"grid.{name}"
    if isinstance(spec, Mapping):
        if "values" in spec:
            spec = spec["values"]
        elif {"start", "stop", "num"} <= set(spec):
            num = spec["num"]
            if not isinstance(num, int) or isinstance(num, bool) or num < 1:
                raise CampaignError(where, f"num must be an integer >= 1, got {num!r}")
            try:
                values = np.linspace(float(spec["start"]), float(spec["stop"]), num)
            except (TypeError, ValueError) as exc:
                raise CampaignError(where, f"start/stop must be numbers ({exc})") from None
            return GridAxis(name, tuple(float(v) for v in values))
        else:
            raise CampaignError(
                where, f"give a list, {{values = [...]}} or {{start, stop, num}}, got {spec!r}"
            )
    if not isinstance(spec, list) or not spec:
        raise CampaignError(where, f"must be a non-empty list of values, got {spec!r}")
    if len({repr(v) for v in spec}) != len(spec):
        raise CampaignError(where, f"values repeat: {spec!r}")
    return GridAxis(name, tuple(spec))


def _random_axis(name: str, spec: Any) -> RandomAxis:
    where = f"random.{name}"
    if not isinstance(spec, Mapping) or "distribution" not in spec:
        raise CampaignError(where, f"must be a table with a 'distribution', got {spec!r}")
    distribution = spec["distribution"]
    if distribution not in _DISTRIBUTIONS:
        raise CampaignError(
            where, f"unknown distribution {distribution!r} (known: {', '.join(_DISTRIBUTIONS)})"
        )
    required = _DISTRIBUTIONS[distribution]
    extra = set(spec) - {"distribution", "shape", *required}
    missing = [k for k in required if k not in spec]
    if missing or extra:
        raise CampaignError(
            where, f"{distribution} takes {', '.join(required)} (and shape); got {sorted(spec)}"
        )
    arguments = {k: spec[k] for k in required}
    if distribution == "choice":
        if not isinstance(arguments["values"], list) or not arguments["values"]:
            raise CampaignError(where, "choice needs a non-empty list 'values'")
    else:
        for key, value in arguments.items():
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise CampaignError(f"{where}.{key}", f"must be a number, got {value!r}")
            if not math.isfinite(value):
                raise CampaignError(f"{where}.{key}", f"must be finite, got {value!r}")
        first, second = (arguments[k] for k in required)
        if distribution in ("uniform", "integers") and not first < second:
            raise CampaignError(where, f"needs low < high, got low={first!r}, high={second!r}")
        if distribution == "integers" and not (isinstance(first, int) and isinstance(second, int)):
            raise CampaignError(where, "integers needs integer low and high")
        if distribution in ("normal", "lognormal") and second < 0:
            raise CampaignError(where, f"spread must be >= 0, got {second!r}")
    shape = spec.get("shape", [])
    shape = [shape] if isinstance(shape, int) and not isinstance(shape, bool) else shape
    if not isinstance(shape, list) or not all(isinstance(s, int) and s >= 1 for s in shape):
        raise CampaignError(f"{where}.shape", f"must be a list of positive integers, got {shape!r}")
    return RandomAxis(name, distribution, arguments, tuple(shape))


def parse_campaign(data: Mapping[str, Any], source: Path | None = None, text: str = "") -> Campaign:
    """Build a :class:`Campaign` from parsed TOML data.

    Parameters
    ----------
    data : Mapping
        Parsed campaign file (tables ``campaign``, ``base``, ``grid``, ``random``).
    source : Path, optional
        File the data came from.
    text : str, optional
        The file's text, kept for the metadata.

    Returns
    -------
    Campaign

    Raises
    ------
    CampaignError
        Naming the first invalid field.
    """
    unknown = set(data) - {"campaign", "base", "grid", "random"}
    if unknown:
        raise CampaignError(sorted(unknown)[0], "unknown table (use campaign, base, grid, random)")
    head = dict(data.get("campaign", {}))
    known = {f.name for f in dataclasses.fields(Campaign)} - {"base", "grid", "random", "source"}
    known -= {"text"}
    for key in head:
        if key not in known:
            raise CampaignError(
                f"campaign.{key}", f"unknown field (known: {', '.join(sorted(known))})"
            )
    base = _flatten(data.get("base", {}), "")
    grid = tuple(
        _grid_axis(n, s) for n, s in _flatten(data.get("grid", {}), "", ("values", "start")).items()
    )
    random = tuple(
        _random_axis(n, s)
        for n, s in _flatten(data.get("random", {}), "", ("distribution",)).items()
    )
    if "name" not in head:
        head["name"] = source.stem if source is not None else ""
    if SCENARIO_AXIS in base:
        head["scenario"] = base.pop(SCENARIO_AXIS)
    if "scenario" not in head:
        if any(a.name == SCENARIO_AXIS for a in grid):
            head["scenario"] = str(next(a for a in grid if a.name == SCENARIO_AXIS).values[0])
        else:
            raise CampaignError("campaign.scenario", "missing (name of the base scenario)")
    if "format" not in head:
        output = head.get("output")
        head["format"] = "csv" if isinstance(output, str) and output.endswith(".csv") else "parquet"
    try:
        return Campaign(base=base, grid=grid, random=random, source=source, text=text, **head)
    except TypeError as exc:
        raise CampaignError("campaign", str(exc)) from None


def load_campaign(path: str | Path, overrides: Sequence[str] = ()) -> Campaign:
    """Read a campaign TOML file and apply ``--set`` overrides.

    Parameters
    ----------
    path : str or Path
        Campaign file.
    overrides : sequence of str
        ``KEY=VALUE`` strings, see :func:`apply_overrides`.

    Returns
    -------
    Campaign

    Raises
    ------
    CampaignError
        For a missing/malformed file or an invalid field (message names the file and field).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise CampaignError(str(path), f"cannot read ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(str(path), f"invalid TOML ({exc})") from None
    data = apply_overrides(data, overrides)
    try:
        return parse_campaign(data, source=path, text=text)
    except CampaignError as exc:
        raise CampaignError(f"{path}: {exc.field}", exc.reason) from None


def parse_override(item: str) -> tuple[str, Any]:
    """Split ``KEY=VALUE``; VALUE is read as a TOML value, else kept as a string.

    Examples
    --------
    >>> parse_override("plant.D=2.5")
    ('plant.D', 2.5)
    >>> parse_override("grid.plant.D=[0, 1]")
    ('grid.plant.D', [0, 1])
    >>> parse_override("scenario=neuro_b")
    ('scenario', 'neuro_b')
    """
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise CampaignError(item, "an override must look like KEY=VALUE")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return key, value


def apply_overrides(data: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Apply ``--set`` overrides to parsed campaign data (returns a new dict).

    ``campaign.FIELD=V`` sets a campaign field (``campaign.samples=100``); ``grid.NAME=[...]``
    and ``random.NAME={...}`` replace or add an axis; ``base.NAME=V`` or a bare ``NAME=V``
    (``plant.D=2``) overrides a parameter of every run, removing any axis over it.
    """
    out: dict[str, Any] = {
        "campaign": dict(data.get("campaign", {})),
        "base": _flatten(data.get("base", {}), ""),
        "grid": _flatten(data.get("grid", {}), "", ("values", "start")),
        "random": _flatten(data.get("random", {}), "", ("distribution",)),
    }
    for extra in set(data) - set(out):
        out[extra] = data[extra]
    for item in overrides:
        key, value = parse_override(item)
        table, _, rest = key.partition(".")
        if table in ("campaign", "grid", "random", "base") and rest:
            name = rest
        else:
            table, name = "base", key
        if table == "campaign":
            out["campaign"][name] = value
            continue
        for other in ("base", "grid", "random"):
            out[other].pop(name, None)
        out[table][name] = value
    return out
