"""The report's findings: headline, ablation, where learning matters, identification verdict.

Each ``*_section`` function returns the Markdown lines of one section of ``index.md`` and adds
the figures it writes to the manifest (``{stem: manifest entry}``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..metrics import columns
from ..results import is_partial, read_result
from .ablation import (
    COMPENSATORS,
    MODEL_BASED,
    NOISY,
    OPTIONAL_VARIANTS,
    VARIANTS,
    AblationRow,
    on_frozen_ratio,
    rms_norm,
)
from .identification import gravity_load, input_gain_error, inverse_inertia_range
from .learning_map import COMPENSATORS as LM_COMPENSATORS
from .learning_map import CONDITIONS, TABLE, ratio_cells, read_learning_map
from .plots import plot_ratio_heatmap, plot_relative_error, plot_rms_summary
from .report_format import fmt, manifest_entry, marked, matrix, partial_note, status, t_change

# ------------------------------------------------------------------------------- headline


def _position_runs(runs: Mapping[str, Mapping[str, Any]]) -> list[tuple[str, Mapping[str, Any]]]:
    """The paper's position-level neurocontrol runs as printed (those with a PD baseline)."""
    return [
        (n, m)
        for n, m in runs.items()
        if m.get("report", {}).get("baseline") in runs
        and not m.get("report", {}).get("variant")
        and m.get("report", {}).get("figure")
    ]


def _ratio(value: float) -> str:
    """A ratio as a ratio: ``0.023`` -> ``0.023``, ``256.3`` -> ``256``; never a unit."""
    return fmt(value) if value < 10 else f"{value:.0f}"


def headline(
    runs: Mapping[str, Mapping[str, Any]],
    rows: list[AblationRow],
    cells: Mapping[tuple[str, str], Any],
) -> list[str]:
    """Three one-line verdicts (as printed, at velocity level, how much is learning), each
    decided by the numbers, then a small table of the velocity-level numbers behind them."""
    verdicts = [
        *_partial_sentence(runs),
        _printed_verdict(runs),
        _velocity_verdict(rows),
        _learning_verdict(rows, cells),
    ]
    lines = [f"- {v}" for v in verdicts if v]
    if not lines:
        lines = ["No neurocontrol runs with a baseline in these results: nothing to compare."]
    table = _headline_table(rows)
    return ["## Headline", "", *lines, *(["", *table] if table else []), ""]


def _printed_verdict(runs: Mapping[str, Mapping[str, Any]]) -> str:
    """Does the paper's position-level neurocontrol, as printed, stay bounded?"""
    printed = _position_runs(runs)
    if not printed:
        return ""
    diverged = [(n, m) for n, m in printed if m.get("diverged")]
    if len(diverged) < len(printed):
        names = ", ".join(marked(f"`{n}`", m) for n, m in printed if not m.get("diverged"))
        return (
            f"**As printed: {len(diverged)} of {len(printed)} position-level neurocontrol runs "
            f"diverge**; bounded: {names}."
        )
    times = ", ".join(f"`{n}` at {fmt(m.get('diverged_at'))} s" for n, m in diverged)
    pd = runs.get(printed[0][1]["report"]["baseline"], {})
    return (
        "**As printed: not reproduced.** The position-level neurocontrol (x = θ; (89), (90), "
        f"(92)) diverges in every run ({times}); PD 10/5 stays bounded (RMS ‖e‖ after the "
        f"change {fmt(rms_norm(pd, 'after'))} rad)."
    )


def _complete(row: AblationRow | None) -> bool:
    """A run with a finite RMS after the change that ran to its end."""
    return bool(row and row.meta and not is_partial(row.meta) and math.isfinite(row.after))


