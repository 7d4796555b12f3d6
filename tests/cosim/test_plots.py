"""Figure details a reader sees: legends that tell the references apart, readable cell text,
tick labels that do not overlap."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import cosim.study.plots
from cosim.study.plots import plot_control_run, plot_ratio_heatmap


@pytest.fixture
def drawn(monkeypatch):
    """The figures the plot functions would save, drawn and kept open instead."""
    figures = []

    def keep(fig, stem, formats=()):
        fig.canvas.draw()
        figures.append(fig)
        return []

    monkeypatch.setattr(cosim.study.plots, "_save", keep)
    yield figures
    for fig in figures:
        cosim.study.plots.plt.close(fig)


def _run(torque: np.ndarray) -> np.ndarray:
    names = ["time", "plant.theta[1]", "plant.theta[2]", "reference.theta[1]"]
    names += ["reference.theta[2]", "controller.u[1]", "controller.u[2]"]
    result = np.zeros(len(torque), dtype=[(n, float) for n in names])
    result["time"] = np.linspace(0.0, 0.8, len(torque))
    result["plant.theta[1]"], result["plant.theta[2]"] = 0.5, -0.2
    result["reference.theta[1]"], result["reference.theta[2]"] = 3.0, 1.0
    result["controller.u[1]"], result["controller.u[2]"] = torque, -0.5 * torque
    return result


def test_the_two_references_have_legend_entries_of_their_own(drawn, tmp_path):
    plot_control_run([("run", _run(np.full(50, 5.0)))], tmp_path / "run")
    (fig,) = drawn
    legend = fig.axes[0].get_legend()
    styles = {
        text.get_text(): (tuple(line.get_color()) if not isinstance(line.get_color(), str)
                          else line.get_color(), line.get_alpha())
        for text, line in zip(legend.get_texts(), legend.get_lines(), strict=True)
    }  # fmt: skip
    assert styles["θ1* (reference)"] != styles["θ2* (reference)"]


def test_cell_text_is_white_on_the_darkest_cells_and_black_on_the_light_ones(drawn, tmp_path):
    ratios = np.array([[0.001, 1.0, math.nan], [1000.0, 0.9, 30.0]])
    notes = [["0.001", "1", "frozen diverged"], ["1000", "0.9", "30"]]
    plot_ratio_heatmap(ratios, notes, ["C", "D"], ["a", "b", "c"], tmp_path / "map")
    ax = drawn[0].axes[0]
    ink = {text.get_text(): text.get_color() for text in ax.texts}
    assert ink["0.001"] == ink["1000"] == "white"  # the darkest blue and red
    assert ink["1"] == ink["0.9"] == ink["frozen diverged"] == "black"


def test_the_torque_tick_labels_of_a_diverging_run_do_not_overlap(drawn, tmp_path):
    torque = 20.0 * np.sin(np.linspace(0.0, 60.0, 400))
    torque[-3:] = [1e5, -1e9, 3e12]  # the last steps of a run that diverges
    plot_control_run([("run", _run(torque))], tmp_path / "run")
    fig = drawn[0]
    ax = fig.axes[3]
    low, high = ax.get_ylim()
    renderer = fig.canvas.get_renderer()
    boxes = sorted(
        (label.get_window_extent(renderer) for label, tick in
         zip(ax.get_yticklabels(), ax.get_yticks(), strict=True)
         if low <= tick <= high and label.get_text()),
        key=lambda box: box.y0,
    )  # fmt: skip
    assert len(boxes) >= 3
    for below, above in itertools.pairwise(boxes):
        assert below.y1 <= above.y0, (below, above)
