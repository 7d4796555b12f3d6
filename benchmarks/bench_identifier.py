"""One identifier step (:func:`fmu_controller.identifier.advance`) for n = 2.

Prints the cost of the plain-float kernel (series-parallel, n = 2) and of the general NumPy
path, both measured in this run on the same inputs, and their ratio. Target: ≤ 10 µs per step.
"""

from __future__ import annotations

import dataclasses
import time
import timeit
import warnings

import numpy as np

from fmu_controller.identifier import IdentifierState, advance
from fmu_controller.identifier_config import IdentifierConfig, SingularWeightWarning

TARGET_US = 10.0


def _per_call_us(function, number: int, timer=time.process_time, repeat: int = 7) -> float:
    """Best of ``repeat`` runs of ``number`` calls, in µs per call.

    The default timer is the process CPU time, so that other jobs on this shared 2-core machine,
    which take the CPU away from the process, do not count; the best run is the least disturbed
    one. The wall-clock figure is printed beside it.
    """
    return min(timeit.repeat(function, number=number, repeat=repeat, timer=timer)) / number * 1e6


def main() -> None:
    """Print µs per ``advance`` call (paper configuration, dt = 10 ms) and the speed-up."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularWeightWarning)
        config = IdentifierConfig.paper()
        four_substeps = dataclasses.replace(config, substeps=4)
    state = IdentifierState.initial(config, np.zeros(2))
    x, u, dx, dt = np.array([0.4, -0.3]), np.array([7.0, 0.0]), np.array([0.2, 0.1]), 0.01
    cases = {
        "learning (outside dead zone)": (config, x, None),
        "learning, with measured dx": (config, x, dx),
        "inside dead zone": (config, state.x_hat + 0.01, None),
        "learning, substeps = 4": (four_substeps, x, dx),
    }
    print(
        f"identifier advance, n = 2, dt = 10 ms, CPU time per call "
        f"(target <= {TARGET_US} µs with substeps = 1)"
    )
    for name, (case, x_case, dx_case) in cases.items():

        def step(fast_path: bool, case=case, x_case=x_case, dx_case=dx_case) -> None:
            advance(case, state, x_case, u, dt, dx=dx_case, fast_path=fast_path)

        fast = _per_call_us(lambda step=step: step(True), 20_000)
        fast_wall = _per_call_us(lambda step=step: step(True), 20_000, timer=time.perf_counter)
        general = _per_call_us(lambda step=step: step(False), 2_000)
        verdict = "ok" if fast <= TARGET_US or case.substeps > 1 else "ABOVE TARGET"
        print(
            f"  {name:30s} float kernel {fast:6.2f} µs ({verdict}; wall {fast_wall:6.2f} µs)   "
            f"NumPy path {general:7.2f} µs   speed-up {general / fast:5.1f}x"
        )


if __name__ == "__main__":
    main()
