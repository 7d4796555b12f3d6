"""``neurofmu report``: ``reports/<name>/index.md``, the answer to "what does the network add?".

The report reads every ``<run>.json`` / ``<run>.csv`` pair in a results folder (and the learning
map's table, if the demo wrote one) and writes, in this order: a headline of three one-line
verdicts and a small table (does the claim reproduce as printed; at velocity level, by what
ratio against PD 10/5; how much of it is learning), the velocity-level ablation
(:mod:`cosim.study.ablation`), the "where learning matters" heat map
(:mod:`cosim.study.learning_map`), the identification verdict
(:mod:`cosim.study.identification`), a summary bar figure (these sections are written by
:mod:`cosim.study.report_findings`), the metrics of every run with its columns explained, the
paper's claim run by run, and one figure per run (θ with θ*, e, log |e|, τ; a diverged run over
its own lifetime).
``figures/manifest.json`` records each figure's time range and points per panel.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..metrics import columns
from ..results import is_partial, load_runs, read_result
from .ablation import MODEL_BASED, ablation_rows
from .arm_report import arm_section
from .plots import plot_control_run, plot_overview
from .report_findings import (
    ablation_section,
    headline,
    identification_section,
    learning_cells,
    learning_section,
    summary_figure,
)
from .report_format import (
    fmt,
    manifest_entry,
    marked,
    matrix,
    partial_note,
    run_title,
    status,
    t_change,
)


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
    for role, meta in (("neurocontrol", neuro), ("PD", pd)):
        if is_partial(meta):
            return f"**not decided**: the {role} run is {partial_note(meta)}"
    if neuro.get("diverged"):
        return (
            f"**not reproduced**: the neurocontrol run diverged at t = "
            f"{fmt(neuro.get('diverged_at'))} s ({neuro.get('reason', '')})"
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
        parts.append(f"θ{joint}: RMS {fmt(a)} vs PD {fmt(b)} rad over {window}")
        better.append(a < b)
    word = (
        "**reproduced**"
        if all(better)
        else ("**partly reproduced**" if any(better) else "**not reproduced**")
    )
    return f"{word}: " + "; ".join(parts)


METRIC_NOTES = [
    "e_i = θi − θi* for control runs, e_i = θi − θ̂i (the identifier's estimate) for the "
    "identification runs (their `e =` column says which); t_c is the time the robot changes "
    "(480 s), T the end of the run.",
    "RMS e_i [0,t_c) and [t_c,T]: root mean square of e_i over the recorded samples before and "
    "after the change (– when the run did not reach the window).",
    "e_i(T): the error at the last recorded time (for a PD under gravity, its static offset).",
    "max |τ|: the largest joint torque over the run and both joints (N·m).",
    "max ‖W2−W2⁰‖: the largest Frobenius distance of the learned W2 from its initial value; "
    "the projection (16) keeps it ≤ r, so it shows whether learning reached the ball's edge "
    "(0 with learning frozen; PD runs carry an identifier too, learning alongside).",
    "dead zone: fraction of the samples in which the dead zone (17) stopped learning "
    "(‖Δ‖² ≤ η/λmin(Q0)).",
    "ended: `T` when the run reached its stop time, the time it diverged, or "
    "`partial: interrupted at t` for a run stopped before its end (Ctrl-C): its values cover "
    "only [0, t].",
]


def write_report(
    results: Path, out: Path, *, title: str = "neurofmu report", force: bool = False
) -> Path:
    """Write ``out/index.md`` and its figures from the runs in ``results``.

    Parameters
    ----------
    results : Path
        Folder of ``<run>.csv`` / ``<run>.json`` pairs (``neurofmu run --out``), optionally with
        the learning map's ``learning_map/learning_map.csv`` (``neurofmu demo``).
    out : Path
        Report folder (``reports/<name>``), created if missing; claimed for ``results`` first
        (:func:`claim_report_folder`).
    title : str
        Heading of the page.
    force : bool
        Replace a report made from another results folder.

    Returns
    -------
    Path
        The ``index.md`` written.

    Raises
    ------
    ReportError
        When ``out`` holds the report of another results folder (and not ``force``).
    """
    out = Path(out)
    claim_report_folder(results, out, force=force)
    runs = load_runs(results)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    manifest: dict[str, Any] = {}
    rows = ablation_rows(runs)
    cells = learning_cells(Path(results))
    arm_runs = Path(results) / "arm"  # neurofmu demo's; a folder of ur5_* runs is read as is
    sections = [
        *ablation_section(rows),
        *learning_section(cells, figures, manifest),
        *identification_section(runs, figures, manifest),
        *summary_figure(runs, figures, manifest),
        *_metrics_section(runs),
        *arm_section(arm_runs if arm_runs.is_dir() else Path(results), figures),
        *_paper_comparison(runs),
        *_run_figures(runs, figures, manifest),
        *_runs_list(runs),
    ]
    intro = _introduction(results, runs, sections)
    lines = [f"# {title}", "", *headline(runs, rows, cells), intro]
    (figures / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True))
    index = out / "index.md"
    index.write_text("\n".join([*lines, "", *sections]))
    return index


def _introduction(results: Path, runs: Mapping[str, Any], sections: list[str]) -> str:
    """Where the results come from, and the headings of the sections that follow."""
    count = f"{len(runs)} run{'s' if len(runs) != 1 else ''}"
    headings = [line[3:] for line in sections if line.startswith("## ")]
    return (
        f"Results from `{Path(results).name}`: {count}, produced by `neurofmu report`. "
        f"Sections: {'; '.join(headings)}."
    )


# -------------------------------------------------------------------------- metrics


_COLUMNS = [
    ("rms_theta1_before", "RMS e1 [0,t_c)"),
    ("rms_theta2_before", "RMS e2 [0,t_c)"),
    ("rms_theta1_after", "RMS e1 [t_c,T]"),
    ("rms_theta2_after", "RMS e2 [t_c,T]"),
    ("final_error_theta1", "e1(T)"),
    ("final_error_theta2", "e2(T)"),
    ("max_abs_torque", "max \\|τ\\| (N·m)"),
    ("max_w2_distance", "max ‖W2−W2⁰‖"),
    ("dead_zone_fraction", "dead zone"),
]


def _metrics_section(runs: Mapping[str, Mapping[str, Any]]) -> list[str]:
    out = [
        "## Metrics of every run",
        "",
        "| run | e = | " + " | ".join(label for _, label in _COLUMNS) + " | ended | µs/step |",
        "|---" * (len(_COLUMNS) + 4) + "|",
    ]
    for name, meta in runs.items():
        m = meta.get("metrics", {})
        error = "θ − θ̂" if meta.get("report", {}).get("group") == "identification" else "θ − θ*"
        cells = [fmt(m.get(key)) for key, _ in _COLUMNS]
        label = name + (" (model-based)" if _model_based(meta) else "")
        out.append(
            f"| {label} | {error} | " + " | ".join(cells) + f" | {_ended(meta)} | "
            f"{fmt(m.get('us_per_step'))} |"
        )
    out += ["", "Columns:", ""] + [f"- {note}" for note in METRIC_NOTES] + [""]
    return out


def _model_based(meta: Mapping[str, Any]) -> bool:
    """A baseline that uses the arm's nominal model (labelled so in every table)."""
    return meta.get("report", {}).get("variant") == MODEL_BASED


