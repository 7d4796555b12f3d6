"""Mechanics of the report: the ablation's rows, non-empty figures, diverged runs over their
lifetime, the learning map's cells. Short horizons (≤ 1 s of simulated time per run)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cosim.cli import DEMO_SCENARIOS
from cosim.runner import run_scenario
from cosim.scenario import load_scenario
from cosim.study.ablation import COMPENSATORS, MODEL_BASED, NOISY, VARIANTS, ablation_rows
from cosim.study.learning_map import (
    CONDITIONS,
    Cell,
    ratio_cells,
    read_learning_map,
    run_learning_map,
)
from cosim.study.plots import EmptyFigureError, plot_control_run
from cosim.study.report import write_report


def test_the_demo_has_a_run_for_every_compensator_and_variant_of_the_ablation():
    runs = {name: {"report": load_scenario(name).report, "metrics": {}} for name in DEMO_SCENARIOS}
    rows = ablation_rows(runs)
    noisy = {"A", "B"}  # the compensators that feed back a measured or differenced θ̈
    assert [(r.compensator, r.variant) for r in rows] == [
        (c, v) for c in COMPENSATORS for v in (*VARIANTS, *([NOISY] if c in noisy else []))
    ]
    assert all(r.run in DEMO_SCENARIOS for r in rows)
    # one PD 10/5 and one model-based run shared by the four blocks, the others distinct
    shared = ("PD 10/5", MODEL_BASED)
    assert [len({r.run for r in rows if r.variant == v}) for v in shared] == [1, 1]
    others = [r.run for r in rows if r.variant not in shared]
    assert len(set(others)) == len(others) == 12 + 2


def test_a_figure_without_finite_data_is_refused(tmp_path):
    dtype = [
        (n, float) for n in ("time", "plant.theta[1]", "reference.theta[1]", "controller.u[1]")
    ]
    result = np.zeros(5, dtype=dtype)
    result["time"] = np.arange(5.0)
    result["plant.theta[1]"] = np.nan
    with pytest.raises(EmptyFigureError):
        plot_control_run([("run", result)], tmp_path / "empty")
    assert not (tmp_path / "empty.png").exists()


@pytest.mark.timeout(300)
def test_report_figures_show_data_and_a_diverged_run_spans_its_lifetime(fmu_dist, tmp_path):
    results = tmp_path / "results"
    runs = {
        "neuro_d": 1.0,  # diverges at ≈ 0.5 s
        "pd_d": 1.0,
        "velocity": 0.6,
        "velocity_frozen": 0.6,
        "pd_velocity": 0.6,
        "pd_matched_velocity_d": 0.6,
    }
    for name, stop in runs.items():
        overrides = ["plant.t_change=0.3", "simulation.output_interval=0.01"]
        if name == "neuro_d":
            overrides = []  # coarse 0.1-s record: the re-run fills it in
        run_scenario(load_scenario(name, overrides, dist=fmu_dist, stop_time=stop), results)
    index = write_report(results, tmp_path / "report", title="t")
    text = index.read_text()
    assert text.startswith("# t\n\n## Headline")
    headline = text.split("## Headline\n\n", 1)[1].split("\n\n", 1)[0].splitlines()
    # the three questions, one line each, answered with numbers
    assert [line.split("**")[1].split(":")[0] for line in headline] == [
        "As printed",
        "At velocity level",
        "How much is learning",
    ]
    assert all(any(ch.isdigit() for ch in line) for line in headline)
    assert "None" not in text
    ablation = text.split("\n## Ablation", 1)[1].split("\n## ", 1)[0]
    assert ablation.count("| A: exact (43) |") == 5  # the five variants of compensator A
    manifest = json.loads((index.parent / "figures" / "manifest.json").read_text())
    for name in (*runs, "rms_after_change"):
        assert name in manifest
        assert min(manifest[name]["points"]) > 0, name
        assert (index.parent / "figures" / f"{name}.png").stat().st_size > 0
    diverged = json.loads((results / "neuro_d.json").read_text())
    assert diverged["diverged"]
    start, end = manifest["neuro_d"]["x_range"]
    assert start == 0.0
    assert end == pytest.approx(diverged["diverged_at"])  # its own lifetime, not 0 … T
    h = diverged["simulation"]["step_size"]
    assert manifest["neuro_d"]["points"][1] >= 2 * round(end / h)  # e1, e2 at every step
    assert manifest["velocity"]["x_range"] == [0.0, pytest.approx(0.6)]


def test_cells_give_the_ratio_only_when_both_runs_are_bounded():
    rows = [
        {
            "scenario": "velocity_d",
            "condition": "c",
            "learning": True,
            "status": "ok",
            "rms_after": 0.1,
        },
        {
            "scenario": "velocity_d",
            "condition": "c",
            "learning": False,
            "status": "ok",
            "rms_after": 0.8,
        },
        {
            "scenario": "velocity",
            "condition": "c",
            "learning": True,
            "status": "ok",
            "rms_after": 0.1,
        },
        {
            "scenario": "velocity",
            "condition": "c",
            "learning": False,
            "status": "diverged",
            "rms_after": math.nan,
        },
    ]
    cells = ratio_cells(rows)
    assert cells[("velocity_d", "c")].ratio == pytest.approx(0.125)
    assert math.isnan(cells[("velocity", "c")].ratio)
    assert cells[("velocity", "c")].note == "frozen diverged"
    assert Cell(1.0, 1.0, "diverged", "diverged").note == "both diverged"
    assert Cell(1.0, 1.0, "error", "ok").note == "learning error"  # a failed run is no divergence


@pytest.mark.timeout(300)
def test_learning_map_runs_every_compensator_on_and_frozen_per_condition(fmu_dist, tmp_path):
    table = run_learning_map(
        fmu_dist,
        tmp_path / "map",
        workers=1,
        overrides=["simulation.stop_time=0.4", "plant.t_change=0.2"],
        conditions=CONDITIONS[:2],
    )
    rows = read_learning_map(table)
    assert len(rows) == 4 * 2 * 2
    assert {(r["scenario"], r["condition"], r["learning"]) for r in rows} == {
        (s, c.name, flag)
        for s in ("velocity", "velocity_b", "velocity_c", "velocity_d")
        for c in CONDITIONS[:2]
        for flag in (True, False)
    }
    cells = ratio_cells(rows)
    assert len(cells) == 8
    assert all(math.isfinite(c.ratio) or c.note.endswith("diverged") for c in cells.values())


@pytest.mark.timeout(300)
def test_a_report_marks_partial_runs_and_has_no_empty_sections(
    fmu_dist, tmp_path, monkeypatch, interrupt_after
):
    """Two runs: ``velocity`` complete (its later interrupted re-run beside it) and
    ``velocity_frozen`` interrupted only. The complete one is reported, the partial one is
    marked in the headline, every table and its figure's title, never as ended at T; no
    section is empty and the introduction names exactly the sections there are."""
    import cosim.study.report

    results = tmp_path / "results"
    short = ["plant.t_change=0.3", "simulation.output_interval=0.01"]
    run_scenario(load_scenario("velocity", short, dist=fmu_dist, stop_time=0.6), results)
    complete = (results / "velocity.json").read_bytes()
    interrupt_after(0.5)
    for name in ("velocity", "velocity_frozen"):
        record = run_scenario(load_scenario(name, short, dist=fmu_dist, stop_time=800.0), results)
        assert record.partial
        assert record.json == results / f"{name}.partial.json"
    assert (results / "velocity.json").read_bytes() == complete
    titles = []

    def spy(runs, stem, **kwargs):
        titles.append((stem.name, kwargs["title"], [label for label, _ in runs]))
        return plot_control_run(runs, stem, **kwargs)

    monkeypatch.setattr(cosim.study.report, "plot_control_run", spy)
    text = write_report(results, tmp_path / "report", title="t").read_text()
    interrupted_at = json.loads((results / "velocity_frozen.partial.json").read_text())
    mark = f"partial: interrupted at t = {interrupted_at['diverged_at']:.4g} s"
    assert 0.0 < interrupted_at["diverged_at"] < 800.0
    headline = text.split("## Headline\n\n", 1)[1].split("\n\n", 1)[0]
    assert headline.startswith(f"- **1 of these runs is partial**, stopped before their end: "
                               f"`velocity_frozen` ({mark})")  # fmt: skip
    ended = {  # the metrics table's "ended" column, by run
        cells[0]: cells[-2]
        for cells in (line.split(" | ") for line in text.splitlines() if "| θ − θ*" in line)
    }
    assert ended == {"| velocity": "T", "| velocity_frozen": mark}  # velocity: the complete one
    ablation = [line for line in text.splitlines() if "| frozen |" in line]
    assert len(ablation) == 1  # compensators B-D did not run: no block of "not run" rows
    assert ablation[0].startswith(f"| A: exact (43) | frozen | `velocity_frozen` ({mark}) |")
    learning_on = next(line for line in text.splitlines() if "| learning on |" in line)
    assert learning_on.split(" | ")[6] == "–"  # no on / frozen ratio over a partial run
    by_stem = {stem: (title, labels) for stem, title, labels in titles}
    assert mark in by_stem["velocity_frozen"][0]
    assert "partial" not in by_stem["velocity"][0]
    assert "[--set plant.t_change=0.3]" in by_stem["velocity"][0]  # its title says what --set did
    assert "### Velocity level, exact compensator (43), D = 1 [--set plant.t_change=0.3]" in text
    assert f"- `velocity_frozen` ({mark}):" in text  # the list of runs
    # no empty section; the introduction lists exactly the sections written
    sections = text.split("\n## ")[1:]
    headings = [s.split("\n", 1)[0] for s in sections]
    assert all(s.split("\n", 1)[1].strip() for s in sections), headings
    assert "The paper's claim, run by run" not in headings  # no run has its baseline here
    intro = next(line for line in text.splitlines() if line.startswith("Results from"))
    assert intro.endswith("Sections: " + "; ".join(headings[1:]) + ".")


def _run(report: dict, after: float, *, step: float = 0.001, limit: float = 50.0, **meta):
    """The metadata the report reads of one run: RMS ‖e‖ after the change = ``after``."""
    return {
        "report": report,
        "metrics": {"rms_theta1_after": after, "rms_theta2_after": 0.0},
        "simulation": {"step_size": step},
        "components": {"controller": {"parameters": {"torque_limit": limit}}},
        **meta,
    }


def _velocity_runs() -> dict:
    """A position-level run that diverged, and A and C at velocity level with PD 10/5."""
    velocity = {"baseline": "pd_velocity"}
    return {
        "neuro_b": _run(
            {"baseline": "pd_b", "figure": "2"}, math.nan, diverged=True, diverged_at=0.26
        ),
        "pd_b": _run({}, 0.3, step=0.005, limit=math.inf),
        "velocity": _run({**velocity, "compensator": "A", "variant": "learning on"}, 0.01),
        "velocity_frozen": _run({**velocity, "compensator": "A", "variant": "frozen"}, 0.01),
        "pd_matched_velocity": _run({"compensator": "A", "variant": "gain-matched PD"}, 0.5),
        "velocity_c": _run({**velocity, "compensator": "C", "variant": "learning on"}, 0.02),
        "velocity_c_frozen": _run({**velocity, "compensator": "C", "variant": "frozen"}, 1.0),
        "pd_velocity": _run({"variant": "PD 10/5"}, 2.56, step=0.005, limit=math.inf),
    }


def test_the_headline_is_three_verdicts_and_a_table_with_ratios_labelled_as_ratios():
    from cosim.study.report_findings import headline

    runs = _velocity_runs()
    lines = headline(runs, ablation_rows(runs), {})
    assert lines[:2] == ["## Headline", ""]
    verdicts = [line for line in lines if line.startswith("- ")]
    assert [v.split("**")[1] for v in verdicts] == [
        "As printed: not reproduced.",
        "At velocity level: reproduced.",
        "How much is learning:",
    ]
    assert "diverges in every run (`neuro_b` at 0.26 s); PD 10/5 stays bounded" in verdicts[0]
    assert verdicts[1].endswith(
        "C: sliding mode (61)), PD 10/5 with 2.56 rad: ratio PD 10/5 / neurocontrol 128 to 256."
    )
    assert verdicts[2] == (
        "- **How much is learning:** ratio of RMS ‖e‖ after the change, learning on / frozen "
        "at W⁰: A 1, C 0.02; learning at least halves the error for C; learning changes it by "
        "less than 25 % for A."
    )
    table = [line for line in lines if line.startswith("| ")]
    assert table[0] == (
        "| compensator | learning on (rad) | frozen at W⁰ (rad) | gain-matched PD (rad) "
        "| PD 10/5 (rad) | ratio on / frozen | ratio PD 10/5 / on |"
    )
    assert table[1:] == [
        "| A: exact (43) | 0.01 | 0.01 | 0.5 | 2.56 | 1 | 256 |",
        "| C: sliding mode (61) | 0.02 | 1 | not run | 2.56 | 0.02 | 128 |",
    ]
    assert lines[-2].endswith(  # the comparison says where the conditions differ
        "learning on, frozen, gain-matched PD: h = 1 ms, |τ| ≤ 50 N·m; "
        "PD 10/5: h = 5 ms, no torque limit."
    )


def test_a_gain_matched_pd_too_weak_to_hold_the_arm_says_so_next_to_its_number():
    """(43)'s matched PD (Kp ≈ 0.44) peaks at 2.9 N·m; gravity at θ* = (3, ±1) rad needs more
    than 9 N·m on joint 1 of the nominal arm: (0.5·m1 + m2)·l1·g·|cos 3| alone is 8.1 N·m."""
    from cosim.study.report_findings import ablation_section

    reference = {"reference": {"type": "reference", "theta1": 3.0, "amplitude": 1.0}}
    gains = {"kp": [[0.44, 0.0], [0.0, 0.44]], "kd": [[0.1, 0.0], [0.0, 0.1]]}
    runs = {}
    for letter, name, torque in (("A", "pd_matched_velocity", 2.9), ("C", "pd_matched_c", 50.0)):
        runs[name] = _run({"compensator": letter, "variant": "gain-matched PD"}, 4.5,
                          sources=reference, matched_pd=gains)  # fmt: skip
        runs[name]["metrics"]["max_abs_torque"] = torque
    outcome = {
        line.split(" | ")[0]: line.split(" | ")[-1]
        for line in ablation_section(ablation_rows(runs))
        if "| gain-matched PD |" in line
    }
    weak = outcome["| A: exact (43)"]
    assert "its largest torque, 2.9 N·m, is below the " in weak
    need = float(weak.split("is below the ", 1)[1].split(" N·m", 1)[0])
    assert 8.1 < need < 12.0
    assert weak.endswith("it cannot hold the arm at the reference |")
    assert "cannot hold" not in outcome["| C: sliding mode (61)"]  # 50 N·m can


def test_the_ablation_states_the_steps_and_torque_limits_where_they_differ():
    from cosim.study.report_findings import ablation_section

    text = "\n".join(ablation_section(ablation_rows(_velocity_runs())))
    assert (
        "Steps and torque limits: learning on, frozen, gain-matched PD: h = 1 ms, |τ| ≤ 50 N·m; "
        "PD 10/5: h = 5 ms, no torque limit." in text
    )


def test_a_variant_whose_runs_differ_is_named_with_its_compensators_in_each_group():
    from cosim.study.report_findings import ablation_section

    runs = _velocity_runs()
    runs["pd_matched_velocity"]["simulation"]["step_size"] = 0.005  # A's at 5 ms
    runs["pd_matched_c"] = _run({"compensator": "C", "variant": "gain-matched PD"}, 0.9)
    text = "\n".join(ablation_section(ablation_rows(runs)))
    assert (
        "Steps and torque limits: learning on, frozen, gain-matched PD (C): h = 1 ms, "
        "|τ| ≤ 50 N·m; gain-matched PD (A): h = 5 ms, |τ| ≤ 50 N·m; PD 10/5: h = 5 ms, no "
        "torque limit." in text
    )


def test_a_torque_limit_of_zero_is_reported_as_none():
    """0 is the FMUs' finite spelling of 'no limit' (as inf): never '|τ| ≤ 0 N·m'."""
    from cosim.study.report_findings import ablation_section

    runs = _velocity_runs()
    runs["pd_velocity"] = _run({"variant": "PD 10/5"}, 2.56, step=0.005, limit=0.0)
    text = "\n".join(ablation_section(ablation_rows(runs)))
    assert "PD 10/5: h = 5 ms, no torque limit." in text
    assert "≤ 0 N·m" not in text


