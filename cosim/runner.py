"""Running scenarios: one co-simulation, the Remark-4 weight search, the gain-matched PD.

:func:`run_scenario` runs a :class:`~cosim.scenario.Scenario` of any kind, computes its
metrics and (with ``out_dir``) writes ``<out_dir>/<name>.csv`` and ``<out_dir>/<name>.json``.
A diverged run is written like any other, marked ``"diverged": true`` with the time and reason.

Nothing is lost and nothing complete is replaced by something incomplete: a co-simulation
streams its rows into temporary files beside the targets (its memory does not grow with the
horizon) and renames them into place when it ends, completed or diverged. An interrupted run
(Ctrl-C, SIGTERM) renames them beside the complete ones instead, as ``<name>.partial.csv`` and
``<name>.partial.json`` (marked ``"partial": true``), so the last complete result of the same
name survives; a later complete run removes the partial files it supersedes. So does a run that
an error in the master's own work stops part-way (a closed stderr pipe under the progress bar),
marked ``"error": "<reason>"``. A run that fails before its first step (an FMU rejects a
parameter) writes nothing.
"""

from __future__ import annotations

import datetime as _dt
import math
import time as _time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fmu_controller.weight_search import admissible_w2

from .errors import ScenarioError, SimulationError
from .master import Master, RunOutcome, Sink
from .metrics import MetricsAccumulator, columns, compute_metrics
from .results import (
    CsvWriter,
    ResultFiles,
    fmu_info,
    format_metadata,
    partial_path,
    versions,
)
from .scenario import Scenario, format_overrides, load_scenario
from .sources import Constant
from .system import Component, Connection, System


@dataclass
class RunRecord:
    """A finished scenario run: outcome, metrics, files written and kind-specific extras."""

    scenario: Scenario
    outcome: RunOutcome
    metrics: dict[str, Any]
    csv: Path | None = None
    json: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)

    @property
    def failed(self) -> bool:
        """True when the run failed before its first step (nothing was written)."""
        return bool(self.extra.get("failed"))

    @property
    def partial(self) -> bool:
        """True when the run stopped before its end without diverging (interrupted, or an
        error in the master's own work)."""
        return self.outcome.interrupted or self.outcome.error or bool(self.extra.get("interrupted"))


def _metadata(
    scenario: Scenario, outcome: RunOutcome, metrics: Mapping[str, Any], names: list[str]
) -> dict:
    system = scenario.system
    return {
        "scenario": scenario.name,
        "description": scenario.description,
        "kind": scenario.kind,
        "file": str(scenario.path) if scenario.path else None,
        "overrides": scenario.overrides,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "seed": scenario.simulation.seed,
        "simulation": outcome.settings,
        "diverged": outcome.diverged,
        "interrupted": outcome.interrupted,
        "diverged_at": outcome.diverged_at,
        "reason": outcome.reason,
        "steps": outcome.steps,
        "wall_time_s": outcome.wall_time,
        "init_time_s": outcome.init_time,
        "us_per_step": outcome.us_per_step,
        "components": {
            c.name: {**fmu_info(c.fmu), "parameters": c.parameters} for c in system.components
        },
        "sources": {name: s.settings() for name, s in system.sources.items()},
        "connections": {c.end: c.start for c in system.connections},
        "columns": names,
        "bounds": dict(system.bounds),
        "report": scenario.report,
        "metrics": dict(metrics),
        "messages": outcome.messages[-50:],
        "versions": versions(),
    }


def outcome_metrics(scenario: Scenario, outcome: RunOutcome) -> dict[str, Any]:
    """The metrics of one co-simulation run: tracking errors etc. plus divergence and timing."""
    return _with_run_facts(compute_metrics(outcome.result, scenario.metrics), outcome)


def _with_run_facts(metrics: dict[str, Any], outcome: RunOutcome) -> dict[str, Any]:
    metrics.update(
        diverged=outcome.diverged,
        diverged_at=outcome.diverged_at,
        wall_time_s=outcome.wall_time,
        us_per_step=outcome.us_per_step,
        steps=outcome.steps,
    )
    return metrics


def _files(out_dir: Path, name: str) -> tuple[Path, Path]:
    return Path(out_dir) / f"{name}.csv", Path(out_dir) / f"{name}.json"


