"""The campaign's run function for real co-simulations: cosim scenarios on reused FMU instances.

A :class:`ScenarioRunner` is built on the client from the campaign's scenarios and FMUs. It
carries the scenarios' *data* (their TOML with the ``extends`` chain merged), so workers need no
access to the scenario files, and the FMUs' content digests; the FMU bytes travel once per
worker through :class:`~cosim.sweep.shipping.FileShippingPlugin` (never inside tasks).

On a worker, each run applies its parameters as cosim ``--set`` overrides
(:func:`cosim.scenario.apply_overrides`), validates the scenario (:func:`build_scenario`) and
runs it on a :class:`cosim.master.Master` cached in the worker process. A master is reused for
every run with the same *structure* — FMU files, connections, sources, order, recorded
signals, divergence bounds and the set of parameter names — so the FMUs are unpacked and
instantiated once per worker and reset (``fmi2Reset``) between runs; only parameter values and
run settings (stop time, step) change from run to run. A run that raises on a reused master is
repeated once on a fresh one (see :meth:`ScenarioRunner._run`).

Metrics are those of :mod:`cosim.metrics` plus ``rms_before`` and ``rms_after``: the RMS over
[t0, t_change) and [t_change, T] of the tracking-error norm ‖θ − θ*‖, i.e.
``sqrt(Σ_i rms_theta{i}²)``, ``diverged_reason``, and ``reused_instances`` (whether the run
reused FMU instances of an earlier run in the same worker, through ``fmi2Reset``).
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from collections import OrderedDict
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from cosim.metrics import RUN_METRICS, MetricNames
from cosim.sweep.campaign import Campaign
from cosim.sweep.runs import canonical_json, expand_runs
from cosim.sweep.shipping import (
    bundle_id,
    file_entry,
    install_files,
    process_cache,
    shipped_path,
)

__all__ = ["ScenarioRunner"]

#: Most masters (each holding its FMU instances) kept per worker process.
MAX_CACHED_MASTERS = 4


def _structure_key(scenario: Any) -> str:
    system = scenario.system
    return canonical_json(
        {
            "components": [[c.name, str(c.fmu), sorted(c.parameters)] for c in system.components],
            "connections": [[c.start, c.end] for c in system.connections],
            "sources": {name: s.settings() for name, s in system.sources.items()},
            "order": list(system.order),
            "outputs": list(system.outputs),
            "bounds": dict(system.bounds),
        }
    )


def _masters() -> OrderedDict[str, Any]:
    return process_cache("cosim.sweep.masters", OrderedDict)


def _discard(key: str) -> None:
    master = _masters().pop(key, None)
    if master is not None:
        with contextlib.suppress(Exception):  # a failed FMU may refuse to terminate
            master.close()


def _guid(path: Path) -> str | None:
    from fmpy import read_model_description

    try:
        return str(read_model_description(str(path), validate=False).guid)
    except Exception:  # informative only: a bad FMU fails properly when a run loads it
        return None


def _combined_rms(metrics: Mapping[str, Any], window: str) -> float:
    values = [
        v
        for k, v in metrics.items()
        if k.startswith("rms_theta") and k.endswith(f"_{window}") and isinstance(v, float)
    ]
    if not values:
        return math.nan
    return math.sqrt(sum(v * v for v in values))


class ScenarioRunner:
    """Run function ``runner(scenario, parameters) -> metrics`` over cosim scenarios.

    Parameters
    ----------
    scenarios : Mapping[str, Mapping]
        Scenario reference (as in the campaign) -> raw scenario data (``extends`` merged).
    fmus : Mapping[str, Path]
        FMU file name (as the scenarios name it) -> path on the client.

    Attributes
    ----------
    shipped_files : dict
        Digest -> (file name, bytes) of the FMUs, for the Dask executor (not pickled into
        tasks).
    """

    def __init__(self, scenarios: Mapping[str, Mapping[str, Any]], fmus: Mapping[str, Path]):
        self.scenarios = {k: dict(v) for k, v in scenarios.items()}
        entries = dict(file_entry(path) for path in fmus.values())
        self.shipped_files: dict[str, tuple[str, bytes]] | None = entries
        self.bundle = bundle_id(entries)
        self.fmus = {name: (digest, str(fmus[name])) for digest, (name, _) in entries.items()}
        self.guids = {name: _guid(path) for name, path in fmus.items()}

    @classmethod
    def for_campaign(cls, campaign: Campaign, dist: Path = Path("dist")) -> ScenarioRunner:
        """The runner for every scenario the campaign's runs use, with the FMUs in ``dist``:
        those the scenarios name, those the runs' parameters name (``components.X.fmu``), and
        the reference-trajectory FMUs in ``dist``, which the master's C loop computes the
        sources with (without them the workers would run the Python loop).

        Raises
        ------
        cosim.errors.ScenarioError
            An unknown scenario, or a scenario FMU missing from ``dist``.
        """
        from cosim.scenario import find_scenario, read_scenario_data
        from cosim.source_fmus import reference_fmus

        runs = expand_runs(campaign)
        named = {
            (key, value)
            for spec in runs
            for key, value in spec.parameters.items()
            if key.startswith("components.") and key.endswith(".fmu") and isinstance(value, str)
        }
        return cls._build(
            {s.scenario for s in runs},
            dist,
            find_scenario,
            read_scenario_data,
            [*sorted(named), *(("reference FMU", p.name) for p in reference_fmus(dist).values())],
        )

    @classmethod
    def _build(
        cls,
        refs: Iterable[str],
        dist: Path,
        find: Any,
        read: Any,
        extra: Iterable[tuple[str, str]] = (),
    ) -> ScenarioRunner:
        """``extra``: (where, FMU file name) of FMUs to ship besides the scenarios'."""
        from cosim.errors import ScenarioError

        scenarios: dict[str, dict[str, Any]] = {}
        named: list[tuple[str, str]] = []
        for ref in sorted(refs):
            data = read(find(ref))
            scenarios[ref] = data
            for cname, component in dict(data.get("components", {})).items():
                name = component.get("fmu") if isinstance(component, Mapping) else None
                if isinstance(name, str):
                    named.append((f"{ref}: components.{cname}.fmu", name))
        fmus: dict[str, Path] = {}
        for where, name in [*named, *extra]:
            path = Path(name) if Path(name).is_absolute() else Path(dist) / name
            if not path.is_file():
                raise ScenarioError(
                    where, f"no such file {str(path)!r} (build the FMUs or pass --dist)"
                )
            fmus[Path(name).name] = path
        return cls(scenarios, fmus)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["shipped_files"] = None  # tasks carry digests only; bytes go by the plugin
        return state

    #: The metrics of a run: those of :func:`cosim.runner.run_scenario`, the joint RMS, and
    #: which stepping loop ran it (``fast`` or ``python``; empty for multi-run kinds).
    metric_names = MetricNames(
        [
            *RUN_METRICS.names,
            *("rms_before", "rms_after", "reused_instances", "diverged_reason", "loop"),
        ]
    )

    def check(self, campaign: Campaign) -> None:
        """Raise, before any run, the errors every run would have: each scenario's timing
        (stop time a whole number of steps, output interval a multiple of the step) with the
        campaign's fixed values (``[base]``, ``--stop-time``); axis values stay per-run rows.

        Raises
        ------
        cosim.errors.ScenarioError
        """
        from cosim.errors import ScenarioError
        from cosim.master import _step_counts

        seen: set[str] = set()
        for spec in expand_runs(campaign):
            if spec.scenario in seen:
                continue
            seen.add(spec.scenario)
            base = {k: v for k, v in spec.parameters.items() if k not in spec.axes}
            sim = self.scenario(spec.scenario, base).simulation
            try:
                _step_counts(sim.start_time, sim.stop_time, sim.step_size, sim.output_interval)
            except ScenarioError as error:
                raise ScenarioError(f"{spec.scenario}: {error.field}", error.reason) from None

    def metadata(self) -> dict[str, Any]:
        """FMU names and digests and the scenarios (for the results' metadata)."""
        return {
            "kind": "cosim",
            "fmus": {
                name: {"sha256": digest, "guid": self.guids.get(name)}
                for name, (digest, _) in self.fmus.items()
            },
            "scenarios": sorted(self.scenarios),
        }

    def _dist(self) -> Path:
        folders = {shipped_path(d, fallback).parent for d, fallback in self.fmus.values()}
        if len(folders) != 1:  # unshipped FMUs from several folders: copy them side by side
            files = {d: (n, Path(f).read_bytes()) for n, (d, f) in self.fmus.items()}
            written = install_files(files, Path(tempfile.gettempdir()) / "neurofmu-files")
            folders = {p.parent for p in written.values()}
        return folders.pop()

    def scenario(self, ref: str, parameters: Mapping[str, Any]) -> Any:
        """The validated :class:`cosim.scenario.Scenario` of one run (on this process's FMUs)."""
        from cosim.errors import ScenarioError
        from cosim.scenario import apply_overrides, build_scenario, format_overrides

        if ref not in self.scenarios:
            raise ScenarioError(ref, f"not a scenario of this campaign ({sorted(self.scenarios)})")
        overrides = format_overrides(parameters)
        data = apply_overrides(self.scenarios[ref], overrides)
        name = Path(ref).stem
        return build_scenario(data, name=name, dist=self._dist(), overrides=overrides)

    def __call__(self, scenario: str, parameters: Mapping[str, Any]) -> dict[str, Any]:
        """Run one co-simulation and return its metrics."""
        from cosim.runner import outcome_metrics, run_scenario

        sc = self.scenario(scenario, parameters)
        if sc.kind != "run":  # weight search / matched PD: cosim's own multi-run logic
            metrics = dict(run_scenario(sc, None, progress=False).metrics)
        else:
            outcome, reused = self._run(sc)
            metrics = outcome_metrics(sc, outcome)
            metrics.update(
                reused_instances=reused,
                diverged_reason=outcome.reason,
                loop=outcome.settings.get("loop", ""),
            )
        metrics["rms_before"] = _combined_rms(metrics, "before")
        metrics["rms_after"] = _combined_rms(metrics, "after")
        return metrics

    def _run(self, sc: Any) -> tuple[Any, bool]:
        """Run on the cached master of this structure (or a new one); returns (outcome, reused).

        FMI 2.0 allows ``fmi2Reset`` after ``fmi2Error``, so a master stays cached after a failed
        or diverged run. If a run on a reused master raises, it is repeated once on a fresh
        master, so a stale instance can never turn a valid run into an error; an error on a
        fresh master is the run's own (e.g. an invalid parameter value).
        """
        key = _structure_key(sc)
        masters = _masters()
        reused = key in masters
        try:
            return self._run_on(self._master(key, sc), sc), reused
        except Exception:
            _discard(key)
            if not reused:
                raise
        return self._run_on(self._master(key, sc), sc), False

    @staticmethod
    def _master(key: str, sc: Any) -> Any:
        from cosim.master import Master

        masters = _masters()
        if key in masters:
            masters.move_to_end(key)
        else:
            while len(masters) >= MAX_CACHED_MASTERS:
                _discard(next(iter(masters)))
            masters[key] = Master(sc.system)
        return masters[key]

    @staticmethod
    def _run_on(master: Any, sc: Any) -> Any:
        sim = sc.simulation
        return master.run(
            sim.stop_time,
            sim.step_size,
            sim.output_interval,
            start_time=sim.start_time,
            algorithm=sim.algorithm,
            parameters={c.name: c.parameters for c in sc.system.components},
            progress=False,
            description=sc.name,
            loop=sim.loop,
        )