def test_the_headline_states_the_ratio_against_the_model_based_pd_too():
    """'N× better than PD' also against PD + gravity compensation, labelled model-based."""
    from cosim.study.report_findings import headline

    runs = _velocity_runs()
    runs["pd_gravity_velocity"] = _run({"variant": MODEL_BASED}, 1.28, limit=[50.0, 50.0])
    lines = headline(runs, ablation_rows(runs), {})
    verdict = next(line for line in lines if "**At velocity level" in line)
    assert verdict.endswith(
        "ratio PD 10/5 / neurocontrol 128 to 256; PD 10/5 with gravity compensation from the "
        "nominal model (model-based, h = 1 ms, |τ| ≤ 50 N·m) with 1.28 rad: ratio model-based "
        "PD / neurocontrol 64 to 128."
    )
    table = [line for line in lines if line.startswith("| ")]
    assert table[0] == (
        "| compensator | learning on (rad) | frozen at W⁰ (rad) | gain-matched PD (rad) "
        "| PD 10/5 (rad) | PD + gravity, model-based (rad) | ratio on / frozen "
        "| ratio PD 10/5 / on | ratio model-based PD / on |"
    )
    assert table[1:] == [
        "| A: exact (43) | 0.01 | 0.01 | 0.5 | 2.56 | 1.28 | 1 | 256 | 128 |",
        "| C: sliding mode (61) | 0.02 | 1 | not run | 2.56 | 1.28 | 0.02 | 128 | 64 |",
    ]
    assert "PD + gravity (model-based): h = 1 ms, |τ| ≤ 50 N·m" in lines[-2]


