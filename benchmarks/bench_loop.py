"""The stepping loop: our master's C loop and Python loop against ecos (ecospy), same FMUs.

The closed loop is ``velocity_d`` (the velocity-preset ``NeuroControllerNative.fmu``, the robot
``TwoLinkRobot.fmu`` and the reference, 1 ms) and, with ``--arm``, ``ur5_exact`` (the n = 6
native controller and the UR5 plant). Every engine runs the same three FMUs: ecos gets the
system as the SSP export has it (the reference as ``ReferenceTrajectory.fmu``, the scenario's
parameters), our master runs the scenario, whose Python reference source its C loop computes
with the same FMU. Measured in one run, in interleaved rounds (best of each kept):

- **ecos**: ``EcosSimulation.step(N)`` (ecos's C++ loop, a Jacobi master), no observer;
- **C loop**: ``Master.run(loop="fast")`` in Jacobi, the same work (its end state is ecos's),
  recording every 0.1 s, divergence check included; and in the scenario's Gauss–Seidel;
- **Python loop**: ``Master.run(loop="python")``, Jacobi;
- **FMUs' own cost**: the C loop's timing build times every FMU call (set, doStep, get) per
  FMU; the cost of the timer itself, measured on an empty call, is taken off.

- **a campaign**: 16 runs of ``velocity_d`` (20 s each) on 2 Dask workers, in runs per minute,
  with ``simulation.loop = "python"`` (before) and the C loop (after).

Usage: ``python -m benchmarks loop`` (20 s of simulated time, 3 rounds, about two minutes);
``python benchmarks/bench_loop.py --arm`` adds the 6-joint arm (builds its FMUs, about two
minutes more).
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

DEFAULT_STOP_TIME = 20.0
NATIVE = "components.controller.fmu='NeuroControllerNative.fmu'"


def _load_tbb() -> None:
    """ecospy's library needs ``libtbb.so.12``: the ``tbb`` wheel's, loaded globally."""
    library = Path(sys.prefix) / "lib" / "libtbb.so.12"
    if library.is_file():
        ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)


def _ecos_structure(scenario: Any, dist: Path) -> tuple[Any, dict[str, Any], list[str]]:
    """The scenario as ecos runs it: models, connections, the parameter set, end-state names."""
    from ecospy import EcosSimulationStructure

    from cosim.master import Master, _flatten_parameter, _typed
    from cosim.ssp import sources_as_fmus

    system = sources_as_fmus(scenario.system, dist)
    structure = EcosSimulationStructure()
    parameters: dict[str, Any] = {}
    with Master(system) as master:  # its plan expands the vector connections
        for component in system.components:
            structure.add_model(component.name, str(component.fmu))
            variables = master.slaves[component.name].variables
            for name, value in component.parameters.items():
                for flat, item in _flatten_parameter(name, value, variables).items():
                    kind = variables[flat].type
                    parameters[f"{component.name}::{flat}"] = _typed(kind, item, flat)
        for end, start in master.connections.items():
            structure.make_real_connection(start.replace(".", "::", 1), end.replace(".", "::", 1))
    structure.add_parameter_set("scenario", parameters)
    state = [f"plant::theta[{i}]" for i in range(1, _joints(scenario) + 1)]
    return structure, parameters, state


def _joints(scenario: Any) -> int:
    return sum(1 for name in scenario.system.sources["reference"].names if name[:6] == "theta[")


def _ecos(structure: Any, h: float, steps: int, state: list[str]) -> tuple[float, np.ndarray]:
    """µs per step of ecos's own loop and the end state θ."""
    from ecospy import EcosSimulation

    with EcosSimulation(structure=structure, step_size=h) as sim:
        sim.init(parameter_set="scenario")
        started = time.perf_counter()
        sim.step(steps)
        elapsed = time.perf_counter() - started
        end = np.array([sim.get_real(name) for name in state])
        sim.terminate()
    return 1e6 * elapsed / steps, end


