"""The report's section "A 6-joint arm": does the paper's method carry over to the UR5?

Reads the ``ur5_*`` runs of a results folder (``neurofmu demo`` writes them into ``arm/``) and
writes the ablation table at n = 6 (each compensator with learning on and frozen, the PD, the
model-based PD with gravity compensation and computed torque), two figures (the best and the
worst neurocontroller: per-joint |e| on a log axis, |τ_i| against its effort limit) and a
verdict computed from the numbers. RMS values are of the joint-error vector
‖θ − θ*‖ over [0, t_change) ("before") and [t_change, T] ("after").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..results import load_runs, read_result
from .report_format import fmt, partial_note

__all__ = ["ARM_SCENARIOS", "arm_rows", "arm_section", "run_arm_scenarios"]

#: (compensator label, learning-on run, frozen run) of the neurocontroller at n = 6
NEURO = (
    ("A exact (43)", "ur5_exact", "ur5_exact_frozen"),
    ("B finite difference (47)", "ur5_approximate", "ur5_approximate_frozen"),
    ("C sliding mode (61)", "ur5_sliding", "ur5_sliding_frozen"),
    ("D local optimal (78)", "ur5_local_optimal", "ur5_local_optimal_frozen"),
)
#: (label, run) of the baselines, all at the same 1 ms step and effort limits
BASELINES = (
    ("PD (87), per-joint gains", "ur5_pd"),
    ("PD + gravity compensation (model-based)", "ur5_pd_gravity"),
    ("computed torque (model-based, nominal)", "ur5_computed_torque"),
)
ARM_SCENARIOS = tuple(
    name
    for _, *names in (*NEURO, *BASELINES)
    for name in names  # type: ignore[misc]
)
UR5_URDF = Path(__file__).resolve().parents[2] / "plant_models" / "robots" / "ur5.urdf"


def run_arm_scenarios(dist: Path, out: Path, jobs: int = 1) -> int:
    """Build the n = 6 FMUs into ``dist`` (once) and run every ``ur5_*`` scenario into ``out``;
    returns the number of failed runs."""
    import build_fmu

    from ..runner import run_scenario
    from ..scenario import load_scenario

    if not all((dist / f).is_file() for f in ("NeuroControllerNative.fmu", "ur5.fmu")):
        argv = ["--dist", str(dist), "--n", "6", "--preset", "velocity", "--only", "native"]
        if build_fmu.main([*argv, "--plant", str(UR5_URDF)]):
            return len(ARM_SCENARIOS)
    failures = 0
    for name in ARM_SCENARIOS:
        record = run_scenario(load_scenario(name, dist=dist), out, progress=False)
        failures += int(record.failed or record.outcome.diverged)
    return failures


def _vector_rms(metrics: Mapping[str, Any], when: str, n: int) -> float:
    return math.sqrt(sum(float(metrics[f"rms_theta{i}_{when}"]) ** 2 for i in range(1, n + 1)))


def _torque_ratio(result: np.ndarray, torque: str, limits: np.ndarray) -> float:
    """max_i max_t |τ_i| / limit_i."""
    columns = [result[f"{torque}[{i + 1}]"] for i in range(len(limits))]
    return float(max(np.max(np.abs(c)) / lim for c, lim in zip(columns, limits, strict=True)))


def arm_rows(results: Path) -> list[dict[str, Any]]:
    """One row per ``ur5_*`` run found: label, variant, RMS before/after, torque ratio."""
    rows = []
    entries = [(label, "learning on", on) for label, on, _ in NEURO]
    entries += [(label, "frozen at W⁰", frozen) for label, _, frozen in NEURO]
    entries += [(label, "baseline", run) for label, run in BASELINES]
    runs = load_runs(results)
    for label, variant, run in entries:
        meta = runs.get(run)
        if meta is None:
            continue
        csv = Path(meta["_csv"])
        metrics = meta["metrics"]
        n = sum(1 for key in metrics if key.startswith("rms_theta") and key.endswith("_before"))
        limits = np.array(meta["components"]["controller"]["parameters"]["torque_limit"], float)
        torque = "controller.u" if "controller.u[1]" in read_result(csv).dtype.names else (
            "controller.tau"
        )  # fmt: skip
        rows.append(
            {
                "label": label,
                "variant": variant,
                "run": run,
                "csv": csv,
                "partial": partial_note(meta),
                "t_change": float(meta["components"]["plant"]["parameters"]["t_change"]),
                "n": n,
                "diverged": bool(metrics.get("diverged")),
                "before": _vector_rms(metrics, "before", n),
                "after": _vector_rms(metrics, "after", n),
                "joints_after": [float(metrics[f"rms_theta{i}_after"]) for i in range(1, n + 1)],
                "torque_ratio": _torque_ratio(read_result(csv), torque, limits),
                "limits": limits,
                "torque": torque,
                "us_per_step": float(metrics.get("us_per_step", math.nan)),
            }
        )
    return rows


def _figure(row: Mapping[str, Any], stem: Path, t_change: float) -> Path:
    """Per-joint |e| (log axis) and |τ_i| / limit_i of one run; returns the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    result = read_result(row["csv"])
    time = result["time"]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, constrained_layout=True)
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, row["n"]))
    for i in range(row["n"]):
        error = np.abs(result[f"plant.theta[{i + 1}]"] - result[f"reference.theta[{i + 1}]"])
        top.semilogy(
            time, np.maximum(error, 1e-12), color=colours[i], lw=0.8, label=f"joint {i + 1}"
        )
        ratio = np.abs(result[f"{row['torque']}[{i + 1}]"]) / row["limits"][i]
        bottom.plot(time, ratio, color=colours[i], lw=0.8)
    for axis in (top, bottom):
        axis.axvline(t_change, color="grey", ls=":", lw=1)
    bottom.axhline(1.0, color="red", ls="--", lw=1, label="effort limit")
    top.set_ylim(bottom=1e-6)
    top.set_ylabel("|θ_i − θ*_i| (rad)")
    bottom.set_ylabel("|τ_i| / limit_i")
    bottom.set_xlabel("t (s)")
    top.legend(ncol=6, fontsize=7, loc="upper right")
    bottom.legend(fontsize=7, loc="upper right")
    note = f"; {row['partial']}" if row["partial"] else ""
    change = f"payload 0 → 3 kg at t = {t_change:g} s{note}"
    top.set_title(f"UR5, {row['label']}, {row['variant']} ({change})")
    png = stem.with_suffix(".png")
    fig.savefig(png, dpi=110)
    fig.savefig(stem.with_suffix(".svg"))
    plt.close(fig)
    return png