def _commit(record: RunRecord, files: ResultFiles, out_dir: Path, names: list[str]) -> RunRecord:
    """Add the metadata file, rename the run's files into place, note them in ``record``.

    A partial run's files go beside the complete ones (``<name>.partial.csv``, ``.json``).
    """
    paths = _files(out_dir, record.scenario.name)
    meta = _metadata(record.scenario, record.outcome, record.metrics, names)
    interrupted = record.partial and not record.outcome.error
    meta.update(record.extra, interrupted=interrupted, partial=record.partial)
    if record.outcome.error:
        meta["error"] = record.outcome.reason
    files.write_text(paths[1], format_metadata(meta))
    record.files = files.commit(partial=record.partial)
    record.csv, record.json = (partial_path(p) if record.partial else p for p in paths)
    return record


def _finish(
    scenario: Scenario,
    outcome: RunOutcome,
    out_dir: Path | None,
    extra: dict[str, Any],
    files: ResultFiles | None = None,
    metrics: dict[str, Any] | None = None,
) -> RunRecord:
    """The record of a run kept in memory (``outcome.result``), written if ``out_dir``."""
    if metrics is None:
        metrics = outcome_metrics(scenario, outcome)
    record = RunRecord(scenario, outcome, metrics, extra=extra)
    if out_dir is None:
        return record
    names = list(outcome.result.dtype.names or ())
    with files or ResultFiles() as pending:
        rows = outcome.result.view(np.float64).reshape(len(outcome.result), len(names))
        CsvWriter(pending.open(_files(out_dir, scenario.name)[0]), names).append(rows)
        return _commit(record, pending, out_dir, names)


def run_scenario(
    scenario: Scenario,
    out_dir: Path | None = None,
    *,
    progress: bool | None = None,
    keep_failures: bool = False,
    keep_result: bool | None = None,
) -> RunRecord:
    """Run a scenario of any kind and write its result files into ``out_dir`` (if given).

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    out_dir : Path, optional
        Folder for ``<name>.csv`` and ``<name>.json`` (replaced only once the run has started).
    progress : bool, optional
        Progress bar (default: when stderr is a terminal).
    keep_failures : bool
        An FMU that fails at initialization (e.g. rejects a parameter) raises
        :class:`~cosim.errors.SimulationError` and nothing is written. With ``keep_failures``
        the failure is returned as a record instead (``record.failed``, no files; the demo
        counts it as an error of the demo).
    keep_result : bool, optional
        Keep the recorded rows in ``record.outcome.result`` (default: when there is no
        ``out_dir``). Otherwise they stream through the metrics (and into the CSV) in chunks
        and memory does not grow with the horizon.
    """
    keep = out_dir is None if keep_result is None else keep_result
    if scenario.kind == "weight_search":
        return _weight_search(scenario, out_dir, progress)
    if scenario.kind == "matched_pd":
        return _matched_pd(scenario, out_dir, progress, keep_failures, keep)
    return _stream(scenario, out_dir, progress, keep_failures, keep, {})


def _stream(
    scenario: Scenario,
    out_dir: Path | None,
    progress: bool | None,
    keep_failures: bool,
    keep_result: bool,
    extra: dict[str, Any],
) -> RunRecord:
    """One co-simulation whose rows stream into the metrics and (with ``out_dir``) the CSV."""
    sim = scenario.simulation
    files = ResultFiles()
    with files, Master(scenario.system) as master:
        names = ["time", *master.signal_names]
        accumulator = MetricsAccumulator(names, scenario.metrics)
        csv_path = _files(out_dir, scenario.name)[0] if out_dir is not None else None
        writer = CsvWriter(files.open(csv_path), names) if csv_path is not None else None

        def sink(rows: np.ndarray) -> None:
            accumulator.update(rows)
            if writer is not None:
                writer.append(rows)

        try:
            outcome = _run_once(
                master,
                sim,
                sim.output_interval,
                progress=progress,
                description=scenario.name,
                sink=None if keep_result else sink,
            )
        except SimulationError as error:  # before the first step: nothing is written
            files.discard()
            if not keep_failures:
                raise
            failed = _failed(master, sim, str(error))
            metrics = {**outcome_metrics(scenario, failed), "failed": True, "reason": str(error)}
            return RunRecord(scenario, failed, metrics, extra={**extra, "failed": True})
        kept = out_dir is not None or keep_result  # a sweep's metrics need no figure
        fine = _record_every_step(master, scenario, outcome) if kept else None
        if keep_result:
            sink(outcome.result.view(np.float64).reshape(len(outcome.result), len(names)))
        # the metrics are the run's own (at its output interval, as in a sweep's row), also
        # when the rows of a diverged run are re-recorded at every step for its figure
        metrics = _with_run_facts(accumulator.metrics(), outcome)
        if fine is not None:
            files.discard()
            every_step = {**extra, "recorded_every_step": True}
            return _finish(scenario, fine, out_dir, every_step, metrics=metrics)
        record = RunRecord(scenario, outcome, metrics, extra=dict(extra))
        if out_dir is None:
            return record
        return _commit(record, files, out_dir, names)


