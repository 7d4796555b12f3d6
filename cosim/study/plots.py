"""Figures in the manner of the paper's Figures 2–7 (matplotlib, Agg backend, PNG and SVG).

- :func:`plot_tracking`: one joint angle θi against time with its reference θi*, the
  neurocontrol run against the PD run (Figs 2/3 for compensator B, 4/5 for C, 6/7 for D), with
  the robot change at t_change marked.
- :func:`plot_overview`: four panels of one run -- angles and references, torques, identification
  error ‖Δ‖ and ‖W2 − W2⁰‖.
- :func:`plot_control_run`: θ with θ*, the tracking error e = θ − θ* (and log |e|), and τ of a
  control run against its baselines, sharing the time axis (a diverged run over its lifetime).
- :func:`plot_rms_summary`: RMS after the robot change of every run, bars on a log axis, with
  PD 10/5 as the reference line.
- :func:`plot_ratio_heatmap`: the "learning on / frozen" map of :mod:`cosim.study.learning_map`.
- :func:`plot_relative_error`: curves of a relative error over time (W2φ against M(θ)⁻¹).

Every figure is checked before it is saved: each panel must show finite data
(:class:`EmptyFigureError` otherwise), and the ``plot_*`` functions except the two older ones
return a :class:`Saved` record (files, time range, points per panel) for the report's manifest.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..metrics import columns

FORMATS = ("png", "svg")


class EmptyFigureError(ValueError):
    """A figure panel would show no finite data (an empty figure is never written)."""


@dataclass(frozen=True)
class Saved:
    """A written figure: its files, the data's x range and the finite points of each panel."""

    paths: list[Path]
    x_range: tuple[float, float]
    points: list[int]


def _panel_points(ax: plt.Axes) -> int:
    """Finite data points drawn in a panel (lines, bars, images)."""
    count = 0
    for line in ax.get_lines():
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        count += int(np.count_nonzero(np.isfinite(x) & np.isfinite(y)))
    for patch in ax.patches:
        count += int(math.isfinite(patch.get_height()) and patch.get_height() > 0)
    for image in ax.images:
        count += int(np.count_nonzero(np.isfinite(np.ma.filled(image.get_array(), np.nan))))
    return count


def _checked_save(fig: plt.Figure, stem: Path, x_range: tuple[float, float]) -> Saved:
    """Save ``fig`` after checking that every panel shows finite data."""
    axes = [ax for ax in fig.axes if ax.get_visible() and ax.get_label() != "<colorbar>"]
    points = [_panel_points(ax) for ax in axes]
    if not points or min(points) == 0:
        plt.close(fig)
        raise EmptyFigureError(f"{stem.name}: a panel has no finite data (points {points})")
    return Saved(_save(fig, stem), x_range, points)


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
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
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
                ax.plot(t, result[name], ls, lw=0.9, label=readable(name))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    axes[-1].set_xlabel("time t (s)")
    axes[0].set_title(title)
    return _save(fig, stem)


_READABLE = {
    "plant.theta": "θ",
    "reference.theta": "θ*",
    "controller.x_hat": "x̂",
    "controller.u": "τ",
    "controller.identification_error": "‖Δ‖",
    "controller.w2_distance": "‖W2 − W2⁰‖",
    "plant.dtheta": "θ̇",
}


def readable(name: str) -> str:
    """A signal name as a reader knows it: ``plant.theta[1]`` → ``θ1``, ``reference.theta[2]`` →
    ``θ2*``, ``controller.x_hat[1]`` → ``x̂1``."""
    base, _, index = name.partition("[")
    symbol = _READABLE.get(base)
    if symbol is None:
        return name
    index = index.rstrip("]").replace(",", "")
    return symbol[:-1] + index + "*" if symbol.endswith("*") else symbol + index


_JOINT_COLORS = ("tab:blue", "tab:orange")
_RUN_STYLES = ("-", ":", "--", "-.")


