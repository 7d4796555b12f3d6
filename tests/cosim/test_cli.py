"""The ``neurofmu`` command line a new user meets: help, messages, exit codes, report folders."""

from __future__ import annotations

import argparse
import json
import math
import shutil
import zipfile
from pathlib import Path

import pytest

from cosim.cli import build_parser, main
from cosim.results import write_result


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def test_version_and_examples_in_the_top_level_help(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip().startswith("neurofmu 0.")
    help_text = build_parser().format_help()
    assert "examples:" in help_text
    assert "neurofmu run pd_b" in help_text
    assert "neurofmu info" in help_text


def _parsers() -> list[tuple[str, argparse.ArgumentParser]]:
    from cosim.sweep.cli import build_parser as sweep_parser

    subs = _subparsers(build_parser())
    return [
        *((n, p) for n, p in subs.items() if n not in ("validate", "sweep")),
        ("sweep", sweep_parser()),
    ]


@pytest.mark.parametrize(
    ("name", "parser"), _parsers(), ids=lambda x: x if isinstance(x, str) else ""
)
def test_every_option_with_a_default_says_what_it_is(name, parser):
    for action in parser._actions:
        if not action.option_strings or isinstance(action, argparse._HelpAction):
            continue
        if isinstance(action, argparse._StoreTrueAction | argparse._VersionAction):
            continue
        assert action.help, f"{name} {action.option_strings[0]} has no help"
        assert "default" in action.help, f"{name} {action.option_strings[0]}: {action.help}"


def test_jobs_and_workers_name_the_same_option_everywhere():
    from cosim.sweep.cli import build_parser as sweep_parser

    demo = _subparsers(build_parser())["demo"]
    assert demo.parse_args(["--workers", "3"]).jobs == demo.parse_args(["--jobs", "3"]).jobs == 3
    sweep = sweep_parser()
    assert sweep.parse_args(["c.toml", "--jobs", "3"]).workers == 3
    assert sweep.parse_args(["c.toml", "--workers", "3"]).workers == 3


@pytest.mark.parametrize("option", [["--jobs", "-2"], ["--jobs", "0"], ["--workers", "x"]])
def test_demo_refuses_bad_worker_counts_before_anything_runs(tmp_path, capsys, option):
    with pytest.raises(SystemExit) as stop:
        main(["demo", "--dist", str(tmp_path / "none"), *option])
    assert stop.value.code == 2
    assert "--jobs" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()  # nothing was built


def test_run_refuses_a_non_finite_stop_time(capsys):
    for bad in ("inf", "nan", "-1", "1e309"):
        with pytest.raises(SystemExit) as stop:
            main(["run", "pd_b", "--stop-time", bad])
        assert stop.value.code == 2
        assert "--stop-time" in capsys.readouterr().err


def test_build_passes_n_constraints_and_preset_to_build_fmu(monkeypatch):
    import build_fmu

    seen = []
    monkeypatch.setattr(build_fmu, "main", lambda argv: seen.append(argv) or 0)
    assert main(["build", "--n", "3", "--n-constraints", "4", "--only", "controller"]) == 0
    argv = seen[0]
    assert argv[argv.index("--n-constraints") + 1] == "4"
    assert argv[argv.index("--n") + 1] == "3"
    assert argv[argv.index("--preset") + 1] == "paper"


def test_list_columns_are_aligned(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) > 10
    starts = {line.index(" s  ") for line in lines}  # end of the T = ... s column
    assert len(starts) == 1, starts


def test_a_user_scenario_can_extend_a_built_in_one(tmp_path):
    from cosim.scenario import load_scenario

    mine = tmp_path / "mine.toml"
    mine.write_text('extends = "pd_b"\n[simulation]\nstop_time = 1.0\n')
    scenario = load_scenario(mine)
    assert scenario.simulation.stop_time == 1.0
    assert scenario.system.component("controller").parameters == (
        load_scenario("pd_b").system.component("controller").parameters
    )
    mine.write_text('extends = "no_such_scenario"\n')
    with pytest.raises(ValueError, match="built-in scenario"):
        load_scenario(mine)


@pytest.mark.parametrize("text", ["NaN", "nan", "-NaN"])
def test_nan_in_any_spelling_is_refused_as_nan(capsys, text):
    assert main(["run", "pd_b", "--set", f"plant.D={text}"]) == 2
    assert "must not be NaN" in capsys.readouterr().err


def test_a_missing_dist_folder_says_how_to_build(tmp_path, capsys):
    assert main(["run", "pd_b", "--dist", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert "python build_fmu.py" in err
    assert "--dist" in err


# -- plot ---------------------------------------------------------------------------------------


def _bad_result_files(tmp_path: Path) -> dict[str, Path]:
    (tmp_path / "binary.csv").write_bytes(bytes(range(256)))
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "notime.csv").write_text('"a","b"\n1,2\n')
    (tmp_path / "words.csv").write_text('"time","b"\nx,y\n')
    (tmp_path / "run.json").write_text("{}")
    (tmp_path / "folder.csv").mkdir()
    return {p.stem: p for p in tmp_path.iterdir()}


def test_plot_gives_one_line_and_exit_2_for_every_bad_file(tmp_path, capsys):
    import numpy as np

    good = write_result(tmp_path / "good.csv", np.zeros(3, dtype=[("time", float), ("y", float)]))
    bad = _bad_result_files(tmp_path / "bad" if (tmp_path / "bad").mkdir() is None else tmp_path)
    cases = [[str(p)] for p in bad.values()] + [
        [str(tmp_path / "missing.csv")],
        [str(good), "--baseline", str(tmp_path / "missing.csv")],
        [str(good), "--baseline", str(bad["notime"])],
    ]
    for args in cases:
        assert main(["plot", *args, "--out", str(tmp_path / "fig")]) == 2, args
        err = capsys.readouterr().err
        assert err.count("\n") == 1, (args, err)
        assert err.startswith("neurofmu: error: ")
        assert "Traceback" not in err
    assert not (tmp_path / "fig").exists()  # nothing drawn from a bad pair


# -- report folders -----------------------------------------------------------------------------


@pytest.fixture
def two_result_folders(tmp_path: Path, test_fmus) -> tuple[Path, Path]:
    from test_results import _write_scenario

    scenario = _write_scenario(tmp_path, test_fmus, '[report]\ngroup = "X"\ntitle = "loop"\n')
    folders = (tmp_path / "results" / "a", tmp_path / "results" / "b")
    for folder in folders:
        assert main(["run", str(scenario), "--out", str(folder), "--no-progress"]) == 0
    return folders


def test_reports_of_different_results_folders_never_overwrite_each_other(
    tmp_path, two_result_folders, capsys
):
    a, b = two_result_folders
    reports = tmp_path / "reports"
    assert main(["report", "--results", str(a), "--out", str(reports)]) == 0
    assert main(["report", "--results", str(b), "--out", str(reports)]) == 0
    assert (reports / "a" / "index.md").is_file()
    assert (reports / "b" / "index.md").is_file()
    before = (reports / "a" / "index.md").read_text()
    capsys.readouterr()
    assert main(["report", "--results", str(b), "--out", str(reports), "--name", "a"]) == 2
    err = capsys.readouterr().err
    assert "--force" in err
    assert str(a.resolve()) in err
    assert (reports / "a" / "index.md").read_text() == before
    assert main(["report", "--results", str(a), "--out", str(reports)]) == 0  # its own: fine
    stale = reports / "a" / "figures" / "stale.png"
    stale.write_bytes(b"old")
    assert (
        main(["report", "--results", str(b), "--out", str(reports), "--name", "a", "--force"]) == 0
    )
    assert json.loads((reports / "a" / "source.json").read_text())["results"] == str(b.resolve())
    assert not stale.exists()  # no figure of the replaced report is left orphaned


def test_a_report_over_an_empty_results_folder_is_an_error(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["report", "--results", str(tmp_path / "empty"), "--out", str(tmp_path / "r")]) == 2
    assert "no runs" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_the_demo_refuses_a_report_folder_of_other_results_before_running(tmp_path, capsys):
    reports = tmp_path / "reports"
    (reports / "paper").mkdir(parents=True)
    (reports / "paper" / "source.json").write_text(json.dumps({"results": "/elsewhere"}))
    args = ["demo", "--dist", str(tmp_path / "dist"), "--reports", str(reports)]
    args += ["--out", str(tmp_path / "r"), "--only", "pd_b"]
    assert main(args) == 2
    assert "--force" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
    assert not (tmp_path / "dist").exists()  # not even the FMUs were built


# -- the demo's progress ------------------------------------------------------------------------


def test_the_demo_shows_progress_while_its_scenarios_run(capsys):
    import time

    from cosim.cli import _heartbeat

    class Bar:  # a bar that cannot draw (stderr is not a terminal): lines are printed instead
        disable = True

    with _heartbeat(Bar(), time.perf_counter() - 95.0, lambda: "0/17 scenarios done", every=0.05):
        deadline = time.monotonic() + 30.0
        while "scenarios done" not in capsys.readouterr().out and time.monotonic() < deadline:
            time.sleep(0.01)
        assert time.monotonic() < deadline, "no progress line"
    # the line states the count and the time elapsed since the demo started
    with _heartbeat(Bar(), time.perf_counter() - 95.0, lambda: "0/17 scenarios done", every=0.05):
        deadline = time.monotonic() + 30.0
        out = ""
        while "demo: 0/17 scenarios done, 9" not in out and time.monotonic() < deadline:
            out += capsys.readouterr().out
            time.sleep(0.01)
    assert "demo: 0/17 scenarios done, 9" in out


# -- info ---------------------------------------------------------------------------------------


def test_info_prints_the_controller_interface_with_parameters_and_enumerations(
    controller_fmu, capsys
):
    assert main(["info", str(controller_fmu)]) == 0
    out = capsys.readouterr().out
    sections = [line for line in out.splitlines() if line.endswith("):")]
    assert [s.split(" (")[0] for s in sections] == [
        "Inputs",
        "Outputs",
        "Parameters",
        "Local variables and constants",
    ]
    assert "A[2×2]" in out  # a matrix parameter is one group with its start values
    assert "[-1.5, 0.0; 0.0, -1.0]" in out
    line = next(x for x in out.splitlines() if x.strip().startswith("compensator "))
    assert "4 (local optimal" in line
    assert "compensator: 0 = PD (87)" in out
    assert "5 = none" in out


def test_info_works_on_any_fmi2_fmu_and_decodes_enumeration_types(plant_fmu, tmp_path, capsys):
    assert main(["info", str(plant_fmu)]) == 0
    out = capsys.readouterr().out
    assert "tau[2]" in out
    assert "N.m" in out
    fmu = tmp_path / "enum.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", ENUM_MODEL)
    assert main(["info", str(fmu)]) == 0
    out = capsys.readouterr().out
    assert "gear: 1 = low, 2 = high" in out
    assert "2 (high)" in out
    (tmp_path / "broken.fmu").write_bytes(b"not a zip")
    assert main(["info", str(tmp_path / "broken.fmu")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert main(["info", str(tmp_path / "none.fmu")]) == 2


ENUM_MODEL = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Gearbox" guid="{1}" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Gearbox"/>
  <TypeDefinitions>
    <SimpleType name="Gear"><Enumeration><Item name="low" value="1"/><Item name="high" value="2"/>
    </Enumeration></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="gear" valueReference="0" causality="parameter" variability="fixed">
      <Enumeration declaredType="Gear" start="2"/></ScalarVariable>
    <ScalarVariable name="speed" valueReference="1" causality="output" variability="continuous">
      <Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2"/></Outputs></ModelStructure>
</fmiModelDescription>
"""


def test_a_size_mismatch_names_each_fmu_its_n_and_how_to_rebuild(plant_fmu, tmp_path, capsys):
    from fmu_controller.build import build_controller_fmu

    dist = tmp_path / "dist"
    build_controller_fmu(dist, n=3)
    shutil.copy(plant_fmu, dist / "TwoLinkRobot.fmu")
    assert main(["run", "neuro_d", "--dist", str(dist), "--stop-time", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "NeuroController.fmu has 3 (built with n = 3)" in err
    assert "TwoLinkRobot.fmu has 2" in err
    assert f"python build_fmu.py --only controller --n 2 --dist {dist}" in err


def test_nan_special_floats_parse_in_any_case():
    from cosim.scenario import parse_value

    assert math.isnan(parse_value("NaN"))
    assert parse_value("-Inf") == -math.inf
    assert parse_value("INF") == math.inf
    assert parse_value("Infinity") == math.inf
    assert parse_value("nano") == "nano"


@pytest.mark.parametrize(
    "argv",
    [
        ["validate", "x.fmu", "--jobs", "-2"],
        ["validate", "x.fmu", "--workers", "0"],
        ["validate", "x.fmu", "--timeout", "0"],
        ["validate", "x.fmu", "--timeout", "nan"],
        ["validate", "x.fmu", "--steps", "0"],
        ["validate", "x.fmu", "--max-steps", "-5"],
        ["build", "--n", "0"],
        ["build", "--n-constraints", "-1"],
        ["run", "pd_b", "--stop-time", "0"],
    ],
)
def test_every_numeric_option_refuses_a_bad_value_in_one_line(capsys, argv):
    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's own usage error
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "error" in err[-1] or "must be" in err[-1]
    named = argv[-2] in err[-1] or (argv[-2] == "--workers" and "--jobs" in err[-1])
    assert named, err[-1]
    assert "Traceback" not in "\n".join(err)


def test_the_readme_command_runs_the_controller_against_another_plant_fmu(
    plant_fmu, controller_fmu, tmp_path, capsys
):
    """``--set components.plant.fmu=...`` (README, "your own plant FMU") swaps the plant."""
    other = tmp_path / "elsewhere" / "my_arm.fmu"
    other.parent.mkdir()
    shutil.copy(plant_fmu, other)
    dist = tmp_path / "dist"
    dist.mkdir()
    shutil.copy(controller_fmu, dist / "NeuroController.fmu")  # no TwoLinkRobot.fmu here
    args = ["run", "velocity", "--set", f"components.plant.fmu={other}", "--set", "plant.D=0"]
    args += ["--dist", str(dist), "--stop-time", "0.05", "--out", str(tmp_path / "r")]
    assert main([*args, "--no-progress"]) == 0
    meta = json.loads((tmp_path / "r" / "velocity.json").read_text())
    assert meta["components"]["plant"]["path"] == str(other)


def test_the_top_level_help_says_build_makes_all_four_fmus():
    help_text = build_parser().format_help()
    line = next(x for x in help_text.splitlines() if x.strip().startswith("neurofmu build "))
    assert "four FMUs" in line


@pytest.mark.timeout(120)
def test_info_into_a_reader_that_leaves_early_ends_quietly_with_exit_0(controller_fmu):
    """`neurofmu info X.fmu | head -1`: the reader closes the pipe before the table is written."""
    import subprocess
    import sys

    process = subprocess.Popen(
        [sys.executable, "-m", "cosim.cli", "info", str(controller_fmu)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    process.stdout.close()  # the reader is gone before anything was written
    _, stderr = process.communicate(timeout=100)
    assert process.returncode == 0
    assert stderr == b""


@pytest.mark.timeout(120)
def test_the_benchmarks_runner_has_a_help_that_lists_them():
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--help"],
        capture_output=True, text=True, timeout=100, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert "usage: python -m benchmarks" in done.stdout
    assert "controller_fmu" in done.stdout  # the available names


@pytest.mark.timeout(300)
def test_switching_the_compensator_brings_its_velocity_settings_and_says_what_stays(
    fmu_dist, tmp_path, capsys
):
    """``velocity --set controller.compensator=3`` runs (61) as ``velocity_c`` does (its own
    A, W2⁰, r, k_sliding, boundary layer), not with the exact compensator's weights."""
    common = ["--stop-time", "30", "--dist", str(fmu_dist), "--no-progress"]
    switched, own = tmp_path / "switched", tmp_path / "own"
    argv = ["run", "velocity", "--set", "controller.compensator=3", "--out", str(switched)]
    assert main([*argv, *common]) == 0
    err = capsys.readouterr().err
    assert "neurofmu: note: controller.compensator = 3: A, W2_0, boundary_layer, k_sliding" in err
    kept = err.split("kept from the scenario: ", 1)[1].splitlines()[0].split(", ")
    assert {"torque_limit", "lambda_outer", "W1_0"} <= set(kept)
    assert main(["run", "velocity_c", "--out", str(own), *common]) == 0
    a = json.loads((switched / "velocity.json").read_text())["metrics"]
    b = json.loads((own / "velocity_c.json").read_text())["metrics"]
    for key in ("rms_theta1_before", "rms_theta2_before", "max_abs_torque"):
        assert a[key] == b[key], key
    # a setting given in the same command is the user's, and the note says so
    argv = [*argv[:-1], str(tmp_path / "mine"), "--set", "controller.r=0.25"]
    assert main([*argv, *common]) == 0
    lines = capsys.readouterr().err.splitlines()
    note = next(x for x in lines if x.startswith("neurofmu: note: controller.compensator"))
    assert note.endswith("; yours: r")
    meta = json.loads((tmp_path / "mine" / "velocity.json").read_text())
    assert meta["components"]["controller"]["parameters"]["r"] == 0.25


def _truncated_library_copy(fmu: Path, out: Path) -> Path:
    """``fmu`` with its shared library cut to half its size: still a valid zip."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(out, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename.endswith(".so"):
                data = data[: len(data) // 2]
            target.writestr(item, data)
    return out


@pytest.mark.timeout(300)
def test_an_fmu_with_a_truncated_library_is_a_one_line_error_not_a_crash(fmu_dist, tmp_path):
    import os
    import subprocess
    import sys

    bad = _truncated_library_copy(fmu_dist / "TwoLinkRobot.fmu", tmp_path / "my_arm.fmu")
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    argv = ["run", "velocity", "--set", f"components.plant.fmu={bad}", "--stop-time", "1"]
    argv += ["--dist", str(fmu_dist), "--out", str(tmp_path / "r"), "--no-progress"]
    done = subprocess.run(
        [sys.executable, "-m", "cosim.cli", *argv],
        capture_output=True, text=True, timeout=240, check=False,
        env={**os.environ, "TMPDIR": str(scratch)},
    )  # fmt: skip
    assert done.returncode == 1, (done.returncode, done.stderr)
    lines = done.stderr.splitlines()
    assert len(lines) == 1, lines
    prefix = f"neurofmu: error: velocity.toml: components.plant.fmu: {bad}: its code crashed "
    assert lines[0].startswith(prefix + "the process that loaded it (SIG")  # BUS or SEGV
    assert lines[0].endswith("); the FMU's binary is damaged or not built for this machine: "
                             "rebuild it; nothing written, earlier results kept")  # fmt: skip
    assert not (tmp_path / "r").exists()
    assert list(scratch.iterdir()) == []  # no unpacked FMU left behind


ARRAY_MODEL = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Arm" guid="{2}" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Arm"/>
  <ModelVariables>
    <ScalarVariable name="q[1]" valueReference="0" causality="output" variability="continuous"
      description="angle of joint 1 (q1 from the floor)"><Real/></ScalarVariable>
    <ScalarVariable name="q[2]" valueReference="1" causality="output" variability="continuous"
      description="angle of joint 2 (q1 from the floor)"><Real/></ScalarVariable>
    <ScalarVariable name="gain[1]" valueReference="2" causality="parameter" variability="fixed"
      description="shoulder gain"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="gain[2]" valueReference="3" causality="parameter" variability="fixed"
      description="elbow gain"><Real start="2"/></ScalarVariable>
    <ScalarVariable name="method" valueReference="4" causality="parameter" variability="fixed"
      description="inverse of M: 0 = cutoff, 1 = damped, 2 = pseudo (88)">
      <Integer start="0"/></ScalarVariable>
    <ScalarVariable name="law" valueReference="5" causality="parameter" variability="fixed"
      description="control law (0 = PD (87), 1 = none (U2 = 0))"><Integer start="1"/>
      </ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/><Unknown index="2"/></Outputs></ModelStructure>
</fmiModelDescription>
"""


def test_info_decodes_every_enumeration_item_and_describes_each_array_element(
    plant_fmu, tmp_path, capsys
):
    fmu = tmp_path / "arm.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", ARRAY_MODEL)
    assert main(["info", str(fmu)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "    method: 0 = cutoff, 1 = damped, 2 = pseudo (88)" in lines  # after a ':'; '(88)'
    assert "    law: 0 = PD (87), 1 = none (U2 = 0)" in lines  # the list's ')' is not the item's
    method = next(x for x in lines if x.startswith("  method "))
    assert " 0 (cutoff) " in method
    q = next(x for x in lines if x.startswith("  q[2] "))
    assert q.endswith("angle of joint i (q1 from the floor)")  # not joint 1's for both
    gain = next(x for x in lines if x.startswith("  gain[2] "))
    assert gain.endswith("per element, below")
    assert "    gain[1]: shoulder gain" in lines
    assert "    gain[2]: elbow gain" in lines
    assert main(["info", str(plant_fmu)]) == 0
    theta = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("  theta[2] "))
    assert theta.endswith("angle of joint i")