def _velocity_verdict(rows: list[AblationRow]) -> str:
    """At velocity level, does the neurocontrol beat PD 10/5 after the change, by how much?"""
    by = {(r.compensator, r.variant): r for r in rows}
    pd = by.get(("A", "PD 10/5"))
    on = [r for c in COMPENSATORS if _complete(r := by.get((c, "learning on")))]
    if not (on and _complete(pd)):
        return ""
    assert pd is not None
    better = [r for r in on if r.after < pd.after]
    word = (
        "reproduced"
        if len(better) == len(on)
        else ("partly reproduced" if better else "not reproduced")
    )
    best, worst = min(on, key=lambda r: r.after), max(on, key=lambda r: r.after)
    tracks = f"{fmt(best.after)} rad ({COMPENSATORS[best.compensator]})"
    if worst is not best:
        tracks += f" to {fmt(worst.after)} rad ({COMPENSATORS[worst.compensator]})"

    def ratios(baseline: AblationRow) -> str:
        """baseline / neurocontrol, from the worst run to the best."""
        ratio = _ratio(baseline.after / best.after)
        return ratio if worst is best else f"{_ratio(baseline.after / worst.after)} to {ratio}"

    text = (
        f"**At velocity level: {word}.** After the robot changes, the neurocontrol tracks with "
        f"RMS ‖e‖ = {tracks}, PD 10/5 with {fmt(pd.after)} rad: ratio PD 10/5 / neurocontrol "
        f"{ratios(pd)}"
    )
    model = by.get(("A", MODEL_BASED))
    if _complete(model):
        assert model is not None
        text += (
            f"; PD 10/5 with gravity compensation from the nominal model (model-based, "
            f"{_setting(model.meta or {})}) with {fmt(model.after)} rad: ratio model-based PD / "
            f"neurocontrol {ratios(model)}"
        )
    return text + "."


def _learning_verdict(rows: list[AblationRow], cells: Mapping[tuple[str, str], Any]) -> str:
    """How much of the result is learning: the on / frozen ratio per compensator."""
    ratios = {c: on_frozen_ratio(rows, c) for c in COMPENSATORS}
    ratios = {c: v for c, v in ratios.items() if math.isfinite(v)}
    if not ratios:
        return ""
    helps = [c for c, v in ratios.items() if v < 0.5]
    nothing = [c for c, v in ratios.items() if 0.8 <= v <= 1.25]
    listed = ", ".join(f"{c} {_ratio(v)}" for c, v in ratios.items())
    parts = [f"ratio of RMS ‖e‖ after the change, learning on / frozen at W⁰: {listed}"]
    if helps:
        parts.append(f"learning at least halves the error for {', '.join(helps)}")
    if nothing:
        parts.append(f"learning changes it by less than 25 % for {', '.join(nothing)}")
    if cells:
        halved = sum(1 for c in cells.values() if c.ratio < 0.5)
        parts.append(f"learning halves it in {halved} of the {len(cells)} cells of the sweep")
    return "**How much is learning:** " + "; ".join(parts) + "."


def _headline_table(rows: list[AblationRow]) -> list[str]:
    """RMS after the change per compensator and variant, the two ratios, and the conditions."""
    by = {(r.compensator, r.variant): r for r in rows}
    shown = [c for c in COMPENSATORS if (c, "learning on") in by and by[(c, "learning on")].meta]
    if not shown:
        return []
    model = any(r.meta for r in rows if r.variant == MODEL_BASED)
    variants = ["learning on", "frozen", "gain-matched PD", "PD 10/5"] + (
        [MODEL_BASED] if model else []
    )
    out = [
        "| compensator | learning on (rad) | frozen at W⁰ (rad) | gain-matched PD (rad) "
        "| PD 10/5 (rad) | "
        + ("PD + gravity, model-based (rad) | " if model else "")
        + "ratio on / frozen | ratio PD 10/5 / on |"
        + (" ratio model-based PD / on |" if model else ""),
        "|---|---|---|---|---|---|---|" + ("---|---|" if model else ""),
    ]

    def over(baseline: str, cell: Mapping[str, AblationRow | None]) -> str:
        on, base = cell["learning on"], cell[baseline]
        if on is None or base is None or not (_complete(on) and _complete(base)):
            return fmt(math.nan)
        return fmt(base.after / on.after)

    for c in shown:
        cell = {v: by.get((c, v)) for v in variants}
        value = {v: (r.after if r and r.meta else math.nan) for v, r in cell.items()}
        out.append(
            f"| {COMPENSATORS[c]} | "
            + " | ".join(_cell(cell[v], value[v]) for v in cell)
            + f" | {fmt(on_frozen_ratio(rows, c))} | {over('PD 10/5', cell)} |"
            + (f" {over(MODEL_BASED, cell)} |" if model else "")
        )
    conditions = _conditions(rows)
    out += [
        "",
        "RMS ‖e‖ = (RMS e1² + RMS e2²)^½ over [t_c, T]"
        + (f"; {conditions}" if conditions else "")
        + ".",
    ]
    return out