def _run_once(
    master: Master,
    sim: Any,
    output_interval: float,
    *,
    progress: bool | None,
    description: str,
    sink: Sink | None = None,
) -> RunOutcome:
    """``master.run`` over the scenario's ``[simulation]`` (horizon, step, algorithm)."""
    return master.run(
        sim.stop_time,
        sim.step_size,
        output_interval,
        start_time=sim.start_time,
        algorithm=sim.algorithm,
        progress=progress,
        description=description,
        sink=sink,
        loop=sim.loop,
    )


FINE_RECORD_ROWS = 200_000
"""At most this many steps are re-run and recorded one by one for a diverged run's figure."""


def _record_every_step(
    master: Master, scenario: Scenario, outcome: RunOutcome
) -> RunOutcome | None:
    """Re-run a diverged run up to its divergence, recording every communication step.

    A run that diverges early leaves only a few rows at the output interval (0.1 s), too few
    to see how it diverges. The co-simulation is deterministic (seeded noise, fixed step), so
    the same run repeated over ``[t0, diverged_at]`` with the output interval equal to the step
    reproduces it exactly, with every step recorded. Runs that diverge after more than
    :data:`FINE_RECORD_ROWS` steps keep their coarse record (None is returned), and so does a
    run whose re-run is interrupted.
    """
    sim = scenario.simulation
    if not outcome.diverged or outcome.diverged_at is None:
        return None
    steps = (outcome.diverged_at - sim.start_time) / sim.step_size
    if sim.output_interval <= sim.step_size or steps > FINE_RECORD_ROWS:
        return None
    fine = _run_once(
        master, sim, sim.step_size, progress=False, description=f"{scenario.name} (every step)"
    )
    fine.wall_time = outcome.wall_time  # the figure's re-run is not the run's cost
    return None if fine.interrupted else fine


def _failed(master: Master, sim: Any, reason: str) -> RunOutcome:
    """The outcome of a run that failed before its first step: no rows."""
    dtype = np.dtype([("time", np.float64)] + [(n, np.float64) for n in master.signal_names])
    return RunOutcome(
        result=np.empty(0, dtype=dtype),
        diverged=True,
        diverged_at=sim.start_time,
        reason=reason,
        steps=0,
        wall_time=0.0,
        init_time=0.0,
        messages=list(master.messages),
        settings={"stop_time": sim.stop_time, "step_size": sim.step_size},
    )


def _matrix(result: np.ndarray, signal: str, n: int) -> list[list[float]]:
    """The last recorded value of ``signal[i,j]`` as an n×n nested list."""
    rows = range(1, n + 1)
    return [[float(result[f"{signal}[{i},{j}]"][-1]) for j in rows] for i in rows]


def _window_error(result: np.ndarray, signal: str) -> float:
    """RMS of the identification error ‖Δ‖ over a window (Remark 4's decrease test)."""
    cols = columns(result, signal)
    if not cols:
        raise ScenarioError("record.signals", f"the weight search needs {signal} recorded")
    values = result[cols[0]]
    return float(np.sqrt(np.mean(values**2))) if np.isfinite(values).all() else math.inf


