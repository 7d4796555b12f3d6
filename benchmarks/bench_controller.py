"""Cost of one controller step (identifier + control law + compensator) for n = 2.

Prints, per compensator, the time of :func:`fmu_controller.controller.controller_step` (plain-
float fast path and NumPy path) and of the control part alone
(:func:`~fmu_controller.controller.compute_control`), with ratios against two baselines measured
in the same run: one 2×2 NumPy matrix–vector product and one bare
:func:`fmu_controller.identifier.advance` call. For the constrained local optimal law (77) the
QP cost (one ``daqp.solve``, m = 4) is stated separately. Target of issue 4: ≤ 10 µs for A, B,
C and unconstrained D.
"""

from __future__ import annotations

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
)

DT = 1e-3


def _best_us(fn: Callable[[], object], number: int = 3000, repeat: int = 5) -> float:
    """Best of ``repeat`` means over ``number`` calls, in µs (robust to a noisy shared machine)."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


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
        f"identifier.advance {base_advance:6.2f} us"
    )
    print(
        f"{'compensator':<22}{'step fast':>11}{'step numpy':>12}{'control':>9}"
        f"{'/matvec':>9}{'/advance':>9}"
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
    for label, cfg in cases:
        state = _warm_state(cfg, m)
        fast = _best_us(lambda cfg=cfg, state=state: controller_step(cfg, state, m, DT))
        slow = _best_us(
            lambda cfg=cfg, state=state: controller_step(cfg, state, m, DT, fast_path=False),
            number=1000,
        )
        control = _best_us(lambda cfg=cfg, state=state: compute_control(cfg, state, m))
        print(
            f"{label:<22}{fast:9.2f}us{slow:10.2f}us{control:7.2f}us"
            f"{fast / base_matvec:9.1f}{fast / base_advance:9.2f}"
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
