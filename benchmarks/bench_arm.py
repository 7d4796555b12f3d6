"""Cost of the arm: the plant FMU's ``doStep`` for n = 2, 6, 7, and the n = 6 closed loop.

- **doStep**, measured in one run, interleaved, through fmpy's ``FMU2Slave``: a 1-ms
  communication step with the 1-ms internal RK4 step (one RK4 step of the dynamics, four
  evaluations of RNEA + CRBA + Cholesky), τ set before each step. The baseline is the
  hand-written TwoLinkRobot at the same step; the ratio says what the generic code costs.
- **closed loop**: the whole ``ur5_exact`` experiment (40 s at 1 ms, our Gauss–Seidel master,
  recording included) with the native controller at n = 6, against the same loop with a
  do-nothing controller FMU of the same interface in its place (CPU time of this process, best
  of 3 interleaved runs). The real-time factor is 1 ms over the time per step (target ≥ 20).

Usage: ``python -m benchmarks arm``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from plant_models.build import build_arm_fmu, build_arm_reference_fmu, build_plant_fmu
from plant_models.serial_arm import ROBOTS

H = 1e-3


class _Stepper:
    def __init__(self, fmu: Path) -> None:
        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        self.n = sum(1 for name in vr if name.startswith("tau["))
        self.tau = [vr[f"tau[{i + 1}]"] for i in range(self.n)]
        self.slave = FMU2Slave(
            guid=md.guid, unzipDirectory=extract(str(fmu)),
            modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench",
        )  # fmt: skip
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self.t = 0.0

    def run(self, steps: int) -> float:
        """Seconds per step over ``steps`` steps."""
        set_real, do_step = self.slave.setReal, self.slave.doStep
        values = [0.1] * self.n
        start = time.perf_counter()
        for _ in range(steps):
            set_real(self.tau, values)
            do_step(self.t, H)
            self.t += H
        return (time.perf_counter() - start) / steps


def _loop_cost(dist: Path) -> tuple[float, int]:
    """CPU µs per step of the ur5_exact experiment with the FMUs of ``dist``; and its steps."""
    from cosim.master import Master
    from cosim.scenario import load_scenario

    scenario = load_scenario("ur5_exact", dist=dist)
    sim = scenario.simulation
    with Master(scenario.system) as master:
        start = time.process_time()
        outcome = master.run(
            sim.stop_time, sim.step_size, sim.output_interval, progress=False, loop="fast"
        )
        cpu = time.process_time() - start
    return cpu / outcome.steps * 1e6, outcome.steps


def closed_loop(folder: Path) -> None:
    """The n = 6 closed loop with the native controller and with a do-nothing one."""
    import shutil

    from benchmarks.bench_native_fmu import _null_twin
    from fmu_controller.native_fmu.build import build_native_controller_fmu

    dist = folder / "ur5"
    native = build_native_controller_fmu(dist, n=6, preset="velocity", compensator="exact")
    null = _null_twin(native, folder)
    # the plant, and the reference FMU with which the master's C loop computes the reference
    for fmu in (
        build_arm_fmu(ROBOTS / "ur5.urdf", dist),
        build_arm_reference_fmu(ROBOTS / "ur5.urdf", dist),
    ):
        shutil.copy(fmu, null.parent / fmu.name)
    best = [float("inf"), float("inf")]
    for _ in range(3):
        for k, where in enumerate((dist, null.parent)):
            best[k] = min(best[k], _loop_cost(where)[0])
    print("ur5_exact closed loop, 40 s at 1 ms through cosim.master's C loop (CPU, best of 3):")
    print(f"  native controller, n = 6  {best[0]:7.2f} µs/step  {1e3 / best[0]:5.1f}× real time")
    print(f"  do-nothing controller     {best[1]:7.2f} µs/step  {1e3 / best[1]:5.1f}× real time")
    print(f"  ratio                     {best[0] / best[1]:7.2f}   (target: >= 20× real time)")


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="bench-arm-") as tmp:
        dist = Path(tmp)
        fmus = {"TwoLinkRobot (hand-written, n = 2)": build_plant_fmu(dist)}
        for name, n in (("two_link", 2), ("ur5", 6), ("panda", 7)):
            fmus[f"{name} (URDF, n = {n})"] = build_arm_fmu(ROBOTS / f"{name}.urdf", dist)
        steppers = {label: _Stepper(fmu) for label, fmu in fmus.items()}
        best = dict.fromkeys(steppers, float("inf"))
        for _ in range(7):  # interleaved rounds; the best of each (a shared VM stalls at times)
            for label, stepper in steppers.items():
                best[label] = min(best[label], stepper.run(2000))
        baseline = next(iter(best.values()))
        print(f"doStep of {H * 1e3:g} ms (one RK4 step) with setReal of tau, best of 7 × 2000:")
        for label, seconds in best.items():
            print(
                f"  {label:36s} {seconds * 1e6:7.2f} µs  {seconds / baseline:5.2f}× TwoLinkRobot"
                f"  {H / seconds:8.0f}× real time"
            )
        closed_loop(dist)


if __name__ == "__main__":
    main()
