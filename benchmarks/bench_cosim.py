"""Co-simulation cost per communication step: our master against fmpy's SSP master and a loop.

The scenario is the velocity-level configuration (``cosim/scenarios/velocity.toml``: the
neurocontroller with the exact compensator (43) and the robot, 1-ms communication step) -- the
paper's position-level neurocontrol diverges within a second (see ``docs/cosim.md``), so it
cannot be timed over a long horizon. Measured in one run:

- **ours**: :class:`cosim.master.Master` (Gauss–Seidel, one batched get/set per FMU and step,
  divergence check and recording included);
- **(a)** ``fmpy.ssp.simulation.simulate_ssp`` on the SSP archive exported from the same
  system (Jacobi, one call per variable);
- **(b)** a monolithic in-process loop calling the core
  (:func:`fmu_controller.controller.controller_step`) and the plant's Python twin
  (:func:`plant_models.dynamics.advance`) directly -- what a researcher would write.

Usage: ``python -m benchmarks cosim`` (20 s of simulated time, 20,000 steps per master, best
of 3 interleaved rounds, about a minute); ``python benchmarks/bench_cosim.py --stop-time 1000
--repeats 1`` for the issue's 1000-s horizon (about 8 minutes on a 2-core machine).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DEFAULT_STOP_TIME = 20.0


def _ours(scenario, stop_time: float) -> tuple[float, dict[str, float]]:
    """µs/step of our master and the part of it spent inside each FMU's calls.

    The run takes the master's default loop (the C loop, ``benchmarks/bench_loop.py``). A
    second run, in the Python loop, times every FMI call it makes (set/get/doStep per FMU)
    with ``perf_counter``; the rest of its step is the Python loop's own work (routing,
    sources, divergence check, recording). The timers add ~0.2 µs per call to the FMU share.
    """
    from cosim.master import Master

    sim = scenario.simulation
    with Master(scenario.system) as master:
        outcome = master.run(stop_time, sim.step_size, sim.output_interval, progress=False)
        if outcome.diverged:
            print(f"  (ours: diverged at {outcome.diverged_at}: {outcome.reason})")
        inside = {name: 0.0 for name in master.slaves}
        clock = time.perf_counter

        def timed(function, name):
            def call(*args):
                started = clock()
                status = function(*args)
                inside[name] += clock() - started
                return status

            return call

        for name, slave in master.slaves.items():
            for attr in ("set_real", "do_step", "get_real"):
                setattr(slave, attr, timed(getattr(slave, attr), name))
            route = master.routes[name]
            if route.read_other is not None:
                route.read_other = timed(route.read_other, name)
        timed_run = master.run(
            stop_time, sim.step_size, sim.output_interval, progress=False, loop="python"
        )
    shares = {name: 1e6 * v / timed_run.steps for name, v in inside.items()}
    shares["Python loop (own work)"] = timed_run.us_per_step - sum(shares.values())
    return outcome.us_per_step, shares


def _fmpy_ssp(scenario, stop_time: float, folder: Path) -> float:
    from fmpy.ssp.simulation import simulate_ssp

    from cosim.ssp import export_scenario, read_parameter_set

    h = scenario.simulation.step_size
    dist = Path(scenario.system.component("plant").fmu).parent  # with ReferenceTrajectory.fmu
    ssp = export_scenario(scenario, folder / "bench.ssp", dist)
    params = read_parameter_set(ssp)
    started = time.perf_counter()
    result = simulate_ssp(str(ssp), stop_time=stop_time, step_size=h, parameter_set=params)
    wall = time.perf_counter() - started
    return 1e6 * wall / len(result)


def _core_config(scenario):
    """The controller core configured with the velocity scenario's FMU parameters."""
    import dataclasses

    from fmu_controller.controller_config import Compensator, ControllerConfig

    given = scenario.system.component("controller").parameters
    base = ControllerConfig.velocity_level(Compensator.EXACT)
    identifier = dataclasses.replace(
        base.identifier,
        a_matrix=np.array(given["A"], dtype=float),
        w1_0=np.array(given["W1_0"], dtype=float),
        w2_0=np.array(given["W2_0"], dtype=float),
        r=float(given["r"]),
    )
    return base.replace(
        identifier=identifier,
        torque_limit=float(given["torque_limit"]),
        lambda_outer=np.array(given["lambda_outer"], dtype=float),
    )