def _ours(
    master: Any, scenario: Any, loop: str, algorithm: str, stop_time: float
) -> tuple[float, np.ndarray]:
    """µs per step of our master's stepping loop and the end state θ."""
    sim = scenario.simulation
    outcome = master.run(
        stop_time,
        sim.step_size,
        sim.output_interval,
        algorithm=algorithm,
        progress=False,
        loop=loop,
    )
    assert outcome.settings["loop"] == loop, outcome.settings.get("loop_note")
    if outcome.diverged:
        print(f"  ({loop} loop: stopped at {outcome.diverged_at}: {outcome.reason})")
    theta = [f"plant.theta[{i}]" for i in range(1, _joints(scenario) + 1)]
    return outcome.us_per_step, np.array([outcome.result[name][-1] for name in theta])


def _fmu_costs(master: Any, scenario: Any, stop_time: float) -> tuple[dict[str, float], float]:
    """µs per step inside each FMU's calls, timed by the C loop's timing build, and that
    run's µs per step; both without the timers' own cost (measured on an empty call)."""
    from cosim import fast_loop

    product = fast_loop.build_library()
    library = fast_loop.load_library(fast_loop.build_library(timing=True))
    library.neurofmu_loop_call_seconds.restype = ctypes.c_double
    library.neurofmu_loop_call_seconds.argtypes = [ctypes.c_size_t]
    library.neurofmu_loop_call_count.restype = ctypes.c_longlong
    library.neurofmu_loop_call_count.argtypes = [ctypes.c_size_t]
    inside, whole = ctypes.c_double(), ctypes.c_double()
    try:
        library.neurofmu_loop_timing_overhead(ctypes.byref(inside), ctypes.byref(whole))
        sim = scenario.simulation
        outcome = master.run(
            stop_time, sim.step_size, sim.output_interval, progress=False, loop="fast"
        )
        names = [*master.system.order, *master.system.sources]
        costs, calls = {}, 0
        for slot, name in enumerate(names):
            seconds = library.neurofmu_loop_call_seconds(slot)
            count = library.neurofmu_loop_call_count(slot)
            costs[name] = 1e6 * (seconds - count * inside.value) / outcome.steps
            calls += count
    finally:
        fast_loop.load_library(product)
    return costs, outcome.us_per_step - 1e6 * calls * whole.value / outcome.steps


def _measure(label: str, scenario: Any, dist: Path, stop_time: float, repeats: int) -> None:
    from cosim.master import Master

    h = scenario.simulation.step_size
    steps = round(stop_time / h)
    structure, _parameters, state = _ecos_structure(scenario, dist)
    ours = {  # ecos's master is a Jacobi one: ours in Jacobi does exactly its work
        "C loop, Jacobi": ("fast", "jacobi"),
        "Python loop, Jacobi": ("python", "jacobi"),
        "C loop, Gauss–Seidel": ("fast", "gauss-seidel"),
    }
    best = dict.fromkeys(["ecos", *ours], np.inf)
    ends: dict[str, np.ndarray] = {}
    with Master(scenario.system) as master:
        for _ in range(max(1, repeats)):  # interleaved, so load changes hit every engine
            cost, ends["ecos"] = _ecos(structure, h, steps, state)
            best["ecos"] = min(best["ecos"], cost)
            for name, (loop, algorithm) in ours.items():
                cost, ends[name] = _ours(master, scenario, loop, algorithm, stop_time)
                best[name] = min(best[name], cost)
        own, timed_total = _fmu_costs(master, scenario, stop_time)
    structure.free()
    ecos = best["ecos"]
    print(f"\n{label}: h = {h * 1e3:g} ms, {steps} steps, best of {max(1, repeats)} rounds")
    print("| engine | µs per step | ratio to ecos |")
    print("|---|---|---|")
    print(f"| ecospy (ecos, C++ loop, Jacobi) | {ecos:.2f} | 1.00 |")
    for name in ours:
        print(f"| our master, {name} | {best[name]:.2f} | {best[name] / ecos:.2f} |")
    inside = sum(own.values())
    parts = ", ".join(f"{name} {cost:.2f}" for name, cost in own.items())
    print(f"timing build (Gauss–Seidel), timers' cost taken off: {timed_total:.2f} µs/step,")
    print(f"of which in the FMUs' calls: {parts} (sum {inside:.2f})")
    print(f"C loop / FMUs' own cost: {timed_total / inside:.2f} (target <= 1.5; in the timing run)")
    print(f"C loop / ecos: {best['C loop, Jacobi'] / ecos:.2f} (target <= 1.0)")
    jacobi = ends["C loop, Jacobi"]
    same = jacobi.tobytes() == ends["Python loop, Jacobi"].tobytes()
    gap = np.max(np.abs(ends["ecos"] - jacobi))
    print(f"end state θ: C loop = Python loop bit for bit: {same}; |ecos − ours| = {gap:.3g} rad")


