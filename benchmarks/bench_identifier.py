"""One identifier step (:func:`fmu_controller.identifier.advance`) for n = 2.

Prints the cost of the plain-float kernel (series-parallel, n = 2) and of the general NumPy
path, both measured in this run on the same inputs, and their ratio. Target: ≤ 10 µs per step.
"""

from __future__ import annotations

import timeit
import warnings

import numpy as np

from fmu_controller.identifier import IdentifierState, advance
from fmu_controller.identifier_config import IdentifierConfig, SingularWeightWarning

TARGET_US = 10.0


def _per_call_us(function, number: int, repeat: int = 7) -> float:
    """Best of ``repeat`` runs of ``number`` calls, in µs per call (least disturbed by noise)."""
    return min(timeit.repeat(function, number=number, repeat=repeat)) / number * 1e6


def main() -> None:
    """Print µs per ``advance`` call (paper configuration, dt = 10 ms) and the speed-up."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularWeightWarning)
        config = IdentifierConfig.paper()
    state = IdentifierState.initial(config, np.zeros(2))
    x, u, dx, dt = np.array([0.4, -0.3]), np.array([7.0, 0.0]), np.array([0.2, 0.1]), 0.01
    cases = {
        "learning (outside dead zone)": (x, None),
        "learning, with measured dx": (x, dx),
        "inside dead zone": (state.x_hat + 0.01, None),
    }
    print(f"identifier advance, n = 2, substeps = {config.substeps} (target <= {TARGET_US} µs)")
    for name, (x_case, dx_case) in cases.items():

        def step(fast_path: bool, x_case=x_case, dx_case=dx_case) -> None:
            advance(config, state, x_case, u, dt, dx=dx_case, fast_path=fast_path)

        fast = _per_call_us(lambda step=step: step(True), 20_000)
        general = _per_call_us(lambda step=step: step(False), 2_000)
        verdict = "ok" if fast <= TARGET_US else "ABOVE TARGET"
        print(
            f"  {name:30s} float kernel {fast:6.2f} µs ({verdict})   "
            f"NumPy path {general:7.2f} µs   speed-up {general / fast:5.1f}x"
        )


if __name__ == "__main__":
    main()