def plot_control_run(
    runs: Sequence[tuple[str, np.ndarray]],
    stem: Path,
    *,
    t_change: float | None = None,
    title: str = "",
    stop_time: float | None = None,
    theta: str = "plant.theta",
    reference: str = "reference.theta",
    torque: str = "controller.u",
) -> Saved:
    """θ with θ*, e = θ − θ* (linear and log |e|) and τ of a control run and its baselines.

    Parameters
    ----------
    runs : sequence of (label, result)
        The run first (solid lines), then baselines (dotted, dashed); both joints of each.
    stem : Path
        Output path without suffix (PNG and SVG).
    t_change : float, optional
        Time of the robot change (dotted vertical line).
    title : str
        Figure title.
    stop_time : float, optional
        Right end of the time axis; default the first run's last recorded time, so that a
        diverged run is drawn over its own lifetime.
    """
    main = runs[0][1]
    end = float(stop_time if stop_time is not None else main["time"][-1])
    start = float(main["time"][0])
    fig, axes = plt.subplots(
        4, 1, figsize=(8.5, 8.6), sharex=True, gridspec_kw={"height_ratios": [1.2, 1, 1, 1]}
    )
    ax_theta, ax_err, ax_log, ax_tau = axes
    for k, (label, result) in enumerate(runs):
        keep = result["time"] <= end + 1e-12
        t = result["time"][keep]
        style = _RUN_STYLES[k % len(_RUN_STYLES)]
        lw = 1.1 if k == 0 else 0.9
        thetas, refs = columns(result, theta), columns(result, reference)
        for j, (c, r) in enumerate(zip(thetas, refs, strict=False)):
            color = _JOINT_COLORS[j % 2]
            if k == 0:  # reference under the run: wide and light in its joint's colour
                ax_theta.plot(
                    t,
                    result[r][keep],
                    color=color,
                    alpha=0.3,
                    lw=3.5,
                    zorder=1,
                    label=f"θ{j + 1}* (reference)",
                )
            error = result[c][keep] - result[r][keep]
            ax_theta.plot(
                t, result[c][keep], style, color=color, lw=lw, zorder=3, label=f"θ{j + 1}: {label}"
            )
            ax_err.plot(t, error, style, color=color, lw=lw, label=f"e{j + 1}: {label}")
            with np.errstate(divide="ignore"):
                ax_log.semilogy(
                    t, np.abs(error), style, color=color, lw=lw, label=f"|e{j + 1}|: {label}"
                )
        for j, c in enumerate(columns(result, torque)):
            ax_tau.plot(
                t,
                result[c][keep],
                style,
                color=_JOINT_COLORS[j % 2],
                lw=lw,
                label=f"τ{j + 1}: {label}",
            )
    # a diverging run would flatten the rest of its panel: symmetric log beyond the usual range
    for ax, usual, linear in ((ax_theta, 50.0, 5.0), (ax_err, 50.0, 5.0), (ax_tau, 1e3, 10.0)):
        top = max((_abs_max(ln) for ln in ax.lines), default=0.0)
        if top > usual:
            _symlog(ax, linear, top)
    ax_theta.set_ylabel("θ (rad)")
    ax_err.set_ylabel("e = θ − θ* (rad)")
    ax_log.set_ylabel("|e| (rad, log)")
    ax_tau.set_ylabel("τ (N·m)")
    ax_tau.set_xlabel("time t (s)")
    ax_theta.set_title(title)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.set_xlim(start, end)
        if t_change is not None and start < t_change < end:
            ax.axvline(t_change, color="0.4", ls=":", lw=1.0)
        if ax.lines:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    if t_change is not None and start < t_change < end:
        _label_change(ax_theta, t_change)
    return _checked_save(fig, stem, (start, end))


def _label_change(ax: plt.Axes, t_change: float) -> None:
    """Write "robot changes" at the top of ``ax`` at ``t_change`` (beside its dotted line)."""
    ax.text(
        t_change,
        1.0,
        " robot changes",
        transform=ax.get_xaxis_transform(),
        va="top",
        fontsize=8,
        color="0.3",
    )


def _symlog(ax: plt.Axes, linear: float, top: float) -> None:
    """Symmetric log y axis, linear within ±``linear``, a few ticks up to ±``top``."""
    from matplotlib.ticker import FixedLocator, FuncFormatter

    ax.set_yscale("symlog", linthresh=linear)
    first, last = math.ceil(math.log10(linear)), math.ceil(math.log10(top))
    step = max(1, math.ceil((last - first) / 3))
    powers = [10.0**k for k in range(first, last + 1, step)]
    if step > 1 and len(powers) > 1:  # ±linear sit one decade from 0 while the others are
        powers = powers[1:]  # `step` decades apart: their labels would overlap 0's
    ax.yaxis.set_major_locator(FixedLocator([-p for p in reversed(powers)] + [0.0] + powers))
    ax.yaxis.set_minor_locator(FixedLocator([]))
    ax.yaxis.set_major_formatter(
        FuncFormatter(lambda v, _: f"{v:.0e}" if abs(v) >= 1e3 else f"{v:g}")
    )


def _abs_max(line: plt.Line2D) -> float:
    values = np.abs(np.asarray(line.get_ydata(), dtype=float))
    values = values[np.isfinite(values)]
    return float(values.max()) if values.size else 0.0


