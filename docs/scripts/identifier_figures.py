"""Figures of docs/identifier.md: Remark 6 (exact matching) and the hold error of the learning law.

Run ``.venv/bin/python docs/scripts/identifier_figures.py``; writes PNGs to ``docs/figures/``.
The plant is the sampled network itself (activations, input held over each sample, exact
solution with ``expm``), identified by :func:`fmu_controller.identifier.advance`.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import scipy.linalg

from fmu_controller.activations import ActivationParameters, phi, sigma
from fmu_controller.identifier import IdentifierState, advance
from fmu_controller.identifier_config import IdentifierConfig

FIGURES = Path(__file__).resolve().parents[1] / "figures"
W1_STAR = np.array([[0.5, 1.0], [-1.0, 0.8]])
W2_STAR = np.array([[2.5, 0.3], [-0.2, 1.8]])


def exact_matching_run(dt: float, t_end: float, measured_derivative: bool) -> np.ndarray:
    """Identification error ‖Δ(t_k)‖ of the Remark 6 set-up of the tests."""
    config = IdentifierConfig(
        a_matrix=np.diag([-1.5, -1.0]),
        activation=ActivationParameters.paper(2),
        k1p=np.diag([5.0, 2.0]),
        k2p=np.diag([5.0, 2.0]),
        eta=0.0,
        q0=np.eye(2),
        r=1.95,
        w1_0=np.zeros((2, 2)),
        w2_0=np.diag([3.0, 2.0]),
        input_bound=math.inf,
        series_parallel=True,
        substeps=1,
    )
    p = config.activation
    transition = scipy.linalg.expm(config.a_matrix * dt)
    gain = np.linalg.solve(config.a_matrix, transition - np.eye(2))
    x, state = np.array([0.5, -0.5]), IdentifierState.initial(config, np.zeros(2))
    errors = np.empty(round(t_end / dt))
    for k in range(errors.size):
        t = k * dt
        u = np.array([7.0 * math.sin(t), 3.0 * math.cos(1.7 * t)])
        forcing = W1_STAR @ sigma(x, p) + W2_STAR @ (phi(x, p) * u)
        dx = config.a_matrix @ x + forcing if measured_derivative else None
        state, info = advance(config, state, x, u, dt, dx=dx)
        errors[k] = info.identification_error
        x = transition @ x + gain @ forcing
    return errors


def main() -> None:
    """Write ``identifier_remark6.png``."""
    FIGURES.mkdir(exist_ok=True)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for dt in (0.01, 0.005):
        for measured, style in ((True, "-"), (False, "--")):
            errors = exact_matching_run(dt, 300.0, measured)
            hold = "first-order hold x + τẋ" if measured else "held x"
            t = np.arange(errors.size) * dt
            ax.semilogy(t, errors, style, lw=0.8, label=f"dt = {dt * 1e3:g} ms, {hold}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("‖Δ‖ = ‖x̂ − x‖")
    ax.set_title("Remark 6, exact matching (η = 0): Δ → O(dt²) with ẋ, O(dt) with held x")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(FIGURES / "identifier_remark6.png", dpi=110)


if __name__ == "__main__":
    main()