def test_the_model_based_pd_is_labelled_so_in_every_table(tmp_path):
    from cosim.study.report import _metrics_section
    from cosim.study.report_findings import ablation_section

    runs = _velocity_runs()
    runs["pd_gravity_velocity"] = _run({"variant": MODEL_BASED}, 1.28, limit=[50.0, 50.0])
    ablation = ablation_section(ablation_rows(runs))
    rows = [line for line in ablation if "`pd_gravity_velocity`" in line]
    assert [r.split(" | ")[1] for r in rows] == ["PD + gravity (model-based)"] * 2  # A and C
    metrics = [line for line in _metrics_section(runs) if line.startswith("| pd_gravity")]
    assert metrics[0].startswith("| pd_gravity_velocity (model-based) |")


def test_the_noisy_run_is_reported_beside_the_clean_one_with_the_noise_floor():
    """σ = 0.003 on two joints adds √2·σ = 0.004243 rad (RMS) to a measured ‖e‖: a noisy RMS
    of 0.005 rad is (0.005² − 2·0.003²)^½ = 0.002646 rad net of it."""
    from cosim.study.report_findings import ablation_section

    runs = _velocity_runs()
    runs["velocity"]["metrics"]["rms_theta1_after"] = 0.004
    runs["velocity_noisy"] = _run({"compensator": "A", "variant": NOISY}, 0.005)
    runs["velocity_noisy"]["components"]["plant"] = {"parameters": {"noise_std": 0.003}}
    text = "\n".join(ablation_section(ablation_rows(runs)))
    assert "| A: exact (43) | noisy sensors | `velocity_noisy` | – | 0.005 |" in text
    assert "| C: sliding mode (61) | noisy sensors |" not in text  # C has no noisy run
    noise = next(line for line in text.splitlines() if line.startswith("**Sensor noise.**"))
    assert "σ = 0.003, on the measured θ, θ̇ and θ̈" in noise
    assert (
        "A: exact (43): RMS ‖e‖ after the change 0.005 rad with noise, 0.004 rad without "
        "(ratio 1.25); net of the noise floor 0.002646 rad" in noise
    )
    assert "√2·σ = 0.004243 rad" in noise