def plot_rms_summary(
    entries: Sequence[tuple[str, float, str]],
    stem: Path,
    *,
    reference: float | None = None,
    reference_label: str = "PD 10/5",
    title: str = "RMS tracking error after the robot change",
) -> Saved:
    """Bars of RMS ‖e‖ after the change on a log axis; runs that did not get there are marked.

    Parameters
    ----------
    entries : sequence of (run, rms_after, note)
        ``rms_after`` NaN for a run that diverged or failed: no bar, ``note`` printed instead.
    reference : float, optional
        The PD 10/5 value, drawn as a horizontal line.
    """
    names = [e[0] for e in entries]
    values = np.array([e[1] for e in entries], dtype=float)
    finite = values[np.isfinite(values) & (values > 0)]
    if not finite.size:
        raise EmptyFigureError(f"{stem.name}: no run has an RMS after the change")
    fig, ax = plt.subplots(figsize=(9.0, 0.28 * len(entries) + 1.6))
    y = np.arange(len(entries))
    bars = np.where(np.isfinite(values), values, np.nan)
    ax.barh(y, bars, color=["tab:gray" if n.startswith("pd") else "tab:blue" for n in names])
    low = float(finite.min()) / 3.0
    for k, (_, value, note) in enumerate(entries):
        text = f" {value:.3g}" if math.isfinite(value) else f" {note}"
        ax.text(value if math.isfinite(value) else low, k, text, va="center", fontsize=7)
    if reference is not None and math.isfinite(reference):
        ax.axvline(
            reference,
            color="tab:red",
            ls="--",
            lw=1.0,
            label=f"{reference_label}: {reference:.3g} rad",
        )
        ax.legend(loc="lower right", fontsize=8)
    ax.set_xscale("log")
    ax.set_xlim(low, max(float(finite.max()), reference or 0.0) * 8.0)
    ax.set_yticks(y, names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("RMS ‖θ − θ*‖ over [t_change, T] (rad, log scale)")
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="x")
    return _checked_save(fig, stem, (low, float(finite.max())))


def plot_ratio_heatmap(
    ratios: np.ndarray,
    notes: Sequence[Sequence[str]],
    rows: Sequence[str],
    cols: Sequence[str],
    stem: Path,
    *,
    title: str = "",
) -> Saved:
    """Heat map of ratios on a log colour scale centred on 1, with the value or a note per cell.

    Parameters
    ----------
    ratios : np.ndarray
        Shape (len(rows), len(cols)); NaN where the ratio does not exist (a run diverged).
    notes : nested sequence of str
        The text of each cell (the ratio, or e.g. "frozen diverged").
    """
    from matplotlib.colors import LogNorm

    data = np.ma.masked_invalid(np.asarray(ratios, dtype=float))
    if data.count() == 0:
        raise EmptyFigureError(f"{stem.name}: no cell has a ratio")
    span = float(np.nanmax(np.abs(np.log10(np.clip(data.compressed(), 1e-6, None)))))
    span = max(span, 1.0)
    fig, ax = plt.subplots(figsize=(1.25 * len(cols) + 3.0, 0.7 * len(rows) + 1.8))
    cmap = plt.get_cmap("RdBu_r").copy()  # blue below 1: learning helps
    cmap.set_bad("0.85")
    image = ax.imshow(data, cmap=cmap, norm=LogNorm(10**-span, 10**span), aspect="auto")
    for i in range(len(rows)):
        for j in range(len(cols)):
            shade = cmap.get_bad() if np.ma.getmaskarray(data)[i, j] else image.to_rgba(data[i, j])
            ax.text(j, i, notes[i][j], ha="center", va="center", fontsize=8, color=_ink(shade))
    ax.set_xticks(range(len(cols)), cols, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(rows)), rows, fontsize=8)
    bar = fig.colorbar(image, ax=ax)
    bar.set_label("RMS after change: learning on / frozen (< 1: learning helps)", fontsize=8)
    bar.ax.set_label("<colorbar>")
    ax.set_title(title, fontsize=10)
    return _checked_save(fig, stem, (0.0, float(len(cols))))


def _ink(rgba: Sequence[float]) -> str:
    """Black text on a light colour, white on a dark one (relative luminance below 0.4)."""
    red, green, blue = rgba[:3]
    return "black" if 0.2126 * red + 0.7152 * green + 0.0722 * blue >= 0.4 else "white"


def plot_relative_error(
    curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
    stem: Path,
    *,
    ylabel: str,
    t_change: float | None = None,
    title: str = "",
) -> Saved:
    """Curves ``{label: (t, value)}`` of a relative error over time, log axis."""
    fig, ax = plt.subplots(figsize=(8.5, 3.6))
    start, end = math.inf, -math.inf
    for label, (t, value) in curves.items():
        ax.semilogy(t, value, lw=1.0, label=label)
        start, end = min(start, float(t[0])), max(end, float(t[-1]))
    if t_change is not None and start < t_change < end:
        ax.axvline(t_change, color="0.4", ls=":", lw=1.0)
        _label_change(ax, t_change)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return _checked_save(fig, stem, (start, end))
