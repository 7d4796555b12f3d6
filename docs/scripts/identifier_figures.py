"""Figures of docs/identifier.md.

Run ``.venv/bin/python docs/scripts/identifier_figures.py``; writes PNGs to ``docs/figures/``:

* ``identifier_remark6.png``: Remark 6 (exact matching) and the hold error of the learning law;
  the plant is the sampled network itself (activations, input held over each sample, exact
  solution with ``expm``).
* ``identifier_robot.png``: the Section 4 identification of the two-link arm (x = θ,
  τ = [7 sin t, 0], 100 s, 10-ms samples) with the paper's W⁰ and with the weights of the
  Remark 4 search started from random weights; it prints the RMS errors.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import scipy.linalg

from fmu_controller.activations import ActivationParameters, phi, sigma
from fmu_controller.identifier import IdentifierState, advance
from fmu_controller.identifier_config import IdentifierConfig, SingularWeightWarning
from fmu_controller.weight_search import search_initial_weights
from plant_models.dynamics import simulate
from plant_models.parameters import RobotParameters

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


def replay(config: IdentifierConfig, x: np.ndarray, u: np.ndarray, dx: np.ndarray, dt: float):
    """x̂(t_k) of the identifier run along recorded data."""
    state = IdentifierState.initial(config, x[0])
    x_hat = [state.x_hat]
    for k in range(u.shape[0]):
        state, _ = advance(config, state, x[k], u[k], dt, dx=dx[k])
        x_hat.append(state.x_hat)
    return np.array(x_hat)


def robot_identification() -> None:
    """Section 4 identification with the paper's W⁰ and with Remark 4 weights."""
    dt = 0.01
    run = simulate(RobotParameters(), lambda t, q, dq: [7.0 * math.sin(t), 0.0], 100.0, dt)
    x, u, dx = run.theta, run.tau[:-1], run.dtheta[:-1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularWeightWarning)
        paper = IdentifierConfig.paper()
        rng = np.random.default_rng(4)
        start = dataclasses.replace(
            paper,
            w1_0=rng.normal(size=(2, 2)),
            w2_0=3.0 * np.eye(2) + rng.normal(size=(2, 2)),
            r=2.0,
        )
        search = search_initial_weights(start, x, u, dt, dx=dx, max_windows=10)
        found = search.apply(start)
    print("Remark 4 window RMS errors [rad]:", np.round(search.window_errors, 4))
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for config, name in ((paper, "paper W⁰"), (found, "Remark 4 W⁰")):
        x_hat = replay(config, x, u, dx, dt)
        rms = np.sqrt(np.mean(np.sum((x_hat[1:] - x[1:]) ** 2, axis=1)))
        print(f"{name}: RMS identification error {rms:.3f} rad")
        for i, ax in enumerate(axes):
            ax.plot(run.time, x_hat[:, i], lw=0.8, label=f"θ̂{i + 1}, {name} (RMS {rms:.2f})")
    for i, ax in enumerate(axes):
        ax.plot(run.time, x[:, i], "k", lw=1.0, label=f"θ{i + 1} (plant)")
        ax.set_ylabel(f"θ{i + 1} [rad]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title("Section 4 identification, τ = [7 sin t, 0], series-parallel (84)")
    fig.tight_layout()
    fig.savefig(FIGURES / "identifier_robot.png", dpi=110)


def main() -> None:
    """Write the figures."""
    FIGURES.mkdir(exist_ok=True)
    robot_identification()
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
