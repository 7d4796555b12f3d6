"""Where does learning matter? The sweep behind the report's heat map of "learning on / frozen".

The campaign ``cosim/campaigns/learning_matters.toml`` runs the four velocity-level
compensators -- (43) exact, (47) finite difference, (61) sliding mode, (78) local optimal --
with the learning law (15) on and frozen at W⁰ on a short horizon. :data:`CONDITIONS` are the
sweep's other dimension: each is a set of ``[base]`` overrides of that campaign, run as its own
campaign through the sweep engine (:func:`cosim.sweep.run_campaign`) on one Dask client.

The quantity mapped is the ratio of the RMS tracking error after the robot change,
``rms_after(learning on) / rms_after(frozen)`` with ``rms_after = (Σᵢ RMS(θi − θi*)²)^½`` over
[t_change, T]: below 1 learning helps, near 1 it adds nothing.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

CAMPAIGN = Path(__file__).parents[1] / "campaigns" / "learning_matters.toml"
TABLE = "learning_map.csv"
COMPENSATORS = {
    "velocity": "A: exact (43)",
    "velocity_b": "B: finite difference (47)",
    "velocity_c": "C: sliding mode (61)",
    "velocity_d": "D: local optimal (78)",
}


@dataclass(frozen=True)
class Condition:
    """One column of the heat map: a name, a readable label and its campaign overrides."""

    name: str
    label: str
    overrides: tuple[str, ...] = ()


def _w2(scale: float) -> Condition:
    # r = s/2 < ‖s·I‖_F = √2·s keeps the projection (16) admissible: W2 may move by s/2
    return Condition(
        f"w2_{scale:g}",
        f"W2⁰ = {scale:g}·I",
        (f"controller.W2_0=[[{scale!r}, 0.0], [0.0, {scale!r}]]", f"controller.r={scale / 2!r}"),
    )


CONDITIONS: tuple[Condition, ...] = (
    Condition("configured", "as configured"),
    _w2(0.1),
    _w2(1.0),
    _w2(10.0),
    _w2(100.0),
    Condition("noise", "noise σ = 0.01", ("plant.noise_std=0.01",)),
    Condition("low_gain", "Λ = 0.5·I", ("controller.lambda_outer=[[0.5, 0.0], [0.0, 0.5]]",)),
)
"""The sweep: each compensator's own settings; W2⁰ = s·I (s = 0.1 … 100, r = s/2) far from or
near the robot's input gain M(θ)⁻¹ (eigenvalues ≈ 1.6–65 before the change, 0.4–16 after);
sensor noise N(0, 0.01²) on θ, θ̇, θ̈; the outer-loop gain Λ lowered from 2·I to 0.5·I."""

FIELDS = (
    "condition",
    "scenario",
    "learning",
    "status",
    "rms_before",
    "rms_after",
    "max_abs_torque",
    "diverged_at",
)


def run_learning_map(
    dist: Path,
    out_dir: Path,
    *,
    workers: int = 2,
    overrides: Sequence[str] = (),
    conditions: Sequence[Condition] = CONDITIONS,
    progress: bool = False,
) -> Path:
    """Run the campaign once per condition and write ``out_dir/learning_map.csv``.

    Parameters
    ----------
    dist : Path
        Folder with the FMUs.
    out_dir : Path
        Folder of the per-condition sweep tables and of the combined table.
    workers : int
        Dask worker processes (1 = the serial executor, no cluster).
    overrides : sequence of str
        Extra campaign overrides for every condition (e.g. ``simulation.stop_time=10``).
    conditions : sequence of Condition
        The heat map's columns (default :data:`CONDITIONS`).
    progress : bool
        Progress bar per condition.

    Returns
    -------
    Path
        The combined table (one row per condition, compensator and learning flag).
    """
    from contextlib import nullcontext

    from ..sweep import DaskExecutor, dask_client, load_campaign, run_campaign
    from ..sweep.scenario_runner import ScenarioRunner

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    context = dask_client(workers=workers) if workers > 1 else nullcontext(None)
    with context as client:
        executor = DaskExecutor(client) if client is not None else None
        for condition in conditions:
            campaign = load_campaign(
                CAMPAIGN,
                [
                    *condition.overrides,
                    *overrides,
                    f"campaign.name=learning-{condition.name}",
                    f"campaign.output={out_dir / f'learning-{condition.name}.csv'}",
                ],
            )
            runner = ScenarioRunner.for_campaign(campaign, dist=Path(dist))
            result = run_campaign(
                campaign, runner, executor=executor, fresh=True, progress=progress
            )
            rows += [_row(condition, row) for row in result.rows]
    path = out_dir / TABLE
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    return path


def _row(condition: Condition, row: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "condition": condition.name,
        "scenario": row["scenario"],
        "learning": bool(row["controller.learning"]),
        "status": row["status"],
        "rms_before": row.get("rms_before"),
        "rms_after": row.get("rms_after"),
        "max_abs_torque": row.get("max_abs_torque"),
        "diverged_at": row.get("diverged_at"),
    }


def read_learning_map(path: Path) -> list[dict[str, Any]]:
    """Rows of a table written by :func:`run_learning_map` (numbers as floats, NaN if empty)."""
    with Path(path).open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row["learning"] = row["learning"] == "True"
        for key in ("rms_before", "rms_after", "max_abs_torque", "diverged_at"):
            row[key] = _float(row.get(key))
    return rows


def _float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


@dataclass(frozen=True)
class Cell:
    """One heat-map cell: RMS ‖e‖ after (and before) the change with learning on and frozen."""

    on: float
    frozen: float
    on_status: str
    frozen_status: str
    on_before: float = math.nan
    frozen_before: float = math.nan

    @property
    def ratio(self) -> float:
        """``rms_after(on) / rms_after(frozen)``; NaN unless both runs are bounded."""
        if self.on_status != "ok" or self.frozen_status != "ok" or not self.frozen > 0.0:
            return math.nan
        return self.on / self.frozen

    @property
    def note(self) -> str:
        """The ratio as text, or which run did not stay bounded (diverged) or failed (error)."""
        on, frozen = self.on_status, self.frozen_status
        if on != "ok" and frozen != "ok":
            return f"both {on}" if on == frozen else f"learning {on}, frozen {frozen}"
        if on != "ok":
            return f"learning {on}"
        if frozen != "ok":
            return f"frozen {frozen}"
        return f"{self.ratio:.2g}"


def ratio_cells(rows: Iterable[Mapping[str, Any]]) -> dict[tuple[str, str], Cell]:
    """``{(scenario, condition): Cell}`` from the combined table's rows."""
    runs = {(r["scenario"], r["condition"], r["learning"]): r for r in rows}
    cells = {}
    for scenario, condition, learning in runs:
        if not learning or (scenario, condition, False) not in runs:
            continue
        on, frozen = runs[(scenario, condition, True)], runs[(scenario, condition, False)]
        cells[(scenario, condition)] = Cell(
            on["rms_after"],
            frozen["rms_after"],
            on["status"],
            frozen["status"],
            on.get("rms_before", math.nan),
            frozen.get("rms_before", math.nan),
        )
    return cells