def arm_section(results: Path, figures: Path) -> list[str]:
    """The markdown of "A 6-joint arm" (empty when the folder holds no ``ur5_*`` run)."""
    rows = arm_rows(results)
    if not rows:
        return []
    t_change = rows[0]["t_change"]
    lines = [
        "## A 6-joint arm",
        "",
        "The velocity-level neurocontroller at n = 6 (the native FMU with the velocity preset's "
        "defaults, joint by joint) on the UR5 plant FMU built from its URDF: a smooth reference "
        "moving every joint, viscous and Coulomb joint friction, a 3 kg payload picked up at "
        f"t = {t_change:g} s and the disturbance D sin(πt/3) from then on. Every controller runs "
        "at the same 1 ms step with the UR5's effort limits (150/150/150/28/28/28 N·m). RMS of "
        "‖θ − θ*‖ in rad; the torque column is max_i max_t |τ_i| / limit_i.",
        "",
        "| controller | variant | RMS before | RMS after | max torque / limit |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        ended = row["partial"] or ("diverged" if row["diverged"] else "")
        status = f" ({ended})" if ended else ""
        lines.append(
            f"| {row['label']}{status} | {row['variant']} | {fmt(row['before'])} | "
            f"{fmt(row['after'])} | {row['torque_ratio']:.2f} |"
        )
    neuro = [r for r in rows if r["variant"] == "learning on" and not r["diverged"]]
    lines.append("")
    if neuro:
        best = min(neuro, key=lambda r: r["after"])
        worst = max(neuro, key=lambda r: r["after"])
        for row, tag in ((best, "best"), (worst, "worst")):
            png = _figure(row, figures / f"arm_{tag}", t_change)
            lines += [f"![{tag}: {row['label']}](figures/{png.name})", ""]
        lines += _verdict(rows, best, worst)
    return lines


def _verdict(rows: list[dict[str, Any]], best: Mapping, worst: Mapping) -> list[str]:
    """One paragraph, every statement decided by the numbers of the table."""
    by = {(r["label"], r["variant"]): r for r in rows}
    base = {r["run"]: r for r in rows if r["variant"] == "baseline"}
    pd, ct = base.get("ur5_pd"), base.get("ur5_computed_torque")
    beats_pd = pd is not None and best["after"] < pd["after"]
    parts = [
        "**Verdict.** "
        + (
            "The paper's method carries over to the 6-joint arm at velocity level: "
            if beats_pd
            else "The paper's method does not carry over as configured: "
        )
        + f"the best compensator, {best['label']}, tracks with {fmt(best['after'])} rad after "
        f"the payload change"
        + (f", against {fmt(pd['after'])} rad for the PD" if pd else "")
        + (
            f" and {fmt(ct['after'])} rad for computed torque with the nominal model "
            f"({fmt(ct['after'] / best['after'])}× the best)"
            if ct
            else ""
        )
        + f"; the worst, {worst['label']}, with {fmt(worst['after'])} rad."
    ]
    if ct and ct["after"] > best["after"]:
        joint = int(np.argmax(ct["joints_after"]))
        parts.append(
            "Computed torque uses the nominal model, which knows neither the joint friction nor "
            f"the payload; most of its error is on joint {joint + 1} "
            f"({fmt(ct['joints_after'][joint])} rad), where the unknown Coulomb friction is "
            "large against the joint's small inertia, and its fixed gains do not integrate it "
            "away."
        )
    if best["label"][0] in "AB":
        parts.append(
            "The incremental laws (A), (B) cancel the unmodelled friction, payload and "
            "disturbance with the measured (or differenced) acceleration; they need no arm model "
            "beyond an input gain W2⁰ = 60·I above the UR5's largest M⁻¹ eigenvalue (about 63)."
        )
    ratios = []
    for label, _, _ in NEURO:
        on, frozen = by.get((label, "learning on")), by.get((label, "frozen at W⁰"))
        if on and frozen:
            ratios.append(f"{label.split()[0]} {fmt(frozen['after'] / on['after'])}")
    if ratios:
        parts.append(
            "What learning adds, RMS after the change frozen / learning on (a ratio): "
            + ", ".join(ratios)
            + "."
        )
    saturated = [f"{r['label']} ({r['variant']})" for r in rows if r["torque_ratio"] >= 1.0]
    parts.append(
        f"Runs whose torque reached an effort limit: {', '.join(saturated)}."
        if saturated
        else "No controller reached an effort limit."
    )
    return [" ".join(parts), ""]
