"""Cost of one ``doStep`` of ``NeuroController.fmu`` (n = 2) through fmpy, per compensator.

Measured in the same run, for comparison:

- a do-nothing pythonfmu FMU with the same inputs and outputs (the floor of any pythonfmu
  ``doStep`` through fmpy: ctypes call, GIL, pythonfmu's C++ and Python dispatch);
- the core's :func:`fmu_controller.controller.controller_step_flat` (the facade's call)
  called directly from Python.

So ``doStep − baseline`` is what the controller adds on top of fmpy/pythonfmu's own call
overhead (the issue's target is < 10 µs), and ``doStep − baseline − core`` is the facade's share.
Times are process CPU time (``time.process_time``; the FMU runs inside this process), so that
other jobs on the shared machine do not count. Run with ``python -m benchmarks controller_fmu``.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
import warnings
from pathlib import Path

STEPS = 1000
WARMUP = 200
REPEATS = 7
H = 0.01
_clock = time.process_time  # CPU time of this process (fmpy, pythonfmu and the FMU run in it)
COMPENSATORS = ("PD", "EXACT", "APPROXIMATE", "SLIDING", "LOCAL_OPTIMAL", "NONE")
# torque_limit keeps every compensator finite under the prescribed open-loop measurements
PARAMETERS = {"torque_limit": 20.0}

_NULL_SLAVE = '''\
from pythonfmu import Fmi2Causality, Fmi2Slave, Real
from pythonfmu.enums import Fmi2Initial


class NeurofmuBenchNull(Fmi2Slave):
    """Do-nothing pythonfmu FMU with the controller's inputs and outputs (n = {n})."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in {inputs!r}:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input), nested=False)
        for name in {outputs!r}:
            setattr(self, name, 0.0)
            self.register_variable(
                Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.exact),
                nested=False,
            )

    def do_step(self, current_time, step_size):
        return True
