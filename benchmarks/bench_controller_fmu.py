"""Cost of one ``doStep`` of ``NeuroController.fmu`` through fmpy, n = 2 and n = 6, per compensator.

Measured in the same run, for comparison:

- a do-nothing pythonfmu FMU with the same inputs and outputs (the floor of any pythonfmu
  ``doStep`` through fmpy: ctypes call, GIL, pythonfmu's C++ and Python dispatch);
- the native core's step called directly from Python
  (:meth:`fmu_controller.native_core.NativeCore.step_inputs`, what the facade calls).

So ``doStep / base`` is the ratio of the issue's targets (≤ 2× for n = 2, ≤ 3× for n = 6),
``doStep − base`` what the controller adds on top of fmpy/pythonfmu's own call overhead and
``doStep − base − core`` the facade's share. Times are process CPU time (``time.process_time``;
the FMU runs inside this process), so that other jobs on the shared machine do not count. Run
with ``python -m benchmarks controller_fmu``.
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


def _inputs(t: float, n: int) -> list[float]:
    """x, dx, x_ref, dx_ref, u_excitation (n each; prescribed smooth measurements)."""
    k = range(n)
    return [
        *(0.5 + math.sin(t + i) for i in k), *(math.cos(t + i) for i in k),
        *(1.0 / (1 + i) for i in k), *(0.0 for _ in k),
        *(7.0 * math.sin(t) if i == 0 else 0.0 for i in k),
    ]  # fmt: skip


def _null_fmu(folder: Path, input_names: list[str], output_names: list[str]) -> Path:
    from pythonfmu import FmuBuilder

    n = sum(name.startswith("x[") for name in input_names)
    script = folder / f"neurofmu_bench_null_slave_{n}.py"
    script.write_text(_NULL_SLAVE.format(n=n, inputs=input_names, outputs=output_names))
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
        # a folder of its own: id(self) can repeat once an instance is freed, and extracting
        # over a folder whose library is still loaded (the status shim is never unloaded)
        # rewrites mapped code under the running process (two benchmark runs that ended in a
        # segmentation fault are consistent with that)
        unzipped = extract(str(fmu), unzipdir=tempfile.mkdtemp(prefix=f"{fmu.stem}-", dir=folder))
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
            from cosim.master import _flatten_parameter  # a scalar for a vector: every element

            flat = {k: v for name, value in reals.items()
                    for k, v in _flatten_parameter(name, value, self.vr).items()}  # fmt: skip
            self.slave.setReal([self.vr[k] for k in flat], list(flat.values()))
        self.slave.exitInitializationMode()

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def _measure(
    inst: _Instance, in_refs: list[int], out_refs: list[int], n: int
) -> tuple[float, float]:
    """Best over repeats of (µs per doStep, µs per set-inputs + doStep + get-outputs)."""
    slave = inst.slave
    samples = [_inputs(k * H, n) for k in range(STEPS)]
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


def _config(compensator: str, n: int):
    from fmu_controller.controller import Compensator
    from fmu_controller.variables import default_configuration

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return default_configuration(n).replace(compensator=Compensator[compensator], **PARAMETERS)


def _core_step_us(compensator: str, n: int) -> float:
    """µs per direct call of the native core (what the facade calls, no FMI), on the same
    trajectory as the FMU's doStep loop: inputs held at their t = 0 values, the state evolving
    step by step."""
    from fmu_controller.native_core import NativeCore, history_capacity_for

    config = _config(compensator, n)
    core = NativeCore(config, history_capacity=history_capacity_for(config, H))
    inputs = _inputs(0.0, n) + [0.0] * (2 * n)  # q, q_ref (position level: unused)
    core.reset(inputs[:n])
    core.inputs[:] = inputs
    for _ in range(WARMUP):
        core.step_inputs(H)
    times = []
    for _ in range(REPEATS):
        start = _clock()
        for _ in range(STEPS):
            core.step_inputs(H)
        times.append((_clock() - start) / STEPS * 1e6)
    return min(times)


def _table(folder: Path, n: int) -> None:
    from fmu_controller.build import build_controller_fmu

    fmu = build_controller_fmu(folder / f"dist{n}", n=n)
    ctrl = _Instance(fmu, folder)
    names = [v.name for v in ctrl.md.modelVariables]
    input_names = [m for m in names if m.split("[")[0] in
                   ("x", "dx", "x_ref", "dx_ref", "u_excitation")]  # fmt: skip
    output_names = [v.name for v in ctrl.md.modelVariables
                    if v.causality == "output" and v.type == "Real"]  # fmt: skip
    ctrl.free()
    null = _Instance(_null_fmu(folder, input_names, output_names), folder)
    null.initialize({}, {})
    base_step, base_full = _measure(
        null, [null.vr[m] for m in input_names], [null.vr[m] for m in output_names], n
    )
    null.free()
    target = 2.0 if n == 2 else 3.0
    print(
        f"controller FMU doStep through fmpy, n = {n}: CPU µs per step, best of {REPEATS} "
        f"runs of {STEPS} steps (target: doStep <= {target:g} x base)"
    )
    print(f"{'':14s} {'doStep':>9s} {'x base':>7s} {'-base':>8s} {'core':>8s} "
          f"{'facade':>8s} {'set+step+get':>13s} {'x base':>7s}")  # fmt: skip
    print(f"{'do-nothing':14s} {base_step:8.1f}µ {1.0:7.2f} {0.0:7.1f}µ {'':>8s} {'':>8s} "
          f"{base_full:12.1f}µ {1.0:7.2f}")  # fmt: skip
    for compensator in COMPENSATORS:
        inst = _Instance(fmu, folder)
        inst.initialize(
            {"compensator": COMPENSATORS.index(compensator)},
            {**PARAMETERS, **dict(zip(input_names, _inputs(0.0, n), strict=True))},
        )
        in_refs = [inst.vr[m] for m in input_names]
        try:
            step, full = _measure(inst, in_refs, [inst.vr[m] for m in output_names], n)
        except Exception as error:  # a diverging configuration is reported, not hidden
            print(f"{compensator:14s} failed: {error}")
            inst.free()
            continue
        inst.free()
        core = _core_step_us(compensator, n)
        print(
            f"{compensator:14s} {step:8.1f}µ {step / base_step:7.2f} {step - base_step:7.1f}µ "
            f"{core:7.1f}µ {step - base_step - core:7.1f}µ {full:12.1f}µ "
            f"{full / base_full:7.2f}"
        )


def main() -> None:
    """Build the FMUs (n = 2, 6) and do-nothing twins into a temporary folder, measure, print."""
    with tempfile.TemporaryDirectory(prefix="bench_controller_fmu_") as tmp:
        for n in (2, 6):
            _table(Path(tmp), n)
        print("x base: ratio to the do-nothing FMU; -base: controller cost on top of fmpy and "
              "pythonfmu overhead; core: the native core's step called directly (ctypes); "
              "facade: the rest")  # fmt: skip


if __name__ == "__main__":
    main()