def _ended(meta: Mapping[str, Any]) -> str:
    """The "ended" cell: ``T``, the time it diverged, or the partial note (never ``T`` then)."""
    if meta.get("failed"):
        return "failed at start-up"
    if is_partial(meta):
        return partial_note(meta)
    return f"{fmt(meta.get('diverged_at'))} s" if meta.get("diverged") else "T"


def _paper_comparison(runs: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """A verdict per run that has a baseline among ``runs`` (no section when none has)."""
    out = []
    for name, meta in runs.items():
        rep = meta.get("report", {})
        base = rep.get("baseline")
        if base not in runs:
            continue
        frozen = meta.get("components", {}).get("controller", {}).get("parameters", {})
        if frozen.get("learning") is False:  # a comparison, not the paper's adaptive law
            verdict = _verdict(meta, runs[base]).split(": ", 1)[-1]
            out.append(
                f"- `{name}` ({rep.get('title', name)}; learning frozen, so not the paper's "
                f"adaptive controller and no verdict): {verdict}"
            )
        else:
            out.append(f"- `{name}` ({rep.get('title', name)}): {_verdict(meta, runs[base])}")
    return ["## The paper's claim, run by run", "", *out, ""] if out else []


# --------------------------------------------------------------------------- figures


def _run_figures(
    runs: Mapping[str, Mapping[str, Any]], figures: Path, manifest: dict[str, Any]
) -> list[str]:
    out = ["## Figures of every run", ""]
    for name, meta in runs.items():
        rep = meta.get("report", {})
        result = read_result(Path(meta["_csv"]))
        label, heading = marked(rep.get("title", name), meta), run_title(name, meta)
        if not len(result):
            out += [f"### {heading}", "", f"No figure: {status(meta)}.", ""]
            continue
        stem = figures / f"{name}"
        if columns(result, "reference.theta"):
            pair = [(label, result)]
            base = rep.get("baseline")
            coarse = ""
            if base in runs and base != name:
                baseline = read_result(Path(runs[base]["_csv"]))
                shown = np.count_nonzero(baseline["time"] <= result["time"][-1])
                if shown >= MIN_BASELINE_POINTS:
                    base_label = runs[base].get("report", {}).get("title", base)
                    pair.append((marked(base_label, runs[base]), baseline))
                else:  # a 0.1-s record over a sub-second lifetime would be a few segments
                    coarse = (
                        f" `{base}` is not overlaid: it has only {shown} recorded samples in "
                        "this window (see its own figure)."
                    )
            lifetime = "over its lifetime, every step recorded" if meta.get("diverged") else ""
            # a model-based baseline FMU outputs τ as controller.tau, the neurocontroller as u
            torque = "controller.u" if columns(result, "controller.u") else "controller.tau"
            saved = plot_control_run(
                pair,
                stem,
                torque=torque,
                t_change=t_change(meta),
                title=heading
                + (
                    f" (diverged at {fmt(meta.get('diverged_at'))} s)"
                    if meta.get("diverged")
                    else ""
                ),
            )
            manifest[stem.name] = manifest_entry(saved)
            out += [f"### {heading}", "", meta.get("description", ""), ""]
            if lifetime:
                out += [f"Drawn {lifetime} (t = 0 … {fmt(saved.x_range[1])} s).{coarse}", ""]
        else:
            plot_overview(result, stem, title=heading)
            out += [f"### {heading}", "", meta.get("description", ""), ""]
            extra = _extra(meta)
            if extra:
                out += [extra, ""]
        out += [f"![{name}](figures/{stem.name}.png)", ""]
    return out


MIN_BASELINE_POINTS = 20
"""A baseline is overlaid on a run's figure only with at least this many samples in its window."""


def _runs_list(runs: Mapping[str, Mapping[str, Any]]) -> list[str]:
    out = ["## Runs", ""]
    for name, meta in runs.items():
        comps = ", ".join(
            f"{c}: {v.get('model_name')} {v.get('guid')}" for c, v in meta["components"].items()
        )
        sim = meta.get("simulation", {})
        settings = [f"h = {sim.get('step_size')} s", f"T = {sim.get('stop_time')} s"]
        if sim.get("algorithm"):
            settings.append(str(sim["algorithm"]))
        out.append(
            f"- {marked(f'`{name}`', meta)}: {', '.join(settings)}, "
            f"wall {fmt(meta.get('wall_time_s'))} s; {comps}"
            + (f"; overrides {meta['overrides']}" if meta.get("overrides") else "")
        )
    out.append("")
    return out


def _extra(meta: Mapping[str, Any]) -> str:
    if "weight_search" in meta:
        ws = meta["weight_search"]
        rows = ", ".join(
            f"window {w['loop']}: RMS ‖Δ‖ = {fmt(w['rms_error'])}"
            + (f" ({w['reason']})" if w.get("reason") else "")
            for w in ws["windows"]
        )
        return (
            f"Remark-4 search: {rows}; accepted the weights of window {ws['accepted_loop']}: "
            f"W1⁰ = {matrix(ws['accepted_W1_0'])}, W2⁰ = {matrix(ws['accepted_W2_0'])} "
            "(paper: W1⁰ = [[0.51, 3.8], [−2.3, 1.51]], W2⁰ = [[3.12, −2.78], [5.52, −4.021]])."
        )
    return ""


# -- report folders: one results folder each ----------------------------------------------------

#: File in a report folder naming the results folder the report was made from.
SOURCE_FILE = "source.json"


class ReportError(InputError):
    """A report cannot be written (empty results folder, folder of another report)."""


def claim_report_folder(results: Path, out: Path, *, force: bool = False) -> None:
    """Make ``out`` the report folder of ``results``, or refuse.

    A report folder records the results folder it was made from (``source.json``). Reports
    from different results folders never overwrite one another: ``out`` must be new, or made
    from ``results``, unless ``force``. The claimed folder's old figures are removed, so that
    none is left orphaned by the new report.

    Raises
    ------
    ReportError
        When ``out`` holds a report made from another (or an unknown) results folder.
    """
    results, out = Path(results).resolve(), Path(out)
    source = out / SOURCE_FILE
    previous = None
    if source.is_file():
        try:
            previous = Path(json.loads(source.read_text())["results"])
        except (ValueError, KeyError, TypeError):
            previous = Path("<unreadable source.json>")
    elif (out / "index.md").exists():
        previous = Path("<unknown results folder>")
    if previous is not None and previous != results and not force:
        raise ReportError(
            f"{out}: holds the report of {previous}, not of {results}; choose another --name "
            "or pass --force to replace it"
        )
    out.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(out / "figures", ignore_errors=True)
    source.write_text(json.dumps({"results": str(results)}, indent=2) + "\n")


def require_runs(results: Path) -> None:
    """Raise :class:`ReportError` when ``results`` holds no run (nothing to report)."""
    if not Path(results).is_dir():
        raise ReportError(f"{results}: no such results folder")
    if not load_runs(results):
        raise ReportError(
            f"{results}: no runs in this folder (a run is a <name>.json + <name>.csv pair "
            f"written by `neurofmu run --out {results}`)"
        )