def _weight_search(scenario: Scenario, out_dir: Path | None, progress: bool | None) -> RunRecord:
    """Remark 4: identify over windows of T0, restart from the final weights while ‖Δ‖ falls.

    The paper's test ``‖Δ(T0)‖ < ‖Δ(0)‖`` is degenerate when x̂(0) = x(0) (Δ(0) = 0), so a
    window's error is the RMS of ‖Δ‖ over it; the weights at the end of window k become the
    initial weights of window k + 1 while that RMS decreases. Every window restarts the plant
    and the identifier at t0 (instances are reused through ``fmi2Reset``); its projection ball
    (16) is centred on its own W2⁰. End weights with ``‖W2(T0)‖_F ≤ r`` are not admissible as
    a centre and are projected into the admissible set first (:func:`admissible_w2`).
    """
    ws = scenario.weight_search
    sim = scenario.simulation
    ctrl = ws["controller"]
    rng = np.random.default_rng(scenario.simulation.seed)
    params = scenario.system.component(ctrl).parameters
    history: list[dict[str, Any]] = []
    wall = 0.0
    with Master(scenario.system) as master:
        variables = master.slaves[ctrl].variables
        n = sum(1 for v in variables if v.startswith("x_hat["))
        r = float(params.get("r", variables["r"].start if "r" in variables else 0.0))
        if ws["init"] == "parameters":
            w1 = np.array(params.get("W1_0", _start_matrix(variables, "W1_0", n)), dtype=float)
            w2 = np.array(params.get("W2_0", _start_matrix(variables, "W2_0", n)), dtype=float)
        else:
            w1 = ws["scale"] * rng.standard_normal((n, n))
            w2 = ws["scale"] * rng.standard_normal((n, n))
            while np.linalg.norm(w2) <= 1.2 * r or abs(np.linalg.det(w2)) < 1e-3:
                w2 = ws["scale"] * rng.standard_normal((n, n))
        best: dict[str, Any] | None = None
        outcome = None
        best_outcome = None
        projected: float | None = None
        stop = f"the {ws['loops']} windows ran"
        for loop in range(ws["loops"]):
            outcome = master.run(
                ws["window"],
                sim.step_size,
                sim.output_interval,
                start_time=sim.start_time,
                algorithm=sim.algorithm,  # type: ignore[arg-type]
                parameters={ctrl: {"W1_0": w1.tolist(), "W2_0": w2.tolist()}},
                loop=sim.loop,  # type: ignore[arg-type]
                progress=progress,
                description=f"{scenario.name} window {loop + 1}",
            )
            wall += outcome.wall_time
            error = (
                math.inf
                if outcome.diverged
                else _window_error(outcome.result, f"{ctrl}.identification_error")
            )
            entry = {
                "loop": loop + 1,
                "W1_0": w1.tolist(),
                "W2_0": w2.tolist(),
                "rms_error": error,
                "dead_zone_fraction": _dead_zone_fraction(outcome.result, ctrl),
                "diverged_at": outcome.diverged_at,
                "reason": outcome.reason,
            }
            if projected is not None:
                entry["projected_from_norm"] = projected
            history.append(entry)
            if outcome.interrupted:  # Ctrl-C ends the search, not only this window
                stop = f"interrupted in window {loop + 1}"
                best, best_outcome = best or entry, best_outcome or outcome
                break
            if best is not None and not error < best["rms_error"]:
                stop = f"window {loop + 1}'s RMS ‖Δ‖ did not decrease"
                break
            best, best_outcome = entry, outcome
            if outcome.diverged:
                stop = f"window {loop + 1} diverged"
                break
            w1 = np.array(_matrix(outcome.result, f"{ctrl}.w1", n))
            w2, projected = admissible_w2(np.array(_matrix(outcome.result, f"{ctrl}.w2", n)), r)
    assert best is not None
    assert best_outcome is not None
    best_outcome.wall_time = wall
    extra = {
        "weight_search": {
            "windows": history,
            "accepted_W1_0": best["W1_0"],
            "accepted_W2_0": best["W2_0"],
            "accepted_loop": best["loop"],
            "stop_reason": stop,
            "window": ws["window"],
        },
        "interrupted": bool(outcome and outcome.interrupted),
    }
    files = ResultFiles()
    if out_dir is not None:
        snippet = Path(out_dir) / f"{scenario.name}_weights.toml"
        files.write_text(
            snippet,
            f"# initial weights found by the Remark-4 search ({scenario.name})\n"
            f"[components.{ctrl}.parameters]\n"
            f"W1_0 = {best['W1_0']!r}\nW2_0 = {best['W2_0']!r}\n",
        )
        extra["weights_file"] = str(partial_path(snippet) if extra["interrupted"] else snippet)
    return _finish(scenario, best_outcome, out_dir, extra, files)


def _dead_zone_fraction(result: np.ndarray, ctrl: str) -> float:
    """Fraction of the recorded samples with the dead zone (17) active (learning stopped)."""
    cols = columns(result, f"{ctrl}.dead_zone_active")
    return float(np.mean(result[cols[0]] > 0.5)) if cols and len(result) else math.nan


def _start_matrix(variables: Mapping[str, Any], name: str, n: int) -> list[list[float]]:
    return [
        [float(variables[f"{name}[{i},{j}]"].start) for j in range(1, n + 1)]
        for i in range(1, n + 1)
    ]


