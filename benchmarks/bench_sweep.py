"""Sweep throughput: runs/s on 1 and 2 local Dask workers, scaling, overhead against a bare loop.

One campaign (the PD scenario of Figs 2-3 over 8 disturbance amplitudes, each run a ~1 s
co-simulation) is executed, in one process run:

- *bare loop*: ``run_scenario(load_scenario(...))`` per run, what a user would write (fresh FMU
  instances every run) — the baseline;
- *serial engine*: :func:`cosim.sweep.run_campaign` in-process (results table, reused
  instances);
- *Dask, 1 worker* and *Dask, 2 workers*: the same campaign on a local cluster of worker
  processes (cluster start-up timed separately; FMU shipping, unpacking and first
  instantiation on each worker included).

Printed: runs/s of each, the scaling efficiency ``(T1 / T2) / 2`` (target ≥ 0.8) and the per-run
overhead of the Dask path ``(T1 − T_bare) / T_bare`` (target < 10%), and against the serial
engine (which reuses instances too, so the difference is Dask's own cost). The machine is
shared, so the load average and each run's own time on the workers are printed as well: a run
that takes longer on 2 workers than on 1 means the workers did not each get a core.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any

RUNS = 8
STOP_TIME = 60.0
ROUNDS = 3


def _build(folder: Path) -> Path:
    from fmu_controller.build import build_controller_fmu
    from plant_models.build import build_plant_fmu

    build_plant_fmu(folder)
    build_controller_fmu(folder, n=2)
    return folder


def _campaign(output: Path):
    from cosim.sweep.campaign import parse_campaign

    return parse_campaign(
        {
            "campaign": {"name": "bench", "scenario": "pd_b", "output": str(output)},
            "base": {"simulation.stop_time": STOP_TIME, "plant.t_change": STOP_TIME / 2},
            "grid": {"plant.D": [0.5 * i for i in range(RUNS)]},
        }
    )


def main() -> None:
    """Measure and print the sweep figures."""
    from cosim.runner import run_scenario
    from cosim.scenario import format_overrides, load_scenario
    from cosim.sweep import DaskExecutor, dask_client, run_campaign
    from cosim.sweep.runs import expand_runs
    from cosim.sweep.scenario_runner import ScenarioRunner
    from cosim.sweep.shipping import clear_process_cache

    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp, contextlib.ExitStack() as stack:
        root = Path(tmp)
        dist = _build(root / "dist")
        specs = expand_runs(_campaign(root / "x.parquet"))
        runner = ScenarioRunner.for_campaign(_campaign(root / "x.parquet"), dist)
        clients: dict[int, Any] = {}
        startup: dict[int | str, float] = {}
        for workers in (1, 2):
            start = time.perf_counter()
            clients[workers] = stack.enter_context(dask_client(workers=workers))
            clients[workers].wait_for_workers(workers)
            startup[workers] = time.perf_counter() - start
        best = {"bare": math.inf, "serial": math.inf, 1: math.inf, 2: math.inf}
        per_run_on_worker: dict[int, float] = {}
        cpu_on_worker: dict[int, float] = {}
        for round_ in range(ROUNDS):  # interleaved rounds, best of each: the machine is shared
            start = time.perf_counter()
            for spec in specs:
                overrides = format_overrides(spec.parameters)
                scenario = load_scenario(spec.scenario, overrides, dist=dist)
                run_scenario(scenario, None, progress=False)
            best["bare"] = min(best["bare"], time.perf_counter() - start)
            result = run_campaign(_campaign(root / f"serial{round_}.parquet"), runner)
            best["serial"] = min(best["serial"], result.wall_time_s)
            clear_process_cache()
            for workers, client in clients.items():
                # a fresh cluster state per round would re-ship the FMUs; the first round
                # includes shipping, unpacking and the first instantiation on every worker
                result = run_campaign(
                    _campaign(root / f"dask{workers}-{round_}.parquet"),
                    runner,
                    executor=DaskExecutor(client),
                )
                if not result.complete or result.counts()["error"]:
                    raise RuntimeError(f"benchmark campaign failed: {result.counts()}")
                if result.wall_time_s < best[workers]:
                    best[workers] = result.wall_time_s
                    runs = [row["wall_time_s"] for row in result.rows]
                    cpus = [row["cpu_time_s"] for row in result.rows]
                    per_run_on_worker[workers] = sum(runs) / len(runs)
                    cpu_on_worker[workers] = sum(cpus) / len(cpus)
                if round_ == 0:
                    startup[f"first{workers}"] = result.wall_time_s

    bare, serial = best["bare"], best["serial"]
    timings = {w: (startup[w], best[w]) for w in (1, 2)}
    per_run = bare / RUNS
    t1, t2 = timings[1][1], timings[2][1]
    print(
        f"campaign: {RUNS} runs of pd_b, {STOP_TIME:g} s simulated each (~{per_run:.2f} s/run), "
        f"best of {ROUNDS} interleaved rounds"
    )
    print(f"load average (1 min) {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"bare loop (fresh instances)  {RUNS / bare:6.2f} runs/s   {bare:6.2f} s")
    print(f"serial engine (reuse)        {RUNS / serial:6.2f} runs/s   {serial:6.2f} s")
    for workers, (start_s, wall) in timings.items():
        print(
            f"Dask, {workers} worker{'s' if workers > 1 else ' '}             "
            f"{RUNS / wall:6.2f} runs/s   {wall:6.2f} s  (cluster start {start_s:.2f} s, "
            f"mean run on a worker {per_run_on_worker[workers]:.2f} s wall, "
            f"{cpu_on_worker[workers]:.2f} s CPU)"
        )
    print(f"scaling efficiency 2 workers: {(t1 / t2) / 2:.2f}  (target >= 0.8)")
    print(
        "  a run's own time on a worker, 2 vs 1 workers: "
        f"{per_run_on_worker[2] / per_run_on_worker[1]:.2f}x (> 1: the workers did not get a "
        "core each; the load average above counts the other users of the machine)"
    )
    print(
        f"Dask path overhead per run vs bare loop: {100 * (t1 - bare) / bare:+.1f}%  "
        f"({1e3 * (t1 - bare) / RUNS:+.0f} ms/run; target < 10%)"
    )
    print(
        f"Dask path overhead per run vs the serial engine (both reuse instances): "
        f"{100 * (t1 - serial) / serial:+.1f}%  ({1e3 * (t1 - serial) / RUNS:+.0f} ms/run)"
    )
    print(f"serial engine vs bare loop: {100 * (serial - bare) / bare:+.1f}%")
    print(
        "first round incl. FMU shipping + first instantiation: "
        f"1 worker {startup['first1']:.2f} s, 2 workers {startup['first2']:.2f} s"
    )


if __name__ == "__main__":
    main()
