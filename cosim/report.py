"""``neurofmu report``: ``reports/<name>/index.md`` with the metrics table, figures and verdicts.

The report reads every ``<run>.json`` / ``<run>.csv`` pair in a results folder. For each group
(``[report] group`` of the scenarios: B, C, D, V, ...) it draws θ1 and θ2 of the neurocontrol
run against its PD baseline (``[report] baseline``) as in the paper's Figures 2–7 and checks the
paper's claim -- the neurocontrol tracks better than PD after the robot changes -- with the RMS
errors over [t_change, T], printing "reproduced" or "not reproduced" with the numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .plots import plot_overview, plot_tracking
from .results import read_metadata, read_result

_COLUMNS = [
    ("rms_theta1_before", "RMS e1 [0,tc)"),
    ("rms_theta2_before", "RMS e2 [0,tc)"),
    ("rms_theta1_after", "RMS e1 [tc,T]"),
    ("rms_theta2_after", "RMS e2 [tc,T]"),
    ("final_error_theta1", "e1(T)"),
    ("final_error_theta2", "e2(T)"),
    ("max_abs_torque", "max abs tau (N·m)"),
    ("max_w2_distance", "max ‖W2−W2⁰‖"),
    ("dead_zone_fraction", "dead zone"),
]


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            return value
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        return f"{value:.4g}"
    return str(value)


def load_runs(results: Path) -> dict[str, dict[str, Any]]:
    """Metadata of every run in ``results`` (by scenario name)."""
    runs = {}
    for path in sorted(Path(results).glob("*.json")):
        try:
            meta = read_metadata(path)
        except (ValueError, OSError):
            continue
        if "scenario" in meta and path.with_suffix(".csv").is_file():
            meta["_csv"] = str(path.with_suffix(".csv"))
            runs[meta["scenario"]] = meta
    return runs


def _number(meta: Mapping[str, Any], key: str) -> float:
    value = meta.get("metrics", {}).get(key)
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _verdict(neuro: Mapping[str, Any], pd: Mapping[str, Any]) -> str:
    """Does the neurocontrol track better than PD after the change (paper's claim)?"""
    if neuro.get("failed"):
        return f"**not reproduced**: the run failed at initialization ({neuro.get('reason', '')})"
    if neuro.get("diverged"):
        return (
            f"**not reproduced**: the neurocontrol run diverged at t = "
            f"{_fmt(neuro.get('diverged_at'))} s ({neuro.get('reason', '')})"
        )
    parts, better = [], []
    for joint in (1, 2):
        a = _number(neuro, f"rms_theta{joint}_after")
        b = _number(pd, f"rms_theta{joint}_after")
        if math.isnan(a) or math.isnan(b):
            a = _number(neuro, f"rms_theta{joint}_before")
            b = _number(pd, f"rms_theta{joint}_before")
            window = "[0, T]"
        else:
            window = "[t_change, T]"
        parts.append(f"θ{joint}: RMS {_fmt(a)} vs PD {_fmt(b)} rad over {window}")
        better.append(a < b)
    word = (
        "**reproduced**"
        if all(better)
        else ("**partly reproduced**" if any(better) else "**not reproduced**")
    )
    return f"{word}: " + "; ".join(parts)


def write_report(results: Path, out: Path, *, title: str = "neurofmu report") -> Path:
    """Write ``out/index.md`` and its figures from the runs in ``results``.

    Parameters
    ----------
    results : Path
        Folder of ``<run>.csv`` / ``<run>.json`` pairs (``neurofmu run --out``).
    out : Path
        Report folder (``reports/<name>``), created if missing.
    title : str
        Heading of the page.

    Returns
    -------
    Path
        The ``index.md`` written.
    """
    runs = load_runs(results)
    out = Path(out)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    lines = [f"# {title}", ""]
    lines += [
        f"Results from `{results}`: {len(runs)} runs. Tracking errors e_i = θi − θi* (rad); "
        "t_c is the time the robot changes (480 s). Produced by `neurofmu report`.",
        "",
        "## Metrics",
        "",
        "| run | " + " | ".join(label for _, label in _COLUMNS) + " | diverged | µs/step |",
        "|---" * (len(_COLUMNS) + 3) + "|",
    ]
    for name, meta in runs.items():
        m = meta.get("metrics", {})
        diverged = f"at {_fmt(meta.get('diverged_at'))} s" if meta.get("diverged") else "no"
        cells = [_fmt(m.get(key)) for key, _ in _COLUMNS]
        lines.append(
            f"| {name} | " + " | ".join(cells) + f" | {diverged} | {_fmt(m.get('us_per_step'))} |"
        )
    lines.append("")
    groups: dict[str, list[str]] = {}
    for name, meta in runs.items():
        group = meta.get("report", {}).get("group")
        if group:
            groups.setdefault(str(group), []).append(name)
    lines += ["## Summary: what reproduces", ""]
    lines += _summary(runs, groups)
    lines += ["## Paper comparison", ""]
    for names in groups.values():
        neuros = [n for n in names if runs[n].get("report", {}).get("baseline") in runs]
        for name in neuros:
            meta = runs[name]
            rep = meta.get("report", {})
            base = rep["baseline"]
            lines += [f"### {rep.get('title', name)} ({rep.get('figure', 'no paper figure')})", ""]
            lines += [f"{meta.get('description', '')}", ""]
            lines += [
                f"- Paper's claim (robust, better than PD after the change): "
                f"{_verdict(meta, runs[base])}",
                "",
            ]
            result = read_result(Path(meta["_csv"]))
            baseline = read_result(Path(runs[base]["_csv"]))
            t_change = _t_change(meta)
            stop = float(meta.get("simulation", {}).get("stop_time", result["time"][-1]))
            pair = [
                (rep.get("title", name), result),
                (runs[base].get("report", {}).get("title", base), baseline),
            ]
            if meta.get("diverged"):  # zoom on the divergence
                zoom = max(5.0 * float(meta.get("diverged_at") or 0.0), 1.0)
                for joint in (1, 2):
                    stem = figures / f"{name}_theta{joint}_zoom"
                    plot_tracking(
                        pair,
                        joint,
                        stem,
                        title=f"θ{joint}: {rep.get('title', name)} (first {zoom:g} s)",
                        stop_time=zoom,
                    )
                    lines.append(f"![θ{joint} {name} zoom](figures/{stem.name}.png)")
            for joint in (1, 2):
                stem = figures / f"{name}_theta{joint}"
                plot_tracking(
                    [
                        (rep.get("title", name), result),
                        (runs[base].get("report", {}).get("title", base), baseline),
                    ],
                    joint,
                    stem,
                    t_change=t_change,
                    title=f"θ{joint}: {rep.get('title', name)} vs {base}",
                    stop_time=stop,
                )
                lines.append(f"![θ{joint} {name}](figures/{stem.name}.png)")
            lines.append("")
        others = [n for n in names if n not in neuros]
        for name in others:
            meta = runs[name]
            if name in {runs[n]["report"]["baseline"] for n in neuros}:
                continue
            rep = meta.get("report", {})
            stem = figures / f"{name}_overview"
            plot_overview(read_result(Path(meta["_csv"])), stem, title=rep.get("title", name))
            lines += [f"### {rep.get('title', name)}", "", meta.get("description", ""), ""]
            extra = _extra(meta)
            if extra:
                lines += [extra, ""]
            lines += [f"![{name}](figures/{stem.name}.png)", ""]
    lines += ["## Runs", ""]
    for name, meta in runs.items():
        comps = ", ".join(
            f"{c}: {v.get('model_name')} {v.get('guid')}" for c, v in meta["components"].items()
        )
        sim = meta.get("simulation", {})
        lines.append(
            f"- `{name}`: h = {sim.get('step_size')} s, T = {sim.get('stop_time')} s, "
            f"{sim.get('algorithm')}, wall {_fmt(meta.get('wall_time_s'))} s; {comps}"
            + (f"; overrides {meta['overrides']}" if meta.get("overrides") else "")
        )
    lines.append("")
    index = out / "index.md"
    index.write_text("\n".join(lines))
    return index


def _t_change(meta: Mapping[str, Any]) -> float | None:
    for comp in meta.get("components", {}).values():
        value = comp.get("parameters", {}).get("t_change")
        if isinstance(value, int | float):
            return float(value)
    return None


def _extra(meta: Mapping[str, Any]) -> str:
    if "weight_search" in meta:
        ws = meta["weight_search"]
        rows = ", ".join(
            f"window {w['loop']}: RMS ‖Δ‖ = {_fmt(w['rms_error'])}"
            + (f" ({w['reason']})" if w.get("reason") else "")
            for w in ws["windows"]
        )
        return (
            f"Remark-4 search: {rows}; accepted the weights of window {ws['accepted_loop']}: "
            f"W1⁰ = {_matrix(ws['accepted_W1_0'])}, W2⁰ = {_matrix(ws['accepted_W2_0'])} "
            "(paper: W1⁰ = [[0.51, 3.8], [−2.3, 1.51]], W2⁰ = [[3.12, −2.78], [5.52, −4.021]])."
        )
    if "matched_pd" in meta:
        mp = meta["matched_pd"]
        return (
            f"Effective gains of `{mp['reference']}`: Kp = {_matrix(mp['kp'])}, "
            f"Kd = {_matrix(mp['kd'])}."
        )
    return ""


def _matrix(rows: list[list[float]]) -> str:
    return "[" + ", ".join("[" + ", ".join(f"{v:.3g}" for v in row) + "]" for row in rows) + "]"


def _status(meta: Mapping[str, Any]) -> str:
    """How a run ended, in a few words."""
    if meta.get("failed"):
        return f"failed at initialization ({meta.get('reason', '')})"
    if meta.get("diverged"):
        return f"diverged at t = {_fmt(meta.get('diverged_at'))} s"
    return "completed"


def _summary(runs: Mapping[str, Mapping[str, Any]], groups: Mapping[str, list[str]]) -> list[str]:
    """One bullet per neurocontrol run with its verdict, plus the frozen/matched comparisons."""
    out = []
    for names in groups.values():
        for name in names:
            meta = runs[name]
            rep = meta.get("report", {})
            base = rep.get("baseline")
            if base in runs:
                out.append(f"- `{name}` ({rep.get('title', name)}): {_verdict(meta, runs[base])}")
            if "matched_pd" in meta:
                out.append(f"- `{name}` ({rep.get('title', name)}): {_extra(meta)}")
            other = rep.get("compare_with")
            if other not in runs:
                continue
            note = rep.get("note", f"`{other}` against `{name}`")
            pairs = [
                (_number(runs[other], f"rms_theta{j}_after"), _number(meta, f"rms_theta{j}_after"))
                for j in (1, 2)
            ]
            if any(math.isnan(v) for pair in pairs for v in pair):
                out.append(
                    f"- {note}: no comparison after the change (`{other}` "
                    f"{_status(runs[other])}, `{name}` {_status(meta)})"
                )
                continue
            cells = [
                f"θ{j}: {_fmt(a)} (`{other}`) vs {_fmt(b)} (`{name}`)"
                for j, (a, b) in enumerate(pairs, start=1)
            ]
            out.append(f"- {note}: RMS after the change " + "; ".join(cells) + " rad")
    out.append("")
    return out