def effective_gains(
    scenario: Scenario,
    probe: list[float],
    delta: float,
    controller: str = "controller",
    plant: str = "plant",
) -> tuple[np.ndarray, np.ndarray]:
    """Effective linear gains ``Kp = −∂u/∂θ``, ``Kd = −∂u/∂θ̇`` of a controller FMU, learning off.

    The controller of ``scenario`` runs alone for one step, wired as in the scenario, but with
    every input that came from the plant replaced by a constant: θ = ``probe`` (+ δ), θ̇ = 0
    (+ δ), θ̈ = 0; the other sources (the reference) are evaluated at t0. Central differences of
    step ``delta`` give the gains. The identifier starts with x̂ = x and W = W⁰ and learning is
    off, so these are the gains of the control law (39)-(40) (with its outer loop at velocity
    level) linearised at the probe: the gains a PD needs to react to a small tracking error in
    the same way.
    """
    system = scenario.system
    comp = system.component(controller)
    n = len(probe)
    params = {**comp.parameters, "learning": False}
    h = scenario.simulation.step_size
    links = [c for c in system.connections if c.end.startswith(f"{controller}.")]
    plant_vars = sorted(
        {c.start.split(".", 1)[1].split("[")[0] for c in links if c.start.startswith(plant + ".")}
    )

    def u_at(values: dict[str, np.ndarray]) -> np.ndarray:
        sources = {k: v for k, v in system.sources.items()}
        for var in plant_vars:
            sources[f"probe_{var}"] = Constant(tuple(values.get(var, np.zeros(n))))
        connections = []
        for c in links:
            element, variable = c.start.split(".", 1)
            if element == plant:
                base, _, index = variable.partition("[")
                start = f"probe_{base}.value" + (f"[{index}" if index else "")
                connections.append(Connection(start, c.end))
            elif element in sources:
                connections.append(c)
        probe_system = System(
            [Component(controller, comp.fmu, params)],
            connections,
            sources,
            outputs=[f"{controller}.u"],
        )
        with Master(probe_system) as master:
            out = master.run(
                scenario.simulation.start_time + h,
                h,
                progress=False,
                start_time=scenario.simulation.start_time,
            ).result
        return np.array([out[f"{controller}.u[{i}]"][-1] for i in range(1, n + 1)])

    theta0 = np.asarray(probe, dtype=float)
    kp = np.zeros((n, n))
    kd = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = delta
        plus = u_at({"theta": theta0 + e})
        minus = u_at({"theta": theta0 - e})
        kp[:, j] = -(plus - minus) / (2 * delta)
        plus = u_at({"theta": theta0, "dtheta": e})
        minus = u_at({"theta": theta0, "dtheta": -e})
        kd[:, j] = -(plus - minus) / (2 * delta)
    return kp, kd


def _symmetric_eigenvalues(gain: np.ndarray) -> list[float]:
    """Eigenvalues of the symmetric part of a gain (all ≥ 0 for a PD gain in the usual sense)."""
    return np.linalg.eigvalsh(0.5 * (gain + gain.T)).tolist()


def _matched_pd(
    scenario: Scenario,
    out_dir: Path | None,
    progress: bool | None,
    keep_failures: bool,
    keep_result: bool,
) -> RunRecord:
    """PD whose gains are the effective linear gains of a neurocontroller scenario."""
    mp = scenario.matched_pd
    dist = scenario.system.component(mp["controller"]).fmu.parent
    reference = load_scenario(mp["reference"], dist=dist)
    kp, kd = effective_gains(reference, mp["probe"], mp["delta"], controller=mp["controller"])
    # The linearised gains may be indefinite: request them explicitly as a linear law.
    system = scenario.system.with_parameters(
        {mp["controller"]: {"kp": kp.tolist(), "kd": kd.tolist(), "pd_any_gains": True}}
    )
    extra: dict[str, Any] = {
        "matched_pd": {
            "reference": mp["reference"],
            "kp": kp.tolist(),
            "kd": kd.tolist(),
            "kp_eigenvalues": _symmetric_eigenvalues(kp),
            "kd_eigenvalues": _symmetric_eigenvalues(kd),
        }
    }
    run = replace(scenario, system=system)
    return _stream(run, out_dir, progress, keep_failures, keep_result, extra)


def scenario_metrics(scenario: str, parameters: Mapping[str, Any]) -> dict[str, Any]:
    """Run a named scenario with ``{"plant.D": 2, ...}`` overrides and return its metrics.

    A picklable runner for sweeps (``runner(scenario, parameters) -> metrics``).
    """
    overrides = format_overrides(parameters)
    started = _time.perf_counter()
    record = run_scenario(
        load_scenario(scenario, overrides), None, progress=False, keep_result=False
    )
    metrics = dict(record.metrics)
    metrics.setdefault("wall_time_s", _time.perf_counter() - started)
    return metrics
