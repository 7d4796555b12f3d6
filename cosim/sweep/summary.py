"""Per-group summary of a campaign: share of bounded runs, median and worst error."""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

__all__ = ["GroupSummary", "format_summary", "summarize", "write_summary"]


@dataclass(frozen=True)
class GroupSummary:
    """Summary of the runs sharing one value of the group axis (e.g. one compensator).

    Parameters
    ----------
    group : str
        Value of the group axis (``"all"`` without one).
    runs, ok, diverged, error : int
        Row counts by status.
    share_bounded : float
        ``ok / (ok + diverged)``: errors (runs that never ran) are not counted; NaN if none ran.
    median, worst : float
        Median and maximum of the metric over the bounded runs (NaN if none).
    metric : str
        Name of the summarised metric.
    """

    group: str
    runs: int
    ok: int
    diverged: int
    error: int
    share_bounded: float
    median: float
    worst: float
    metric: str


def _number(value: Any) -> float | None:
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    return None


def summarize(
    rows: Iterable[Mapping[str, Any]], metric: str, group_by: str | None
) -> list[GroupSummary]:
    """Summarise ``rows`` per value of ``group_by`` (in order of first appearance).

    Parameters
    ----------
    rows : iterable of Mapping
        Results-table rows.
    metric : str
        Metric column to summarise (e.g. ``"rms_after"``).
    group_by : str or None
        Column to group by; ``None`` gives one group ``"all"``.

    Returns
    -------
    list of GroupSummary
    """
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for row in rows:
        label = "all" if group_by is None else str(row.get(group_by))
        groups.setdefault(label, []).append(row)
    out = []
    for label, members in groups.items():
        status = [str(r.get("status")) for r in members]
        ok, diverged, error = (status.count(s) for s in ("ok", "diverged", "error"))
        numbers = [_number(r.get(metric)) for r in members if r.get("status") == "ok"]
        values = [v for v in numbers if v is not None]
        ran = ok + diverged
        out.append(
            GroupSummary(
                group=label,
                runs=len(members),
                ok=ok,
                diverged=diverged,
                error=error,
                share_bounded=ok / ran if ran else math.nan,
                median=statistics.median(values) if values else math.nan,
                worst=max(values) if values else math.nan,
                metric=metric,
            )
        )
    return out


def format_summary(summary: Sequence[GroupSummary], group_by: str | None) -> str:
    """Plain-text table of a summary (one line per group)."""
    head = f"{group_by or 'group':<24} {'runs':>5} {'ok':>5} {'div':>5} {'err':>5} "
    metric = summary[0].metric if summary else "metric"
    head += f"{'bounded':>8} {'median ' + metric:>20} {'worst ' + metric:>20}"
    lines = [head, "-" * len(head)]
    for s in summary:
        lines.append(
            f"{s.group[:24]:<24} {s.runs:>5} {s.ok:>5} {s.diverged:>5} {s.error:>5} "
            f"{s.share_bounded:>8.0%} {s.median:>20.4g} {s.worst:>20.4g}"
            if math.isfinite(s.share_bounded)
            else f"{s.group[:24]:<24} {s.runs:>5} {s.ok:>5} {s.diverged:>5} {s.error:>5} "
            f"{'-':>8} {'-':>20} {'-':>20}"
        )
    return "\n".join(lines)


def write_summary(summary: Sequence[GroupSummary], path: str | Path) -> Path:
    """Write the summary as CSV; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        fields = list(GroupSummary.__dataclass_fields__)
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        for s in summary:
            writer.writerow(asdict(s))
    return path
