"""Cost of one controller step (identifier + control law + compensator) for n = 2.

Prints, per compensator, the CPU time (``time.process_time``: other jobs on the shared machine
do not count) of :func:`fmu_controller.controller.controller_step` (fused plain-float n = 2
step, with its wall-clock time beside it, and the NumPy path), of
:func:`~fmu_controller.controller.controller_step_flat` (the FMU's flat-list entry point) and of
the control part alone (:func:`~fmu_controller.controller.compute_control`), with ratios against
two baselines measured in the same run: one 2×2 NumPy matrix–vector product and one bare
:func:`fmu_controller.identifier.advance` call. For the constrained local optimal law (77) the
QP cost (one ``daqp.solve``, m = 4) is stated separately. Target of issue 4: ≤ 10 µs for A, B,
C and unconstrained D.
"""

from __future__ import annotations

import time
import timeit
import warnings
from collections.abc import Callable

import numpy as np

from fmu_controller import identifier as ident
from fmu_controller.compensators import local_optimal_constrained
from fmu_controller.controller import (
    Compensator,
    ControllerConfig,
    ControllerState,
    Measurement,
    compute_control,
    controller_step,
    controller_step_flat,
)

DT = 1e-3


TARGET_US = 10.0


def _best_us(
    fn: Callable[[], object], number: int = 3000, repeat: int = 7, timer=time.process_time
) -> float:
    """Best of ``repeat`` means over ``number`` calls, in µs (robust to a noisy shared machine).

    The default timer is the process CPU time: time other jobs take the CPU away does not count.
    """
    return min(timeit.repeat(fn, number=number, repeat=repeat, timer=timer)) / number * 1e6


def _measurement() -> Measurement:
    return Measurement(
        x=np.array([0.3, -0.2]),
        dx=np.array([0.1, 0.05]),
        x_ref=np.array([0.0, 0.4]),
        dx_ref=np.array([0.0, 0.1]),
        q=np.array([2.5, 0.7]),
        q_ref=np.array([3.0, 1.0]),
    )


def _warm_state(config: ControllerConfig, m: Measurement) -> ControllerState:
    state = ControllerState.initial(config, m.x)
    for _ in range(3):
        state, _ = controller_step(config, state, m, DT)
    return state


def main() -> None:
    """Print the per-step costs and their ratios against the baselines."""
    warnings.simplefilter("ignore")
    m = _measurement()
    mat, vec = np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([0.5, -0.5])
    base_matvec = _best_us(lambda: mat @ vec, number=20000)
    ref_cfg = ControllerConfig.velocity_level(Compensator.NONE)
    ref_state = _warm_state(ref_cfg, m)
    base_advance = _best_us(
        lambda: ident.advance(ref_cfg.identifier, ref_state.identifier, m.x, m.dx, DT)
    )
    print(
        f"baseline: 2x2 NumPy mat-vec {base_matvec:6.2f} us; "
        f"identifier.advance {base_advance:6.2f} us (CPU time per call)"
    )
    print(
        f"{'compensator':<22}{'step':>9}{'(wall)':>9}{'flat':>9}{'numpy':>10}{'control':>9}"
        f"{'/matvec':>9}{'/advance':>9}  target"
    )
    cases: list[tuple[str, ControllerConfig]] = [
        (comp.name, ControllerConfig.velocity_level(comp)) for comp in Compensator
    ]
    a0 = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    cases.append(
        (
            "LOCAL_OPTIMAL+QP(m=4)",
            ControllerConfig.velocity_level(Compensator.LOCAL_OPTIMAL, a0=a0, b0=np.full(4, 40.0)),
        )
    )
    flat_inputs = [
        value
        for name in ("x", "dx", "x_ref", "dx_ref", "u_excitation", "q", "q_ref")
        for value in getattr(m, name).tolist()
    ]
    for label, cfg in cases:
        state = _warm_state(cfg, m)
        fast = _best_us(lambda cfg=cfg, state=state: controller_step(cfg, state, m, DT))
        wall = _best_us(
            lambda cfg=cfg, state=state: controller_step(cfg, state, m, DT),
            timer=time.perf_counter,
        )
        flat = _best_us(
            lambda cfg=cfg, state=state: controller_step_flat(cfg, state, flat_inputs, DT)
        )
        slow = _best_us(
            lambda cfg=cfg, state=state: controller_step(cfg, state, m, DT, fast_path=False),
            number=1000,
        )
        control = _best_us(lambda cfg=cfg, state=state: compute_control(cfg, state, m))
        verdict = "ok" if fast <= TARGET_US else "above"
        print(
            f"{label:<22}{fast:7.2f}us{wall:7.2f}us{flat:7.2f}us{slow:8.2f}us{control:7.2f}us"
            f"{fast / base_matvec:9.1f}{fast / base_advance:9.2f}  {verdict}"
        )
    qp_cfg = cases[-1][1]
    delta, u1 = np.array([0.2, -0.1]), np.array([1.0, 2.0])
    qp = _best_us(
        lambda: local_optimal_constrained(
            delta, qp_cfg.local_optimal_weight, qp_cfg.r4, u1, qp_cfg.a0, qp_cfg.b0
        )
    )
    print(f"QP (77) alone, daqp, m = 4, n = 2: {qp:6.2f} us ({qp / base_matvec:.1f} mat-vecs)")


if __name__ == "__main__":
    main()
