"""Cost of the TwoLinkRobot plant FMU per 10-ms communication step through fmpy.

Measured in one run, on the same machine (issue 3 target: < 5 µs per ``doStep`` with the
default 1-ms internal step, i.e. 10 internal RK4 steps of (79)):

- ``doStep`` alone through fmpy's ``FMU2Slave``;
- a full communication step of a master (``setReal`` τ, ``doStep``, ``getReal`` outputs);
- the interface floor: a ``doStep`` of zero length (fmpy call overhead, no integration);
- baseline: the Python twin's :func:`plant_models.dynamics.advance` for the same step.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from plant_models import dynamics
from plant_models.build import build_plant_fmu
from plant_models.parameters import RobotParameters
from plant_models.variables import VR

H_COMM = 0.01
OUTPUTS = ["theta[1]", "theta[2]", "dtheta[1]", "dtheta[2]", "ddtheta[1]", "ddtheta[2]", "energy"]


def best_per_call(function: Callable[[int], None], calls: int, repeats: int = 5) -> float:
    """Best-of-``repeats`` mean time (s) per call of ``function(i)``, i = 0 … calls − 1."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for i in range(calls):
            function(i)
        best = min(best, (time.perf_counter() - start) / calls)
    return best


def measure(fmu: Path, calls: int = 20000) -> dict[str, float]:
    """Per-step times (s) of the FMU paths and of the Python-twin baseline."""
    unzipped = Path(extract(str(fmu)))
    try:
        md = read_model_description(str(fmu))
        slave = FMU2Slave(
            guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="TwoLinkRobot",
            instanceName="bench",
        )  # fmt: skip
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        tau_vrs = [VR["tau[1]"], VR["tau[2]"]]
        out_vrs = [VR[name] for name in OUTPUTS]
        slave.setReal(tau_vrs, [1.0, 0.5])
        clock = {"t": 0.0}

        def do_step(i: int) -> None:
            slave.doStep(clock["t"], H_COMM)
            clock["t"] += H_COMM

        def master_step(i: int) -> None:
            slave.setReal(tau_vrs, [1.0, 0.5])
            slave.doStep(clock["t"], H_COMM)
            clock["t"] += H_COMM
            slave.getReal(out_vrs)

        one_output = out_vrs[:1]

        def floor(i: int) -> None:
            # FMI 2.0 requires communicationStepSize > 0 and the plant refuses 0, so the cost of
            # crossing the interface is read off the cheapest call instead
            slave.getReal(one_output)

        results = {
            "doStep (10 RK4 sub-steps)": best_per_call(do_step, calls),
            "master step (setReal + doStep + getReal)": best_per_call(master_step, calls),
            "interface floor (getReal of one output)": best_per_call(floor, calls),
        }
        slave.terminate()
        slave.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    params = RobotParameters()
    state = {"x": [0.0, 0.0, 0.0, 0.0], "t": 0.0}

    def twin_step(i: int) -> None:
        state["x"] = dynamics.advance(state["x"], (1.0, 0.5), state["t"], H_COMM, params)
        state["t"] += H_COMM

    results["Python twin advance (baseline)"] = best_per_call(twin_step, max(calls // 20, 200), 3)
    return results


def main() -> None:
    """Build the plant FMU into a temporary folder, measure and print the figures."""
    with tempfile.TemporaryDirectory(prefix="bench-plant-") as tmp:
        fmu = build_plant_fmu(Path(tmp))
        results = measure(fmu)
    baseline = results["Python twin advance (baseline)"]
    print(f"plant FMU, {H_COMM * 1e3:.0f}-ms communication step, h_internal = 1 ms")
    for name, seconds in results.items():
        print(f"  {name:44s} {seconds * 1e6:9.2f} µs   twin/this = {baseline / seconds:7.1f}×")
    verdict = "meets" if results["doStep (10 RK4 sub-steps)"] < 5e-6 else "misses"
    print(f"  target doStep < 5 µs: {verdict}")


if __name__ == "__main__":
    main()
