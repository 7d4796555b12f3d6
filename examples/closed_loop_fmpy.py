"""Closed loop in plain fmpy: the velocity-preset NeuroControllerNative.fmu drives TwoLinkRobot.fmu.

python build_fmu.py --preset velocity --dist dist-velocity
python examples/closed_loop_fmpy.py [FOLDER, default dist-velocity] [STOP TIME, default 20 s]
"""

import math
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def load(path: str, name: str) -> tuple[FMU2Slave, dict[str, int]]:
    """An instance in initialization mode and its value references by variable name."""
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), instanceName=name,
                    modelIdentifier=md.coSimulation.modelIdentifier)  # fmt: skip
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def refs(vr: dict[str, int], *names: str) -> list[int]:
    """Value references of ``name[1]``, ``name[2]`` for each name."""
    return [vr[f"{n}[{i}]"] for n in names for i in (1, 2)]


def reference(t: float) -> list[float]:
    """θ*, θ̇*, θ̈* of both joints: θi* = ai (1 − cos t/2), at rest at t = 0 like the arm."""
    a, s, c = (1.0, -0.5), math.sin(t / 2), math.cos(t / 2)
    return [x * (1 - c) for x in a] + [x * s / 2 for x in a] + [x * c / 4 for x in a]


folder = sys.argv[1] if len(sys.argv) > 1 else "dist-velocity"
stop = float(sys.argv[2]) if len(sys.argv) > 2 else 20.0
h = 0.001  # the velocity preset's design step (its DefaultExperiment)
ctrl, c = load(f"{folder}/NeuroControllerNative.fmu", "controller")
plant, p = load(f"{folder}/TwoLinkRobot.fmu", "plant")
plant.exitInitializationMode()  # first: θ(0), θ̇(0), θ̈(0) are then valid
steps, squares, count = round(stop / h), 0.0, 0
for k in range(steps + 1):  # Gauss-Seidel (docs/fmu.md, "Timing"), no delay in the loop
    y, r = plant.getReal(refs(p, "theta", "dtheta", "ddtheta")), reference(k * h)
    ctrl.setReal(refs(c, "q", "x", "dx", "q_ref", "x_ref", "dx_ref"), y + r)  # θ, θ̇, θ̈; θ*, ...
    if k == 0:
        ctrl.exitInitializationMode()  # after x is set: x̂(0) = x(0)
    elif k * h > stop / 2:
        squares, count = squares + (y[0] - r[0]) ** 2 + (y[1] - r[1]) ** 2, count + 1
    if k < steps:
        ctrl.doStep(k * h, h)  # u(t) from the plant's outputs at t ...
        plant.setReal(refs(p, "tau"), ctrl.getReal(refs(c, "u")))
        plant.doStep(k * h, h)  # ... held over [t, t + h]
rms = math.sqrt(squares / count)
print(f"RMS |theta - theta*| over ({stop / 2:g} s, {stop:g} s]: {rms:.3g} rad")
for fmu in (ctrl, plant):
    fmu.terminate()
    fmu.freeInstance()