def _cell(row: AblationRow | None, value: float) -> str:
    """A table cell: the value, or why there is none (marked when partial)."""
    if row is None or row.meta is None:
        return "not run"
    if not math.isfinite(value):
        return status(row.meta)
    return fmt(value) + (" (partial)" if is_partial(row.meta) else "")


def _conditions(rows: list[AblationRow]) -> str:
    """The step and torque limit of each variant, where they differ (a fair comparison says so).

    A variant whose runs differ among themselves is named with its compensators in each group
    ("gain-matched PD (A, B): h = 5 ms ...").
    """
    seen: dict[str, dict[str, set[str]]] = {}
    for row in rows:
        if row.meta:
            seen.setdefault(_setting(row.meta), {}).setdefault(row.variant, set()).add(
                row.compensator
            )
    if len(seen) <= 1:
        return f"every run {next(iter(seen))}" if seen else ""
    every = (*VARIANTS, *OPTIONAL_VARIANTS)
    split = {v for v in every if sum(v in group for group in seen.values()) > 1}

    def named(variant: str, compensators: set[str]) -> str:
        return f"{variant} ({', '.join(sorted(compensators))})" if variant in split else variant

    order = {v: i for i, v in enumerate(every)}
    groups = sorted(seen.items(), key=lambda kv: min(order[v] for v in kv[1]))
    return "; ".join(
        ", ".join(named(v, group[v]) for v in sorted(group, key=order.__getitem__)) + f": {text}"
        for text, group in groups
    )


def _setting(meta: Mapping[str, Any]) -> str:
    """``h = 1 ms, |τ| ≤ 50 N·m`` of a run (its step and the controller's torque limit)."""
    h = meta.get("simulation", {}).get("step_size")
    parameters = meta.get("components", {}).get("controller", {}).get("parameters", {})
    limit = parameters.get("torque_limit")
    limits = {float(v) for v in (limit if isinstance(limit, list) else [limit]) if v is not None}
    finite = sorted(v for v in limits if math.isfinite(v) and v != 0.0)  # 0 and inf: none
    torque = f"|τ| ≤ {'/'.join(fmt(v) for v in finite)} N·m" if finite else "no torque limit"
    step = f"h = {fmt(1e3 * float(h))} ms" if isinstance(h, int | float) else "h unknown"
    return f"{step}, {torque}"


