"""Figures in the manner of the paper's Figures 2–7 (matplotlib, Agg backend, PNG and SVG).

- :func:`plot_tracking`: one joint angle θi against time with its reference θi*, the
  neurocontrol run against the PD run (Figs 2/3 for compensator B, 4/5 for C, 6/7 for D), with
  the robot change at t_change marked.
- :func:`plot_overview`: four panels of one run -- angles and references, torques, identification
  error ‖Δ‖ and ‖W2 − W2⁰‖.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .metrics import columns

FORMATS = ("png", "svg")


def _save(fig: plt.Figure, stem: Path, formats: Sequence[str] = FORMATS) -> list[Path]:
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        fig.savefig(path, dpi=130, bbox_inches="tight")
        paths.append(path)
    plt.close(fig)
    return paths


def plot_tracking(
    runs: Sequence[tuple[str, np.ndarray]],
    joint: int,
    stem: Path,
    *,
    theta: str = "plant.theta",
    reference: str = "reference.theta",
    t_change: float | None = None,
    title: str = "",
    stop_time: float | None = None,
) -> list[Path]:
    """θ_joint and θ*_joint against time for several runs (e.g. neurocontrol and PD).

    Parameters
    ----------
    runs : sequence of (label, result)
        Results to overlay; the reference is taken from the longest.
    joint : int
        1 or 2.
    stem : Path
        Output path without suffix; ``.png`` and ``.svg`` are written.
    theta, reference : str
        Signal names of the angle and the reference vectors.
    t_change : float, optional
        Time of the robot change (dotted vertical line).
    title : str
        Figure title.
    stop_time : float, optional
        Upper limit of the time axis.
    """
    fig, ax = plt.subplots(figsize=(8.0, 3.4))
    first = max((result for _, result in runs), key=len)  # the reference of the longest run
    ref = f"{reference}[{joint}]"
    styles = ["-", "-", "--", ":"]
    colors = ["tab:blue", "tab:red", "tab:green", "tab:purple"]
    for k, (label, result) in enumerate(runs):
        name = f"{theta}[{joint}]"
        if name in (result.dtype.names or ()):
            ax.plot(
                result["time"],
                result[name],
                styles[k % 4],
                color=colors[k % 4],
                lw=1.0,
                label=label,
            )
    if ref in (first.dtype.names or ()):
        ax.plot(first["time"], first[ref], "k--", lw=0.9, label=f"reference θ{joint}*")
    if t_change is not None and t_change < first["time"][-1]:
        ax.axvline(t_change, color="0.5", ls=":", lw=1.0)
        ax.text(t_change, ax.get_ylim()[1], " robot changes", va="top", fontsize=8, color="0.3")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(f"θ{joint} (rad)")
    if stop_time is not None:
        ax.set_xlim(0.0, stop_time)
    ax.set_title(title or f"joint {joint}")
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(loc="best", fontsize=8)
    return _save(fig, stem)


def plot_overview(result: np.ndarray, stem: Path, *, title: str = "") -> list[Path]:
    """Four panels of one run: angles with references, torques, ‖Δ‖, ‖W2 − W2⁰‖."""
    fig, axes = plt.subplots(4, 1, figsize=(8.0, 9.0), sharex=True)
    t = result["time"]
    first = ["plant.theta", "reference.theta"]
    if not columns(result, "reference.theta"):  # identification: show the estimate θ̂
        first.append("controller.x_hat")
    panels = [
        (first, "angle (rad)"),
        (["controller.u"], "torque τ (N·m)"),
        (["controller.identification_error"], "‖Δ‖ = ‖x̂ − x‖"),
        (["controller.w2_distance"], "‖W2 − W2⁰‖"),
    ]
    for ax, (signals, label) in zip(axes, panels, strict=True):
        for signal in signals:
            for name in columns(result, signal):
                ls = "--" if name.startswith(("reference", "controller.x_hat")) else "-"
                ax.plot(t, result[name], ls, lw=0.9, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(loc="best", fontsize=7)
    axes[-1].set_xlabel("time t (s)")
    axes[0].set_title(title)
    return _save(fig, stem)
