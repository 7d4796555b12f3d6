"""Campaign figures: heat maps for 2-D grids, curves for 1-D grids, distributions for Monte Carlo.

Every figure is written as PNG and SVG. Cells/points show the summary metric of the bounded
runs (median over Monte Carlo samples in a grid cell); a grid cell whose runs all diverged or
failed is drawn as a grey cell marked with ``×``.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from cosim.sweep.campaign import Campaign

__all__ = ["plot_campaign"]


def _save(fig: Any, outdir: Path, stem: str) -> list[Path]:
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    for suffix in ("png", "svg"):
        path = outdir / f"{stem}.{suffix}"
        fig.savefig(path, dpi=120, bbox_inches="tight")
        paths.append(path)
    return paths


def _value(row: Mapping[str, Any], metric: str) -> float | None:
    v = row.get(metric)
    if row.get("status") != "ok" or not isinstance(v, int | float) or isinstance(v, bool):
        return None
    return float(v) if math.isfinite(v) else None


def _groups(rows: Sequence[Mapping[str, Any]], axis: str | None) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = {}
    for row in rows:
        out.setdefault("all" if axis is None else str(row.get(axis)), []).append(row)
    return out


def _unit(metric: str) -> str:
    """Unit suffix of the known metrics (SI, as in cosim.metrics)."""
    if metric.startswith(("rms_", "final_error")):
        return " [rad]"
    if metric == "max_abs_torque":
        return " [N·m]"
    if metric.endswith("wall_time_s"):
        return " [s]"
    return ""


def _label(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _heatmaps(campaign: Campaign, rows: Sequence[Mapping[str, Any]], axes: list[Any]) -> Any:
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.colors import LogNorm, Normalize

    metric, group_axis = campaign.metric, campaign.group_axis
    groups = _groups(rows, group_axis)
    ax_y, ax_x = axes
    fig, panels = plt.subplots(
        1, len(groups), figsize=(3.6 * len(groups) + 1.2, 3.4), squeeze=False, sharey=True
    )
    grids = {}
    for label, members in groups.items():
        cells: dict[tuple[int, int], list[float]] = {}
        for row in members:
            try:
                i = [_label(v) for v in ax_y.values].index(_label(row.get(ax_y.name)))
                j = [_label(v) for v in ax_x.values].index(_label(row.get(ax_x.name)))
            except ValueError:
                continue
            value = _value(row, metric)
            cells.setdefault((i, j), [])
            if value is not None:
                cells[(i, j)].append(value)
        grid = np.full((len(ax_y.values), len(ax_x.values)), np.nan)
        for (i, j), values in cells.items():
            if values:
                grid[i, j] = statistics.median(values)
        grids[label] = (grid, cells)
    finite = np.concatenate([g[np.isfinite(g)] for g, _ in grids.values()] or [np.array([])])
    positive = finite.size and finite.min() > 0
    if positive and finite.max() / finite.min() > 20:
        norm: Any = LogNorm(finite.min(), finite.max())
    else:
        norm = Normalize(finite.min() if finite.size else 0, finite.max() if finite.size else 1)
    image = None
    for panel, (label, (grid, cells)) in zip(panels[0], grids.items(), strict=True):
        panel.set_facecolor("0.85")
        image = panel.imshow(grid, origin="lower", aspect="auto", norm=norm, cmap="viridis")
        for (i, j), values in cells.items():
            if not values:
                panel.text(j, i, "×", ha="center", va="center", color="crimson", fontsize=12)
        panel.set_xticks(range(len(ax_x.values)), [_label(v) for v in ax_x.values], rotation=45)
        panel.set_yticks(range(len(ax_y.values)), [_label(v) for v in ax_y.values])
        panel.set_xlabel(ax_x.name)
        panel.set_title(label if group_axis is None else f"{group_axis} = {label}", fontsize=9)
    panels[0][0].set_ylabel(ax_y.name)
    if image is not None:
        fig.colorbar(
            image, ax=panels[0].tolist(), label=f"{metric}{_unit(metric)}, median of bounded runs"
        )
    fig.suptitle(f"{campaign.name}: {metric} (× = all runs diverged or failed)", fontsize=10)
    return fig


def _curves(campaign: Campaign, rows: Sequence[Mapping[str, Any]], axis: Any) -> Any:
    import matplotlib.pyplot as plt

    metric = campaign.metric
    fig, ax = plt.subplots(figsize=(6, 3.8))
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in axis.values)
    positions = list(axis.values) if numeric else list(range(len(axis.values)))
    log = True
    for label, members in _groups(rows, campaign.group_axis).items():
        xs, ys = [], []
        for pos, value in zip(positions, axis.values, strict=True):
            vals = [
                v
                for r in members
                if _label(r.get(axis.name)) == _label(value)
                and (v := _value(r, metric)) is not None
            ]
            if vals:
                xs.append(pos)
                ys.append(statistics.median(vals))
                log = log and min(vals) > 0
        ax.plot(xs, ys, "o-", label=label)
    if not numeric:
        ax.set_xticks(positions, [_label(v) for v in axis.values])
    if log:
        ax.set_yscale("log")
    ax.set_xlabel(axis.name)
    ax.set_ylabel(f"{metric}{_unit(metric)}, median of bounded runs")
    ax.grid(True, alpha=0.3)
    if campaign.group_axis:
        ax.legend(title=campaign.group_axis, fontsize=8)
    ax.set_title(campaign.name, fontsize=10)
    return fig


def _distribution(campaign: Campaign, rows: Sequence[Mapping[str, Any]]) -> Any:
    import matplotlib.pyplot as plt
    import numpy as np

    metric = campaign.metric
    groups = _groups(rows, campaign.group_axis)
    fig, ax = plt.subplots(figsize=(max(4.5, 1.4 * len(groups) + 2), 3.8))
    rng = np.random.default_rng(0)  # jitter of the points only
    data, labels = [], []
    for k, (label, members) in enumerate(groups.items()):
        values = [v for r in members if (v := _value(r, metric)) is not None]
        bounded = sum(r.get("status") == "ok" for r in members)
        labels.append(f"{label}\n{bounded}/{len(members)} bounded")
        data.append(values)
        if values:
            ax.plot(k + 1 + rng.uniform(-0.12, 0.12, len(values)), values, ".", alpha=0.5)
    ax.boxplot([d if d else [math.nan] for d in data], showfliers=False)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
    flat = [v for d in data for v in d]
    if flat and min(flat) > 0 and max(flat) / min(flat) > 20:
        ax.set_yscale("log")
    ax.set_ylabel(f"{metric}{_unit(metric)}, bounded runs")
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_title(f"{campaign.name}: Monte Carlo, {campaign.samples} samples per point", fontsize=10)
    return fig


def plot_campaign(
    campaign: Campaign, rows: Sequence[Mapping[str, Any]], outdir: str | Path
) -> list[Path]:
    """Write the campaign's figures into ``outdir`` (PNG and SVG each).

    Parameters
    ----------
    campaign : Campaign
    rows : sequence of Mapping
        The campaign's rows.
    outdir : str or Path

    Returns
    -------
    list of Path
        Files written: ``heatmap.*`` for a grid of 2 or more axes besides the group axis (over
        the last two, each cell the median over the other axes and the samples), ``curves.*``
        for a 1-D one, ``distribution.*`` when there are random axes.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    outdir = Path(outdir)
    axes = [a for a in campaign.grid if a.name != campaign.group_axis]
    written: list[Path] = []
    figures = []
    if len(axes) >= 2:  # the last two grid axes; cells aggregate over any others
        figures.append(("heatmap", _heatmaps(campaign, rows, axes[-2:])))
    elif len(axes) == 1:
        figures.append(("curves", _curves(campaign, rows, axes[0])))
    if campaign.random:
        figures.append(("distribution", _distribution(campaign, rows)))
    for stem, fig in figures:
        written += _save(fig, outdir, stem)
        plt.close(fig)
    return written