def _partial_sentence(runs: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """A first sentence naming the partial runs, whose numbers cover only the time they ran."""
    partial = [f"`{n}` ({partial_note(m)})" for n, m in runs.items() if is_partial(m)]
    if not partial:
        return []
    return [
        f"**{len(partial)} of these runs {'is' if len(partial) == 1 else 'are'} partial**, "
        "stopped before their end: "
        f"{', '.join(partial)}; their numbers below cover only the time they ran."
    ]


# ------------------------------------------------------------------------------- ablation


def ablation_section(rows: list[AblationRow]) -> list[str]:
    """The ablation table: a block per compensator with a run of its own (none: no section)."""
    ran = {r.compensator for r in rows if r.meta and r.variant not in ("PD 10/5", MODEL_BASED)}
    rows = [r for r in rows if r.compensator in ran]
    if not rows:
        return []
    out = [
        "## Ablation at velocity level: what the neural network adds",
        "",
        "Same robot, smoothed reference and change at 480 s (800 s, D = 1) for each compensator: "
        "the neurocontroller with learning on, with learning frozen at W⁰, a PD with the "
        "controller's own linearised gains, PD 10/5 as printed and PD 10/5 with gravity "
        "compensation from the nominal model (model-based: it knows the arm before its change; "
        "one run each, repeated in each block), and where it ran the neurocontroller with "
        "sensor noise. RMS ‖e‖ = (RMS e1² + RMS e2²)^½ in rad.",
        "",
        "| compensator | variant | run | RMS ‖e‖ [0,t_c) | RMS ‖e‖ [t_c,T] | max \\|τ\\| (N·m) "
        "| ratio on / frozen | outcome |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        ratio = on_frozen_ratio(rows, row.compensator) if row.variant == "learning on" else None
        out.append(
            f"| {COMPENSATORS[row.compensator]} | {row.variant} | "
            + (marked(f"`{row.run}`", row.meta or {}) if row.run else "–")
            + f" | {fmt(row.before)} | {fmt(row.after)} | {fmt(row.max_torque)} | "
            f"{fmt(ratio)} | {_outcome(row)} |"
        )
    out += [
        "",
        "ratio on / frozen (a ratio, not rad) < 1: learning improves the tracking after the "
        "change; ≈ 1: it adds nothing. The gain-matched PD's gains are Kp = −∂τ/∂θ, "
        "Kd = −∂τ/∂θ̇ of the controller at θ = θ*, θ̇ = 0 with W = W⁰ (`docs/cosim.md`, "
        f"effective linear gains). Steps and torque limits: {_conditions(rows)}. For (43) and "
        "(47) the law is incremental (τ_k = τ_{k−1} + [W2φ]⁻¹(…), feeding back the measured or "
        "differenced θ̈): its one-sample linearisation is what such a PD can copy, and no "
        "constant-gain PD reproduces the acceleration feedback — that PD is the comparison "
        "asked for, not an equivalent.",
        "",
        *_model_based_paragraph(rows),
        *_noise_paragraph(rows),
    ]
    return out


def _model_based_paragraph(rows: list[AblationRow]) -> list[str]:
    """The model-based PD before and after the change, against the best neurocontrol run and
    against PD 10/5 (how much of PD 10/5's error is its missing gravity term)."""
    by = {(r.compensator, r.variant): r for r in rows}
    model = next((r for r in rows if r.variant == MODEL_BASED and r.meta), None)
    on = [r for c in COMPENSATORS if _complete(r := by.get((c, "learning on")))]
    if model is None or not on or not _complete(model):
        return []
    best = min(on, key=lambda r: r.after)
    text = (
        "**Model-based PD.** PD 10/5 plus the gravity torque G(θ) of the nominal arm (the robot "
        f"before its change; {_setting(model.meta or {})}, the neurocontroller "
        f"{_setting(best.meta or {})}). Before the change, where its model is the robot, it "
        f"tracks with RMS ‖e‖ {fmt(model.before)} rad against {fmt(best.before)} rad for "
        f"{COMPENSATORS[best.compensator]} (ratio {fmt(model.before / best.before)}); after the "
        f"change, when the robot is no longer its model, {fmt(model.after)} rad against "
        f"{fmt(best.after)} rad (ratio {fmt(model.after / best.after)})"
    )
    pd = by.get((best.compensator, "PD 10/5"))
    if _complete(pd) and pd is not None and model.before > 0 and model.after > 0:
        text += (
            f". PD 10/5 without the gravity term has {fmt(pd.before)} rad before and "
            f"{fmt(pd.after)} rad after ({_setting(pd.meta or {})}): the nominal gravity term "
            f"divides its error by {fmt(pd.before / model.before)} before the change and by "
            f"{fmt(pd.after / model.after)} after"
        )
    return [text + ".", ""]


def _noise_paragraph(rows: list[AblationRow]) -> list[str]:
    """Each noisy-sensor run beside its clean twin: the RMS, the part that is the sensor noise
    itself, and the smallest error before the change (which noise-free θ̈ drives to ~1e-13)."""
    by = {(r.compensator, r.variant): r for r in rows}
    parts = []
    sigma = math.nan
    for c in COMPENSATORS:
        noisy, clean = by.get((c, NOISY)), by.get((c, "learning on"))
        if not (noisy and noisy.meta and clean and clean.meta):
            continue
        plant = noisy.meta.get("components", {}).get("plant", {}).get("parameters", {})
        sigma = float(plant.get("noise_std", math.nan))
        floor = math.sqrt(2.0) * sigma  # ‖n‖ of two joints' N(0, σ²) samples, RMS
        net = math.sqrt(max(noisy.after**2 - floor**2, 0.0)) if _complete(noisy) else math.nan
        text = (
            f"{COMPENSATORS[c]}: RMS ‖e‖ after the change {fmt(noisy.after)} rad with noise, "
            f"{fmt(clean.after)} rad without (ratio {fmt(noisy.after / clean.after)}); "
            f"net of the noise floor {fmt(net)} rad"
        )
        low_noisy, low_clean = _smallest_error(noisy.meta), _smallest_error(clean.meta)
        if math.isfinite(low_noisy) and math.isfinite(low_clean):
            text += (
                f"; the smallest recorded ‖e‖ before the change {fmt(low_noisy)} rad with noise, "
                f"{fmt(low_clean)} rad without"
            )
        parts.append(text)
    if not parts:
        return []
    return [
        f"**Sensor noise.** With N(0, σ²) noise, σ = {fmt(sigma)}, on the measured θ, θ̇ and θ̈ "
        "(the plant's `noise_std`): " + "; ".join(parts) + ". The RMS is of the measured "
        f"error, so the noise alone contributes √2·σ = {fmt(math.sqrt(2.0) * sigma)} rad to it "
        "('net of the noise floor' = (RMS² − 2σ²)^½). The noise sets the level the error "
        "settles to between the switches of θ2*: the ~1e-13 rad of the clean runs comes from a "
        "noise-free θ̈ (fed back by (43), differenced from θ̇ by (47)); the RMS over the run, "
        "dominated by the transients after each switch and by the change, moves much less.",
        "",
    ]


def _smallest_error(meta: Mapping[str, Any]) -> float:
    """min over [0, t_c) of ‖θ − θ*‖ in a run's recorded CSV (NaN without one)."""
    csv = meta.get("_csv")
    if not csv or not Path(csv).is_file():
        return math.nan
    result = read_result(Path(csv))
    thetas, refs = columns(result, "plant.theta"), columns(result, "reference.theta")
    if not thetas or len(thetas) != len(refs):
        return math.nan
    change = t_change(meta)
    if change is None:
        return math.nan
    before = result["time"] < change
    if not np.any(before):
        return math.nan
    error = np.sqrt(
        sum((result[c][before] - result[r][before]) ** 2 for c, r in zip(thetas, refs, strict=True))
    )
    return float(np.nanmin(error))


def _outcome(row: AblationRow) -> str:
    meta = row.meta
    if meta is None:
        return "not run"
    text = status(meta)
    mp = meta.get("matched_pd")
    if mp:
        eig = min(mp.get("kp_eigenvalues", [0.0]) + mp.get("kd_eigenvalues", [0.0]))
        kind = "indefinite" if eig < 0 else "positive semi-definite"
        text += f"; Kp = {matrix(mp['kp'])}, Kd = {matrix(mp['kd'])} ({kind})"
        if meta.get("diverged"):
            text += ": no stabilising PD with these gains"
        text += _gravity_note(meta, row.max_torque)
    return text


def _gravity_note(meta: Mapping[str, Any], max_torque: float) -> str:
    """Says so when a run's largest torque is below the gravity load at every θ* it tracks."""
    reference = meta.get("sources", {}).get("reference", {})
    if "theta1" not in reference or not math.isfinite(max_torque):
        return ""
    theta1, offset = float(reference["theta1"]), float(reference.get("offset", 0.0))
    amplitude = float(reference.get("amplitude", 0.0))
    plant = meta.get("components", {}).get("plant", {}).get("parameters", {})
    need = min(gravity_load(plant, (theta1, offset + s * amplitude)) for s in (1.0, -1.0))
    if max_torque >= need:
        return ""
    return (
        f"; its largest torque, {fmt(max_torque)} N·m, is below the {fmt(need)} N·m that "
        "gravity needs at θ* (nominal arm): it cannot hold the arm at the reference"
    )


# ------------------------------------------------------------------------ learning map


def learning_cells(results: Path) -> dict[tuple[str, str], Any]:
    table = results / "learning_map" / TABLE
    return ratio_cells(read_learning_map(table)) if table.is_file() else {}


def learning_section(
    cells: Mapping[tuple[str, str], Any], figures: Path, manifest: dict[str, Any]
) -> list[str]:
    if not cells:
        return []
    scenarios = [s for s in LM_COMPENSATORS if any(k[0] == s for k in cells)]
    conditions = [c for c in CONDITIONS if any(k[1] == c.name for k in cells)]
    ratios = np.full((len(scenarios), len(conditions)), np.nan)
    notes = [["" for _ in conditions] for _ in scenarios]
    for i, s in enumerate(scenarios):
        for j, c in enumerate(conditions):
            cell = cells.get((s, c.name))
            if cell is not None:
                ratios[i, j], notes[i][j] = cell.ratio, cell.note
    stem = figures / "learning_map"
    saved = plot_ratio_heatmap(
        ratios,
        notes,
        [LM_COMPENSATORS[s] for s in scenarios],
        [c.label for c in conditions],
        stem,
        title="RMS ‖e‖ after the change: learning on / frozen (blue: learning helps)",
    )
    manifest[stem.name] = manifest_entry(saved)
    out = [
        "## Where learning matters",
        "",
        "A sweep with the sweep engine (`cosim/campaigns/learning_matters.toml`, one campaign "
        "per condition, 2 Dask workers): each velocity-level compensator with learning on and "
        "frozen at W⁰, under each condition. Short horizon: the robot changes at 20 s, the RMS "
        "after the change is over [20 s, 40 s] (1 ms steps). Conditions: the compensator's own "
        "settings; W2⁰ = s·I for s = 0.1, 1, 10, 100 with r = s/2 (the robot's M(θ)⁻¹ has "
        "eigenvalues ≈ 1.6–65 before and 0.4–16 after the change); sensor noise σ = 0.01 on θ, "
        "θ̇, θ̈; a lower outer-loop gain Λ = 0.5·I (2·I otherwise).",
        "",
        f"![learning on / frozen](figures/{stem.name}.png)",
        "",
        "| compensator | " + " | ".join(c.label for c in conditions) + " |",
        "|---" * (len(conditions) + 1) + "|",
    ]
    for s in scenarios:
        cellrow = []
        for c in conditions:
            cell = cells.get((s, c.name))
            cellrow.append(
                "–" if cell is None else f"{cell.note} ({fmt(cell.on)} / {fmt(cell.frozen)})"
            )
        out.append(f"| {LM_COMPENSATORS[s]} | " + " | ".join(cellrow) + " |")
    out += [
        "",
        "Each cell: on / frozen (RMS ‖e‖ after the change with learning on / frozen, rad).",
        "",
        _learning_paragraph(cells),
        "",
    ]
    return out


def _learning_paragraph(cells: Mapping[tuple[str, str], Any]) -> str:
    def ratio(s: str, c: str) -> str:
        cell = cells.get((s, c))
        return cell.note if cell is not None else "–"

    def before(s: str, c: str) -> str:
        cell = cells.get((s, c))
        if cell is None:
            return "–"
        return f"{fmt(cell.on_before)} with learning, {fmt(cell.frozen_before)} frozen"

    return (
        "**Why.** The exact compensator (43) and its finite-difference form (47) cancel the "
        "model error with the measured (or differenced) acceleration: substituting (39)–(40) "
        "makes the law incremental, x̂ and W1 drop out, and only the input gain W2φ remains, "
        "which the projection (16) keeps within r of W2⁰. So the model's quality hardly "
        f"matters there: on / frozen is {ratio('velocity', 'configured')} (A) and "
        f"{ratio('velocity_b', 'configured')} (B) as configured and stays near 1 with noise "
        f"({ratio('velocity', 'noise')}) or Λ = 0.5·I ({ratio('velocity', 'low_gain')}); a W2⁰ "
        "too small for the incremental iteration to contract (1·I) makes learning worse "
        f"({ratio('velocity', 'w2_1')}), and no learning can repair it because W2 cannot leave "
        "the ball. The sliding-mode (61) and local-optimal (78) compensators do not use θ̈: "
        "U1 = [W2φ]⁻¹[ϕ − Ax* − W1σ] must itself cancel gravity, the changed inertia and the "
        "disturbance, and with W1 frozen at W1⁰ = 0 nothing does except the feedback U2. "
        "Learning W1 (unbounded by the projection) supplies that cancellation, so the ratio is "
        f"far below 1: {ratio('velocity_c', 'configured')} (C) and "
        f"{ratio('velocity_d', 'configured')} (D) as configured, "
        f"{ratio('velocity_c', 'noise')} and {ratio('velocity_d', 'noise')} with noise, "
        f"{ratio('velocity_c', 'low_gain')} and {ratio('velocity_d', 'low_gain')} with the "
        "lower outer-loop gain. Where W2⁰ = 100·I the input gain is far too large for C and D "
        "and learning, confined to the ball, cannot bring it down "
        f"({ratio('velocity_c', 'w2_100')}, {ratio('velocity_d', 'w2_100')}). The map is of "
        "the error after the change, on the heavy arm; before it, on the light arm, a small "
        "W2⁰ behaves differently: with W2⁰ = 10·I the RMS ‖e‖ before the change of (43) is "
        f"{before('velocity', 'w2_10')}, so the ratio below 1 in that column is the heavy "
        "arm's alone."
    )


# ---------------------------------------------------------------------- identification


def identification_section(
    runs: Mapping[str, Mapping[str, Any]], figures: Path, manifest: dict[str, Any]
) -> list[str]:
    out = ["## Identification verdict", ""]
    out += _identification_summary(runs)
    search = next((m for m in runs.values() if "weight_search" in m), None)
    if search:
        ws = search["weight_search"]
        out += [
            f"Remark-4 search (`{search['scenario']}`: windows of T0 = {fmt(ws.get('window'))} s "
            "of identification with τ1 = 7 sin t from "
            "seeded random weights; each window starts from the previous window's end weights):",
            "",
            "| window | ‖W2⁰‖_F | RMS ‖Δ‖ over the window | dead-zone fraction | note |",
            "|---|---|---|---|---|",
        ]
        for w in ws["windows"]:
            norm = float(np.linalg.norm(np.array(w["W2_0"], dtype=float)))
            note = []
            if w.get("projected_from_norm") is not None:
                note.append(
                    f"W2(T0) of the previous window had ‖·‖_F = {fmt(w['projected_from_norm'])}"
                    " ≤ r, projected to 1.1·r"
                )
            if w.get("reason"):
                note.append(str(w["reason"]))
            out.append(
                f"| {w['loop']} | {fmt(norm)} | {fmt(w['rms_error'])} | "
                f"{fmt(w.get('dead_zone_fraction'))} | {'; '.join(note) or '–'} |"
            )
        out += [
            "",
            f"Accepted: the initial weights of window {ws['accepted_loop']} "
            f"(W1⁰ = {matrix(ws['accepted_W1_0'])}, W2⁰ = {matrix(ws['accepted_W2_0'])}); "
            f"the search stopped because {ws.get('stop_reason', 'the error stopped decreasing')}"
            ". The paper's W1⁰ = [[0.51, 3.8], [−2.3, 1.51]], W2⁰ = [[3.12, −2.78], "
            "[5.52, −4.021]]. A rising dead-zone fraction means the error sits inside the dead "
            "zone (17) and learning has stopped: the search converges to its own dead zone.",
            "",
        ]
    ident = next(
        (
            m
            for m in runs.values()
            if m.get("report", {}).get("group") == "identification" and "weight_search" not in m
        ),
        None,
    )
    if ident:
        m = ident.get("metrics", {})
        run = marked(f"`{ident['scenario']}`", ident)
        out += [
            f"The identification run {run} (the paper's W⁰, "
            f"{fmt(ident.get('simulation', {}).get('stop_time'))} s): RMS θ1 − θ̂1 = "
            f"{fmt(m.get('rms_theta1_before'))} rad, θ2 − θ̂2 = "
            f"{fmt(m.get('rms_theta2_before'))} rad, dead zone active in "
            f"{fmt(m.get('dead_zone_fraction'))} of the samples.",
            "",
        ]
    curves = {}
    change = None
    for name in ("velocity", "velocity_frozen", "velocity_c", "velocity_d"):
        meta = runs.get(name)
        if meta is None or meta.get("diverged"):
            continue
        result = read_result(Path(meta["_csv"]))
        if not columns(result, "controller.w2"):
            continue
        comps = meta.get("components", {})
        curves[marked(meta.get("report", {}).get("title", name), meta)] = input_gain_error(
            result,
            comps.get("plant", {}).get("parameters", {}),
            comps.get("controller", {}).get("parameters", {}),
        )
        change = t_change(meta)
    if curves:
        stem = figures / "input_gain_error"
        saved = plot_relative_error(
            curves,
            stem,
            ylabel="‖W2φ − M⁻¹‖_F / ‖M⁻¹‖_F",
            t_change=change,
            title="Learned input gain W2φ(θ̇) against the robot's M(θ)⁻¹ (velocity level)",
        )
        manifest[stem.name] = manifest_entry(saved)
        stats = []
        for label, (t, value) in curves.items():
            pre = value[t < (change or math.inf)]
            post = value[t >= (change or math.inf)]
            stats.append(
                f"{label}: median {fmt(float(np.median(pre)) if pre.size else math.nan)} "
                f"before, {fmt(float(np.median(post)) if post.size else math.nan)} after"
            )
        lo, hi = inverse_inertia_range({}, after=False)
        lo2, hi2 = inverse_inertia_range({}, after=True)
        out += [
            f"![input gain error](figures/{stem.name}.png)",
            "",
            "Relative error of the learned input gain, ‖W2φ(θ̇) − M(θ)⁻¹‖_F / ‖M(θ)⁻¹‖_F: "
            + "; ".join(stats)
            + f". M(θ)⁻¹ has eigenvalues from {fmt(lo)} to {fmt(hi)} (rad/s²)/(N·m) for the "
            f"nominal arm and {fmt(lo2)} to {fmt(hi2)} after the change.",
            "",
        ]
    if not (search or ident or curves):
        return []  # no identification run and no velocity-level W2 recorded
    out += [
        "**What the identifier can and cannot represent.** The model (84) is first order, "
        "dx̂/dt = Ax̂ + W1σ(x) + W2φ(x)u with σ, φ of the measured x. At position level (x = θ) "
        "it says θ̇ is a function of θ and τ, but on the robot τ acts on θ̈ and θ̇ is a state of "
        "its own: no weights make (84) a model of the arm. What the Remark-4 search achieves "
        "is a small error on the one periodic excitation it is run on (RMS ‖Δ‖ down to the "
        "dead zone's size, where learning stops): a first-order model can at best fit that "
        "trajectory; it cannot hold the arm's second-order dynamics. At velocity level "
        "(x = θ̇) the structure is right (τ acts on dx/dt), yet W2φ(θ̇) depends on the rates, "
        "while M(θ)⁻¹ depends on θ2 and spans a 40:1 range of eigenvalues, and W1σ(θ̇) cannot "
        "represent gravity G(θ), a function of the angles; the projection (16) also keeps W2 "
        "within r of W2⁰ (‖W2 − W2⁰‖_F ≤ r < ‖W2⁰‖_F), so a W2⁰ off by a factor of two or more "
        "stays off. The identifier learns an average input gain and a rate-dependent drift "
        "that absorbs what the feedback leaves; it does not identify M(θ)⁻¹ (the relative "
        "error above never comes near 0, with or without learning), and it does not need to "
        "where the compensator cancels the model error with the measured acceleration: the "
        "exact compensator tracks best with the largest input-gain error.",
        "",
    ]
    return out


def _identification_summary(runs: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The verdict in one bold sentence with the numbers behind it."""
    parts = []
    ident = runs.get("identification")
    if ident and not ident.get("diverged"):
        m = ident.get("metrics", {})
        parts.append(
            f"with the paper's W⁰ the estimate misses θ by RMS {fmt(m.get('rms_theta1_before'))}"
            f" / {fmt(m.get('rms_theta2_before'))} rad (θ1 / θ2)"
        )
    search = runs.get("weight_search", {}).get("weight_search")
    if search:
        last = search["windows"][search["accepted_loop"] - 1]
        parts.append(
            f"the Remark-4 search reaches RMS ‖Δ‖ = {fmt(last['rms_error'])} with the dead zone "
            f"active {fmt(last.get('dead_zone_fraction'))} of the time, on the excitation it "
            "was run on"
        )
    if not parts:
        return []
    return [
        "**Verdict: the identifier does not identify the robot.** "
        + "; ".join(parts)
        + "; at velocity level the learned input gain W2φ stays far from M(θ)⁻¹ (figure below)"
        ", and the controllers that work best do not rely on it.",
        "",
    ]


# -------------------------------------------------------------------------- summary


def summary_figure(
    runs: Mapping[str, Mapping[str, Any]], figures: Path, manifest: dict[str, Any]
) -> list[str]:
    entries = []
    for name, meta in runs.items():
        if meta.get("report", {}).get("group") == "identification":
            continue
        value = rms_norm(meta, "after")
        if meta.get("failed"):
            note = "failed at start-up"
        elif is_partial(meta) and not math.isfinite(value):
            note = partial_note(meta)
        elif meta.get("diverged") and not math.isfinite(value):
            note = f"diverged at {fmt(meta.get('diverged_at'))} s"
        else:
            note = ""
        label = name + (
            " (model-based)" if meta.get("report", {}).get("variant") == MODEL_BASED else ""
        )
        entries.append((f"{label} (partial)" if is_partial(meta) else label, value, note))
    pd = runs.get("pd_velocity")
    reference = rms_norm(pd, "after") if pd else None
    if not any(math.isfinite(v) for _, v, _ in entries):
        return []
    stem = figures / "rms_after_change"
    saved = plot_rms_summary(entries, stem, reference=reference)
    manifest[stem.name] = manifest_entry(saved)
    return [
        "## Summary: RMS after the robot change",
        "",
        f"![RMS after the change](figures/{stem.name}.png)",
        "",
        "RMS ‖e‖ over [t_c, T] of every control run (log scale)"
        + ("; the dashed line is PD 10/5 at velocity level" if reference is not None else "")
        + ". Runs that diverged before the change have no bar.",
        "",
    ]