def _sweep(dist: Path, folder: Path, runs: int, stop_time: float) -> None:
    """Runs per minute of one Monte-Carlo-style campaign on 2 Dask workers, per loop."""
    from cosim.sweep import DaskExecutor, dask_client, run_campaign
    from cosim.sweep.campaign import parse_campaign
    from cosim.sweep.scenario_runner import ScenarioRunner

    def campaign(loop: str, round_: int) -> Any:
        return parse_campaign(
            {
                "campaign": {
                    "name": f"bench-{loop}",
                    "scenario": "velocity_d",
                    "output": str(folder / f"{loop}-{round_}.parquet"),
                },
                "base": {
                    "simulation.stop_time": stop_time,
                    "simulation.loop": loop,
                    "components.controller.fmu": "NeuroControllerNative.fmu",
                },
                "grid": {"plant.D": [1.0 + 0.25 * i for i in range(runs)]},
            }
        )

    best = {"python": np.inf, "fast": np.inf}
    with dask_client(workers=2) as client:
        client.wait_for_workers(2)
        for round_ in range(2):  # interleaved; the first round ships the FMUs to the workers
            for loop in ("python", "fast"):
                plan = campaign(loop, round_)
                runner = ScenarioRunner.for_campaign(plan, dist)
                result = run_campaign(plan, runner, executor=DaskExecutor(client))
                if not result.complete or result.counts()["error"]:
                    raise RuntimeError(f"benchmark campaign failed: {result.counts()}")
                best[loop] = min(best[loop], result.wall_time_s)
    print(f"\ncampaign: {runs} runs of velocity_d (native controller), {stop_time:g} s each,")
    print("2 Dask workers, best of 2 interleaved rounds")
    for loop, label in (("python", "Python loop (before)"), ("fast", "C loop (after)")):
        print(f"  {label:<22} {60 * runs / best[loop]:7.1f} runs/min  ({best[loop]:.2f} s)")
    print(f"  gain: {best['python'] / best['fast']:.2f}x")


def main(argv: list[str] | None = None) -> None:
    """Print µs per step of ecos, our C loop and our Python loop, and their ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=DEFAULT_STOP_TIME)
    parser.add_argument(
        "--repeats", type=int, default=3, help="interleaved rounds; the best of each is kept"
    )
    parser.add_argument("--arm", action="store_true", help="also the 6-joint UR5 loop")
    parser.add_argument(
        "--sweep-runs", type=int, default=16, help="runs of the campaign measured (0: none)"
    )
    args = parser.parse_args(argv if argv is not None else [])
    _load_tbb()
    import build_fmu
    from cosim.scenario import load_scenario
    from plant_models.serial_arm import ROBOTS

    folder = Path(tempfile.mkdtemp(prefix="bench-loop-"))
    try:
        dist = folder / "dist"
        build_fmu.build(dist)
        scenario = load_scenario("velocity_d", [NATIVE], dist=dist, stop_time=args.stop_time)
        _measure("velocity_d (n = 2)", scenario, dist, args.stop_time, args.repeats)
        if args.sweep_runs > 0:
            _sweep(dist, folder, args.sweep_runs, args.stop_time)
        if args.arm:
            arm = folder / "dist-ur5"
            build = ["--dist", str(arm), "--n", "6", "--preset", "velocity", "--only", "native"]
            assert build_fmu.main([*build, "--plant", str(ROBOTS / "ur5.urdf")]) == 0
            scenario = load_scenario("ur5_exact", dist=arm, stop_time=args.stop_time)
            _measure("ur5_exact (n = 6)", scenario, arm, args.stop_time, args.repeats)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main(sys.argv[1:])