def _monolithic(config, stop_time: float, h: float) -> float:
    from cosim.sources import Reference
    from fmu_controller.controller import ControllerState, Measurement, controller_step
    from plant_models import dynamics
    from plant_models.parameters import RobotParameters

    params = RobotParameters()
    reference = Reference(transition=2.0)
    x = np.array([*params.theta0, *params.dtheta0], dtype=float)
    tau = np.zeros(2)
    theta, dtheta = x[:2].copy(), x[2:].copy()
    ddtheta = dynamics.forward_dynamics(theta, dtheta, tau, 0.0, params)
    state = ControllerState.initial(config, dtheta)
    steps = round(stop_time / h)
    started = time.perf_counter()
    for k in range(steps):
        t = k * h
        r = reference.values(t)
        measurement = Measurement(
            x=dtheta,
            dx=ddtheta,
            q=theta,
            q_ref=np.array(r[0:2]),
            x_ref=np.array(r[2:4]),
            dx_ref=np.array(r[4:6]),
        )
        state, out = controller_step(config, state, measurement, h)
        tau = out.u
        x = dynamics.advance(x, tau, t, h, params)
        theta, dtheta = x[:2], x[2:]
        ddtheta = dynamics.forward_dynamics(theta, dtheta, tau, t + h, params)
    return 1e6 * (time.perf_counter() - started) / steps


def main(argv: list[str] | None = None) -> None:
    """Print µs per communication step of the three masters and their ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=DEFAULT_STOP_TIME)
    parser.add_argument(
        "--repeats", type=int, default=3, help="interleaved rounds; the best of each is kept"
    )
    args = parser.parse_args(argv if argv is not None else [])
    import build_fmu
    import fmu_controller.controller  # noqa: F401 - import the cores now, not mid-run
    import plant_models.dynamics  # noqa: F401
    from cosim.scenario import load_scenario

    folder = Path(tempfile.mkdtemp(prefix="bench-cosim-"))
    try:
        build_fmu.build(folder / "dist")
        scenario = load_scenario("velocity", dist=folder / "dist", stop_time=args.stop_time)
        h = scenario.simulation.step_size
        steps = round(args.stop_time / h)
        print(
            f"velocity-level scenario, h = {h * 1e3:g} ms, {args.stop_time:g} s = {steps} steps,"
            f" best of {max(1, args.repeats)} interleaved rounds"
        )
        ours = ssp = loop = float("inf")
        config = _core_config(scenario)
        for _ in range(max(1, args.repeats)):  # interleaved, so load changes hit all three
            mine, shares = _ours(scenario, args.stop_time)
            if mine < ours:
                ours, bare = mine, shares
            ssp = min(ssp, _fmpy_ssp(scenario, args.stop_time, folder))
            loop = min(loop, _monolithic(config, args.stop_time, h))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    print(f"  ours (cosim.master, Gauss-Seidel)   {ours:8.1f} µs/step (C loop)")
    for name, cost in bare.items():
        print(f"      {name:<30} {cost:8.1f} µs/step (timed run, Python loop)")
    print(f"  (a) fmpy simulate_ssp (Jacobi)      {ssp:8.1f} µs/step", end="")
    print(f"   ours is {ssp / ours:.2f}x faster")
    print(f"  (b) monolithic core + Python twin   {loop:8.1f} µs/step", end="")
    print(f"   ours / loop = {ours / loop:.2f}")
    print("  targets: ours <= 20 µs/step, >= 2x faster than (a), <= 1.5x (b)")


if __name__ == "__main__":
    main(sys.argv[1:])
