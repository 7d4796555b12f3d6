"""Expansion of a campaign into runs, and the run key (a hash of the run's parameters)."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from cosim.sweep.campaign import SCENARIO_AXIS, Campaign

__all__ = ["RunSpec", "canonical_json", "expand_runs", "run_key"]


def _canonical(value: Any) -> Any:
    """Plain JSON-able form of ``value`` (tuples -> lists, NumPy scalars -> Python)."""
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # NumPy scalar
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)  # "nan", "inf": JSON has no spelling for them
    return value


def canonical_json(value: Any) -> str:
    """Deterministic JSON text of ``value``: sorted keys, no spaces, exact float reprs."""
    return json.dumps(_canonical(value), sort_keys=True, separators=(",", ":"))


def run_key(scenario: str, parameters: Mapping[str, Any]) -> str:
    """Key of one run: the first 16 hex digits of SHA-256 over scenario and parameters.

    Two runs with the same scenario and the same (fully merged) parameters have the same key,
    whatever campaign or axis order produced them; this is what makes re-runs resume.

    Parameters
    ----------
    scenario : str
        The run's base scenario reference.
    parameters : Mapping
        All overrides of the run (campaign base merged with the axis values).

    Returns
    -------
    str
        16 lowercase hex digits (64 bits).
    """
    text = canonical_json({"scenario": scenario, "parameters": dict(parameters)})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign.

    Parameters
    ----------
    index : int
        Position in the campaign's expansion order.
    key : str
        :func:`run_key` of ``scenario`` and ``parameters``.
    scenario : str
        Base scenario of the run.
    parameters : Mapping[str, Any]
        All parameter overrides of the run (base merged with axis values).
    axes : Mapping[str, Any]
        The axis values only (the varying columns of the results table).
    sample : int or None
        Monte Carlo sample index, ``None`` without random axes.
    """

    index: int
    key: str
    scenario: str
    parameters: Mapping[str, Any]
    axes: Mapping[str, Any]
    sample: int | None


def expand_runs(campaign: Campaign) -> list[RunSpec]:
    """All runs of ``campaign``: grid points (first axis slowest) times Monte Carlo samples.

    Parameters
    ----------
    campaign : Campaign

    Returns
    -------
    list of RunSpec
        ``campaign.n_runs`` runs with distinct keys.

    Raises
    ------
    ValueError
        If two runs would have the same parameters (e.g. a ``choice`` axis drew a repeat with no
        other random axis), since they would share one row.
    """
    grid_names = [axis.name for axis in campaign.grid]
    points = list(itertools.product(*(axis.values for axis in campaign.grid)))
    samples: list[int | None] = list(range(campaign.samples)) if campaign.random else [None]
    draws = {
        s: {axis.name: axis.draw(campaign.seed, s) for axis in campaign.random}
        for s in samples
        if s is not None
    }
    runs: list[RunSpec] = []
    seen: dict[str, int] = {}
    for point in points:
        for sample in samples:
            axes: dict[str, Any] = dict(zip(grid_names, point, strict=True))
            if sample is not None:
                axes.update(draws[sample])
            parameters = {k: v for k, v in campaign.base.items()}
            parameters.update(axes)
            scenario = campaign.resolve_scenario(
                str(parameters.pop(SCENARIO_AXIS, campaign.scenario))
            )
            key = run_key(scenario, parameters)
            if key in seen:
                raise ValueError(
                    f"runs {seen[key]} and {len(runs)} have identical parameters {axes}; "
                    "add a random axis or remove the repeat"
                )
            seen[key] = len(runs)
            runs.append(RunSpec(len(runs), key, scenario, parameters, axes, sample))
    return runs
