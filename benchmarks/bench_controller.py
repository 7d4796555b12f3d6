"""Cost of one controller sample: the native C core against the NumPy reference, n = 2 and 6.

Per compensator (velocity level for n = 2, the paper's position-level preset with a torque
limit for n = 6, identify mode as a row of its own), in one run:

- **C core**: ``neurofmu_core_step`` timed in a C loop (process CPU time; no foreign call per
  sample), the figure of the issue's targets (≤ 0.5 µs for n = 2, ≤ 3 µs for n = 6);
- **ctypes**: one :meth:`fmu_controller.native_core.NativeCore.step_inputs` call from Python
  (what the pythonfmu facade pays per ``doStep``);
- **NumPy**: :func:`fmu_controller.controller.controller_step`, the readable reference;

and the ratios NumPy / C core and ctypes / C core. Times are process CPU time, best of several
repeats (15 for the C core), so other jobs on a shared machine count as little as possible.
"""

from __future__ import annotations

import ctypes
import tempfile
import time
import timeit
import warnings
from pathlib import Path

import numpy as np

from fmu_controller.controller import (
    Compensator,
    ControllerConfig,
    ControllerState,
    Measurement,
    Mode,
    controller_step,
)
from fmu_controller.native_core import (
    CSRC,
    NativeCore,
    compile_core,
    daqp_sources,
    history_capacity_for,
    load_library,
)
from fmu_controller.variables import default_configuration

DT = 1e-3
TARGET_US = {2: 0.5, 6: 3.0}
_LOOP = Path(__file__).resolve().parent / "bench_core_loop.c"


def _cpu_us(fn, number: int, repeat: int = 5) -> float:
    return (
        min(timeit.repeat(fn, number=number, repeat=repeat, timer=time.process_time)) / number * 1e6
    )


def _measurement(n: int) -> Measurement:
    k = np.arange(n)
    return Measurement(
        x=0.3 * np.cos(k + 0.5),
        dx=0.1 * np.sin(k + 1.0),
        x_ref=0.2 * np.sin(k),
        dx_ref=0.05 * np.cos(k),
        u_excitation=np.sin(k + 2.0),
        q=0.5 * np.cos(k),
        q_ref=0.4 * np.cos(k + 0.1),
    )


def _cases() -> list[tuple[str, int, ControllerConfig]]:
    cases = []
    for n in (2, 6):
        for comp in Compensator:
            if n == 2:
                config = ControllerConfig.velocity_level(comp)
            else:
                config = default_configuration(n).replace(compensator=comp, torque_limit=50.0)
            cases.append((comp.name, n, config))
        cases.append(("identify mode", n, cases[-1][2].replace(mode=Mode.IDENTIFY)))
    a0 = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    qp = ControllerConfig.velocity_level(Compensator.LOCAL_OPTIMAL, a0=a0, b0=np.full(4, 40.0))
    cases.append(("LOCAL_OPTIMAL+QP m=4", 2, qp))
    return cases


def _loop_library(folder: Path) -> ctypes.CDLL:
    path = compile_core(
        folder / "libneurofmu_bench.so", daqp=daqp_sources(), extra=[str(_LOOP), f"-I{CSRC}"]
    )
    lib = load_library(path)
    lib.neurofmu_bench_step_ns.restype = ctypes.c_double
    lib.neurofmu_bench_step_ns.argtypes = [
        ctypes.c_void_p,
        ctypes.POINTER(ctypes.c_double),
        ctypes.c_double,
        ctypes.POINTER(ctypes.c_double),
        ctypes.c_long,
    ]
    return lib


def _c_loop_us(lib: ctypes.CDLL, core: NativeCore, start: list[float], count: int) -> float:
    """Best of 15 runs of the same ``count`` samples from ``start`` (on a shared virtual
    machine a run can lose 10-50 % to other guests for seconds at a time)."""
    best = float("inf")
    for _ in range(15):
        core.set_state(start)
        ns = lib.neurofmu_bench_step_ns(core.handle, core.inputs, DT, core.outputs, count)
        if ns < 0:
            return float("nan")
        best = min(best, ns / 1e3)
    return best


def main() -> None:
    """Print µs per sample of the C core, its ctypes call and the NumPy reference."""
    warnings.simplefilter("ignore")
    with tempfile.TemporaryDirectory(prefix="neurofmu_bench_") as tmp:
        lib = _loop_library(Path(tmp))
        print(
            "one controller sample, CPU time per call (C core timed in C; targets: n = 2 "
            "<= 0.5 us, n = 6 <= 3 us)"
        )
        print(
            f"{'case':<22}{'n':>3}{'C core':>10}{'ctypes':>10}{'NumPy':>11}"
            f"{'NumPy/C':>10}{'ctypes/C':>10}  target"
        )
        for label, n, config in _cases():
            m = _measurement(n)
            flat = np.concatenate([m.x, m.dx, m.x_ref, m.dx_ref, m.u_excitation, m.q, m.q_ref])
            core = NativeCore(config, lib, history_capacity_for(config, DT))
            core.reset(m.x)
            core.inputs[:] = flat.tolist()
            for _ in range(3):
                core.step_inputs(DT)
            start = core.get_state()
            c_us = _c_loop_us(lib, core, start, 20_000 if n == 2 else 5_000)
            core.set_state(start)
            ctypes_us = _cpu_us(lambda core=core: core.step_inputs(DT), 5_000)
            state = ControllerState.initial(config, m.x)
            numpy_us = _cpu_us(
                lambda config=config, state=state, m=m: controller_step(config, state, m, DT),
                300 if n == 2 else 100,
            )
            verdict = "ok" if c_us <= TARGET_US[n] else "above"
            print(
                f"{label:<22}{n:>3}{c_us:8.3f}us{ctypes_us:8.2f}us{numpy_us:9.1f}us"
                f"{numpy_us / c_us:9.0f}x{ctypes_us / c_us:9.1f}x  {verdict}"
            )


if __name__ == "__main__":
    main()
