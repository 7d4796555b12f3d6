"""Write the reference inputs and run options of our two FMUs (run once; the files are committed).

Usage::

    python tests/reference/generate_inputs.py
    neurofmu validate dist/TwoLinkRobot.fmu dist/NeuroController.fmu \\
        --reference tests/reference --update-reference --check regression

The signals are smooth, deterministic and cover both FMUs' inputs:

TwoLinkRobot, 0–3 s
    τ1 = 6 + 3 sin 2t N·m (about the gravity torque of the stretched arm), τ2 = 1.5 cos 3t N·m
    plus a 1 N·m step at t = 1.5 s (a repeated time row: the cross-check way to write a jump).
NeuroController, 0–3 s (open loop: the measurements do not respond to the control)
    the reference θ1* = 0.6 sin 0.8t, θ2* = 0.4 cos t rad with its derivatives, a measured
    motion that tracks it with an error of 0.1 rad, θ1 = θ1* + 0.1 sin 3t, θ2 = θ2* + 0.1 cos 2t,
    with its exact derivatives, an excitation u_e = (sin 2t, cos 3t) N·m (unused in control
    mode), and q = x, q* = x* (used at velocity level only). All parameters are at their start
    values. With this error the identification error crosses the dead-zone threshold (17) back
    and forth and both weights learn, while u and x̂ stay moderate (|u| < 140 N·m, |x̂| < 1.3).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _write(path: Path, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    rows = np.column_stack([columns[n] for n in names])
    text = ",".join(f'"{n}"' for n in names) + "\n"
    text += "".join(",".join(repr(float(v)) for v in row) + "\n" for row in rows)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def _opt(path: Path, stop: float, step: float, rtol: float, atol: float) -> None:
    path.write_text(
        f"StartTime, 0.0\nStopTime, {stop!r}\nStepSize, {step!r}\nRelTol, {rtol!r}\n"
        f"AbsTol, {atol!r}\n"
    )


def plant() -> None:
    """``TwoLinkRobot/TwoLinkRobot_in.csv`` and ``_ref.opt``."""
    before = np.round(np.arange(0.0, 1.5 + 1e-9, 0.05), 10)
    after = np.round(np.arange(1.5, 3.0 + 1e-9, 0.05), 10)
    t = np.concatenate([before, after])
    step = np.concatenate([np.zeros_like(before), np.ones_like(after)])
    folder = HERE / "TwoLinkRobot"
    _write(
        folder / "TwoLinkRobot_in.csv",
        {"time": t, "tau[1]": 6.0 + 3.0 * np.sin(2.0 * t), "tau[2]": 1.5 * np.cos(3.0 * t) + step},
    )
    _opt(folder / "TwoLinkRobot_ref.opt", 3.0, 0.01, 1e-6, 1e-9)


def controller() -> None:
    """``NeuroController/NeuroController_in.csv`` and ``_ref.opt``."""
    t = np.round(np.arange(0.0, 3.0 + 1e-9, 0.01), 10)
    x_ref = (0.6 * np.sin(0.8 * t), 0.4 * np.cos(t))
    dx_ref = (0.48 * np.cos(0.8 * t), -0.4 * np.sin(t))
    a = 0.1  # tracking-error amplitude (rad)
    x = (x_ref[0] + a * np.sin(3.0 * t), x_ref[1] + a * np.cos(2.0 * t))
    dx = (dx_ref[0] + 3.0 * a * np.cos(3.0 * t), dx_ref[1] - 2.0 * a * np.sin(2.0 * t))
    columns = {"time": t}
    for name, pair in (
        ("x", x),
        ("dx", dx),
        ("x_ref", x_ref),
        ("dx_ref", dx_ref),
        ("u_excitation", (np.sin(2.0 * t), np.cos(3.0 * t))),
        ("q", x),
        ("q_ref", x_ref),
    ):
        for i, values in enumerate(pair, start=1):
            columns[f"{name}[{i}]"] = values
    folder = HERE / "NeuroController"
    _write(folder / "NeuroController_in.csv", columns)
    _opt(folder / "NeuroController_ref.opt", 3.0, 0.01, 1e-6, 1e-9)


if __name__ == "__main__":
    plant()
    controller()
