"""Cost of ``NeuroControllerNative.fmu``: doStep through fmpy and the velocity-level closed loop.

Baseline, measured in the same run: a do-nothing C FMU with exactly the controller's interface,
built from the native FMU's own sources with the model code replaced by
``benchmarks/native_null_model.c`` (so the ratio is what the controller adds on top of the FMI
plumbing and fmpy's call overhead).

- **doStep**: µs per ``setReal(inputs) + doStep + getReal(outputs)`` through fmpy's
  ``FMU2Slave`` (one batched call each), identify mode, n = 2 and n = 6 (targets ≤ 1.5× the
  do-nothing FMU);
- **closed loop**: the velocity-level scenario (``cosim/scenarios/velocity.toml``, 1-ms steps,
  10 s, our Gauss–Seidel master, recording included) with the native controller, against the
  same loop with the do-nothing FMU in its place, best of 5 interleaved runs (target ≤ 1.3×).

Times are CPU time of this process (fmpy, the master and the FMUs all run in it), so other jobs
on a shared machine do not count.

Usage: ``python -m benchmarks native_fmu`` (about a minute: it builds three FMUs).
"""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from xml.etree import ElementTree

BATCH = 2_000
ROUNDS = 15
H = 1e-3
LOOP_STOP_TIME = 10.0
_NULL_MODEL = Path(__file__).resolve().parent / "native_null_model.c"


def _null_twin(native: Path, folder: Path) -> Path:
    """The native FMU with its model code replaced by the do-nothing model (same interface)."""
    from fmu_controller.native_fmu.build import compile_sources
    from fmukit.archive import write_fmu_zip

    work = folder / f"null-{native.stem}"
    with zipfile.ZipFile(native) as archive:
        archive.extractall(work)
        entries = {name: archive.read(name) for name in archive.namelist()}
    sources = work / "sources"
    shutil.copy(_NULL_MODEL, sources / "native_model.c")
    library = next(name for name in entries if name.startswith("binaries/"))
    root = ElementTree.parse(sources / "buildDescription.xml").getroot()
    files = [e.get("name") for e in root.iter("SourceFile")]
    defines = [e.get("name") for e in root.iter("PreprocessorDefinition")]
    compile_sources(sources, files, defines, work / "null.so")  # type: ignore[arg-type]
    entries[library] = (work / "null.so").read_bytes()
    target = folder / "null" / native.name
    target.parent.mkdir(parents=True, exist_ok=True)
    write_fmu_zip(target, entries)
    return target


class _Slave:
    def __init__(self, fmu: Path, folder: Path, n: int) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        self.inputs = [v.valueReference for v in md.modelVariables if v.causality == "input"]
        self.outputs = [
            v.valueReference
            for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"
        ]
        directory = extract(str(fmu), unzipdir=tempfile.mkdtemp(prefix="x-", dir=folder))
        self.slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=directory,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="bench",
        )
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.setInteger([vr["mode"]], [0])  # identify: bounded for any horizon
        self.slave.exitInitializationMode()
        self.t = 0.0
        self.samples = []
        for k in range(256):
            s = k * H
            x = [0.3 * math.sin(s + i) for i in range(n)]
            self.samples.append(x + [0.1 * math.cos(s)] * n + [0.2] * n + [0.0] * n + x + x + x)

    def batch(self, steps: int) -> tuple[float, float]:
        """µs per doStep alone and per set-inputs + doStep + get-outputs, over ``steps``."""
        slave, samples, clock = self.slave, self.samples, time.process_time
        start = clock()
        for _ in range(steps):
            slave.doStep(self.t, H)
            self.t += H
        do_step = (clock() - start) / steps * 1e6
        start = clock()
        for k in range(steps):
            slave.setReal(self.inputs, samples[k & 255])
            slave.doStep(self.t, H)
            slave.getReal(self.outputs)
            self.t += H
        return do_step, (clock() - start) / steps * 1e6

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def _loop_cost(dist: Path, loop: str) -> float:
    """µs per communication step of the velocity-level loop through our master's ``loop``."""
    from cosim.master import Master
    from cosim.scenario import load_scenario

    scenario = load_scenario(
        "velocity",
        overrides=['components.controller.fmu="NeuroControllerNative.fmu"'],
        dist=dist,
        stop_time=LOOP_STOP_TIME,
    )
    sim = scenario.simulation
    with Master(scenario.system) as master:
        start = time.process_time()  # the FMUs run in this process: CPU time, not wall-clock
        outcome = master.run(
            LOOP_STOP_TIME, sim.step_size, sim.output_interval, progress=False, loop=loop
        )
        cpu = time.process_time() - start
    if outcome.diverged:
        print(f"  (diverged at {outcome.diverged_at}: {outcome.reason})")
    return cpu / outcome.steps * 1e6


def main() -> None:
    """Print the doStep and closed-loop costs with their ratios to the do-nothing FMU."""
    from fmu_controller.native_fmu.build import build_native_controller_fmu
    from plant_models.build import build_plant_fmu, build_reference_fmu

    folder = Path(tempfile.mkdtemp(prefix="bench-native-"))
    try:
        print(
            f"doStep through fmpy, identify mode, best of {ROUNDS} interleaved batches of {BATCH}"
        )
        print(f"  {'n':>3} {'':12} {'native µs':>10} {'do-nothing µs':>14} {'ratio':>6}")
        for n in (2, 6):
            native = build_native_controller_fmu(folder / f"n{n}", n=n)
            null = _null_twin(native, folder / f"n{n}")
            slaves = [_Slave(native, folder, n), _Slave(null, folder, n)]
            best = [[math.inf, math.inf], [math.inf, math.inf]]
            for _ in range(ROUNDS):  # interleaved: a load change hits both FMUs alike
                for s, b in zip(slaves, best, strict=True):
                    b[:] = map(min, b, s.batch(BATCH))
            for s in slaves:
                s.free()
            for i, what in enumerate(("doStep", "set+step+get")):
                ratio = best[0][i] / best[1][i]
                print(f"  {n:3d} {what:12} {best[0][i]:10.2f} {best[1][i]:14.2f} {ratio:6.2f}")
        print("  target: doStep <= 1.5x the do-nothing C FMU")
        dist = folder / "n2"
        for fmu in (build_plant_fmu(dist), build_reference_fmu(dist)):
            shutil.copy(fmu, folder / "n2" / "null" / fmu.name)
        for loop in ("python", "fast"):
            costs = [math.inf, math.inf]
            for _ in range(5):  # interleaved rounds, the best of each kept
                costs[0] = min(costs[0], _loop_cost(dist, loop))
                costs[1] = min(costs[1], _loop_cost(dist / "null", loop))
            print(
                f"velocity-level closed loop through cosim.master ({loop} loop), "
                f"{LOOP_STOP_TIME:g} s at 1 ms"
            )
            print(f"  native controller   {costs[0]:8.2f} µs/step")
            print(f"  do-nothing C FMU    {costs[1]:8.2f} µs/step")
            print(f"  ratio               {costs[0] / costs[1]:8.2f}   target <= 1.3")
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