'''


def _inputs(t: float) -> list[float]:
    """x, dx, x_ref, dx_ref, u_excitation for n = 2 (prescribed smooth measurements)."""
    return [
        0.5 + math.sin(t), 0.2 * math.cos(2 * t),
        math.cos(t), -0.4 * math.sin(2 * t),
        1.0, 0.5,
        0.0, 0.0,
        7.0 * math.sin(t), 0.0,
    ]  # fmt: skip


def _null_fmu(folder: Path, input_names: list[str], output_names: list[str]) -> Path:
    from pythonfmu import FmuBuilder

    script = folder / "neurofmu_bench_null_slave.py"
    script.write_text(_NULL_SLAVE.format(n=2, inputs=input_names, outputs=output_names))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fmu = FmuBuilder.build_FMU(script, dest=folder)
    sys.modules.pop(script.stem, None)
    if str(folder) in sys.path:
        sys.path.remove(str(folder))
    return Path(fmu)


class _Instance:
    def __init__(self, fmu: Path, folder: Path) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        unzipped = extract(str(fmu), unzipdir=str(folder / f"{fmu.stem}-{id(self)}"))
        self.slave = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=unzipped,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="bench",
        )
        self.slave.instantiate()

    def initialize(self, integers: dict[str, int], reals: dict[str, float]) -> None:
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        if integers:
            self.slave.setInteger([self.vr[k] for k in integers], list(integers.values()))
        if reals:
            self.slave.setReal([self.vr[k] for k in reals], list(reals.values()))
        self.slave.exitInitializationMode()

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def _measure(inst: _Instance, in_refs: list[int], out_refs: list[int]) -> tuple[float, float]:
    """Best over repeats of (µs per doStep, µs per set-inputs + doStep + get-outputs)."""
    slave = inst.slave
    samples = [_inputs(k * H) for k in range(STEPS)]
    do_step, full = [], []
    t = 0.0
    for _ in range(WARMUP):
        slave.setReal(in_refs, samples[0])
        slave.doStep(t, H)
        t += H
    for _ in range(REPEATS):
        slave.setReal(in_refs, samples[0])
        start = _clock()
        for _ in range(STEPS):
            slave.doStep(t, H)
            t += H
        do_step.append((_clock() - start) / STEPS * 1e6)
        start = _clock()
        for k in range(STEPS):
            slave.setReal(in_refs, samples[k])
            slave.doStep(t, H)
            slave.getReal(out_refs)
            t += H
        full.append((_clock() - start) / STEPS * 1e6)
    return min(do_step), min(full)


def _core_step_us(compensator: str) -> float:
    """µs per direct call of the core's ``controller_step_flat`` (what the facade calls, no FMI),
    on the same trajectory as the FMU's doStep loop: inputs held at their t = 0 values, the
    state evolving step by step."""
    from fmu_controller.controller import (
        Compensator,
        ControllerConfig,
        ControllerState,
        controller_step_flat,
    )

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        config = ControllerConfig.paper(Compensator[compensator], **PARAMETERS)
    inputs = _inputs(0.0) + [0.0] * 4  # q, q_ref (position level: unused)
    state = ControllerState.initial(config, inputs[0:2])
    for _ in range(WARMUP):
        state, _out = controller_step_flat(config, state, inputs, H)
    times = []
    for _ in range(REPEATS):
        start = _clock()
        for _ in range(STEPS):
            state, _out = controller_step_flat(config, state, inputs, H)
        times.append((_clock() - start) / STEPS * 1e6)
    return min(times)


def _facade_in_process_us(compensator: str) -> tuple[float, float]:
    """(µs per ``NeuroController.do_step`` called directly, µs per ``controller_step_flat``),
    alternating runs.

    The facade class is instantiated in this process (no FMI), its own core state stepping in
    lockstep with a copy driven by ``controller_step_flat`` directly, so the difference is the
    facade's own cost, free of the noise between separate measurements.
    """
    from fmu_controller.controller import controller_step_flat
    from fmu_controller.fmu.neurofmu_controller_slave import NeuroController

    slave = NeuroController(instance_name="bench", resources=None)
    vr = {v.name: ref for ref, v in slave.vars.items()}
    slave.set_integer([vr["compensator"]], [COMPENSATORS.index(compensator)])
    slave.set_real([vr[k] for k in PARAMETERS], list(PARAMETERS.values()))
    inputs = [n for n in vr if n.split("[")[0] in ("x", "dx", "x_ref", "dx_ref", "u_excitation")]
    slave.set_real([vr[n] for n in inputs], _inputs(0.0))
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    config, state, inputs = slave._config, slave._state, slave._read_inputs()
    facade, core = [], []
    for _ in range(REPEATS):
        start = _clock()
        for _ in range(STEPS):
            slave.do_step(0.0, H)
        facade.append((_clock() - start) / STEPS * 1e6)
        start = _clock()
        for _ in range(STEPS):
            state, _out = controller_step_flat(config, state, inputs, H)
        core.append((_clock() - start) / STEPS * 1e6)
    return min(facade), min(core)


def main() -> None:
    """Build both FMUs into a temporary folder, measure, print the table and ratios."""
    from fmu_controller.build import build_controller_fmu

    with tempfile.TemporaryDirectory(prefix="bench_controller_fmu_") as tmp:
        folder = Path(tmp)
        fmu = build_controller_fmu(folder / "dist", n=2)
        ctrl = _Instance(fmu, folder)
        names = [v.name for v in ctrl.md.modelVariables]
        input_names = [n for n in names if n.split("[")[0] in
                       ("x", "dx", "x_ref", "dx_ref", "u_excitation")]  # fmt: skip
        output_names = [v.name for v in ctrl.md.modelVariables
                        if v.causality == "output" and v.type == "Real"]  # fmt: skip
        ctrl.free()
        null = _Instance(_null_fmu(folder, input_names, output_names), folder)
        null.initialize({}, {})
        base_step, base_full = _measure(
            null, [null.vr[n] for n in input_names], [null.vr[n] for n in output_names]
        )
        null.free()
        print(
            f"controller FMU doStep through fmpy, n = 2: CPU µs per step, best of {REPEATS} "
            f"runs of {STEPS} steps (the least disturbed by other load)"
        )
        print(f"{'':14s} {'doStep':>9s} {'x base':>7s} {'-base':>8s} {'core':>8s} "
              f"{'facade':>8s} {'set+step+get':>13s} {'x base':>7s}")  # fmt: skip
        print(f"{'do-nothing':14s} {base_step:8.1f}µ {1.0:7.2f} {0.0:7.1f}µ {'':>8s} {'':>8s} "
              f"{base_full:12.1f}µ {1.0:7.2f}")  # fmt: skip
        for compensator in COMPENSATORS:
            inst = _Instance(fmu, folder)
            inst.initialize(
                {"compensator": COMPENSATORS.index(compensator)},
                {**PARAMETERS, **dict(zip(input_names, _inputs(0.0), strict=True))},
            )
            in_refs = [inst.vr[n] for n in input_names]
            try:
                step, full = _measure(inst, in_refs, [inst.vr[n] for n in output_names])
            except Exception as error:  # a diverging configuration is reported, not hidden
                print(f"{compensator:14s} failed: {error}")
                inst.free()
                continue
            inst.free()
            core = _core_step_us(compensator)
            print(
                f"{compensator:14s} {step:8.1f}µ {step / base_step:7.2f} {step - base_step:7.1f}µ "
                f"{core:7.1f}µ {step - base_step - core:7.1f}µ {full:12.1f}µ "
                f"{full / base_full:7.2f}"
            )
        print("x base: ratio to the do-nothing FMU; -base: controller cost on top of fmpy and "
              "pythonfmu overhead; core: controller_step_flat called directly; "
              "facade: the rest")  # fmt: skip
        print("\nfacade in-process (NeuroController.do_step without FMI vs controller_step_flat, "
              "same trajectory, alternating runs)")  # fmt: skip
        print(f"{'':14s} {'do_step':>9s} {'core':>8s} {'facade':>8s} {'x core':>7s}")
        for compensator in COMPENSATORS:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                facade, core = _facade_in_process_us(compensator)
            print(f"{compensator:14s} {facade:8.1f}µ {core:7.1f}µ {facade - core:7.1f}µ "
                  f"{facade / core:7.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
