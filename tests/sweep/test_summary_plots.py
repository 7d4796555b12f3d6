"""Summary per group and the campaign figures."""

from __future__ import annotations

import math
from pathlib import Path

from cosim.sweep.campaign import parse_campaign
from cosim.sweep.plots import plot_campaign
from cosim.sweep.summary import format_summary, summarize


def rows() -> list[dict]:
    def row(group: str, status: str, value: float | None) -> dict:
        return {"scenario": group, "status": status, "rms_after": value}

    return [
        row("pd", "ok", 1.0),
        row("pd", "ok", 3.0),
        row("pd", "ok", 2.0),
        row("pd", "diverged", math.nan),
        row("pd", "error", None),
        row("neuro", "diverged", math.nan),
        row("neuro", "error", None),
    ]


def test_share_bounded_counts_runs_that_ran_and_statistics_use_bounded_runs() -> None:
    pd, neuro = summarize(rows(), "rms_after", "scenario")
    assert (pd.group, pd.runs, pd.ok, pd.diverged, pd.error) == ("pd", 5, 3, 1, 1)
    assert pd.share_bounded == 3 / 4  # the error run never ran: not in the denominator
    assert (pd.median, pd.worst) == (2.0, 3.0)
    assert neuro.share_bounded == 0.0
    assert math.isnan(neuro.median)
    text = format_summary([pd, neuro], "scenario")
    assert "75%" in text
    assert len(text.splitlines()) == 4


def test_figures_for_a_one_axis_grid_with_monte_carlo(tmp_path: Path) -> None:
    campaign = parse_campaign(
        {
            "campaign": {"name": "p", "scenario": "pd", "samples": 2},
            "grid": {"scenario": ["pd", "neuro"], "plant.D": [0.0, 1.0]},
            "random": {"plant.m": {"distribution": "uniform", "low": 1.0, "high": 2.0}},
        }
    )
    data = [
        {"scenario": s, "plant.D": d, "status": "ok", "rms_after": 0.1 + d + k}
        for s in ("pd", "neuro")
        for d in (0.0, 1.0)
        for k in (0.0, 0.5)
    ]
    written = plot_campaign(campaign, data, tmp_path)
    assert {p.name for p in written} == {
        "curves.png",
        "curves.svg",
        "distribution.png",
        "distribution.svg",
    }
    assert all(p.stat().st_size > 1000 for p in written)
