"""Reference files, input interpolation, the tolerance band and ``--update-reference``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.validation import Options, main, validate_fmu
from cosim.validation.harness import Drive, Trajectory
from cosim.validation.regression import compare, find_reference, read_csv, read_opt, write_csv


def test_csv_round_trip_is_exact_with_commas_in_names(tmp_path):
    path = tmp_path / "m_ref.csv"
    names = ["w1[1,2]", "u[1]"]
    rows = [[0.1 + 0.2, -1e-300], [math.pi, 2.0**-1074]]
    write_csv(path, names, [0.0, 0.01], rows)
    assert path.read_text().splitlines()[0] == '"time","w1[1,2]","u[1]"'
    got_names, times, values = read_csv(path)
    assert got_names == names
    assert times.tolist() == [0.0, 0.01]
    assert values.tolist() == rows


def test_ref_opt_reads_the_cross_check_example_with_comments(tmp_path):
    path = tmp_path / "m_ref.opt"
    path.write_text(
        "StartTime, 0.0         // in seconds\nStopTime, 2.0\nStepSize, 0.01\nRelTol, 0.0001\n"
    )
    assert read_opt(path) == {"StartTime": 0.0, "StopTime": 2.0, "StepSize": 0.01, "RelTol": 1e-4}


def test_inputs_interpolate_linearly_and_jump_right_continuously():
    # rows at t = 0, 1, 1, 2: ramp 0 -> 1, jump to 5 at t = 1, ramp 5 -> 7
    drive = Drive(
        ["f"], [0.0], np.array([0.0, 1.0, 1.0, 2.0]), np.array([[0.0], [1.0], [5.0], [7.0]])
    )
    assert drive.at(0.25) == [0.25]
    assert drive.at(1.0) == [5.0]
    assert drive.at(1.5) == [6.0]
    assert drive.at(3.0) == [7.0]  # held after the last row


def test_band_is_atol_plus_rtol_times_reference():
    times = np.array([0.0, 1.0, 2.0])
    reference = np.array([[10.0, 0.0], [10.0, 0.0], [10.0, 0.0]])
    run = Trajectory(["a", "b"], [0.0, 1.0, 2.0], [[10.0, 0.0], [10.5, 0.0], [10.0, 2e-9]])
    table = compare(run, ["a", "b"], times, reference, {"a": (0.1, 0.0)}, (0.0, 1e-9))
    a, b = table
    # a: band 0.1·10 = 1 ≥ 0.5: passes with half its band used, worst at t = 1
    assert a["passed"]
    assert a["max_abs_deviation"] == pytest.approx(0.5)
    assert a["time"] == 1.0
    assert a["worst_ratio"] == pytest.approx(0.5)
    # b: default band 1e-9 < 2e-9: fails at t = 2 with twice its band
    assert not b["passed"]
    assert b["time"] == 2.0
    assert b["worst_ratio"] == pytest.approx(2.0)


def test_nan_against_a_number_fails_and_nan_against_nan_passes():
    times = np.array([0.0, 1.0])
    run = Trajectory(["a", "b"], [0.0, 1.0], [[1.0, math.nan], [math.nan, math.nan]])
    expected = np.array([[1.0, math.nan], [1.0, math.nan]])
    a, b = compare(run, ["a", "b"], times, expected, {}, (1e-6, 1e-9))
    assert not a["passed"]
    assert a["max_abs_deviation"] == math.inf
    assert b["passed"]


@pytest.fixture
def equilibrium_reference(tmp_path, test_fmus):
    """Reference inputs holding the spring FMU at rest: force = k·x0 = 4 N/m · 0.2 m."""
    folder = tmp_path / "ref" / "VtSpringSound"
    folder.mkdir(parents=True)
    (folder / "VtSpringSound_in.csv").write_text('"time","force"\n0.0,0.8\n1.0,0.8\n')
    (folder / "VtSpringSound_ref.opt").write_text(
        "StartTime, 0.0\nStopTime, 0.5\nStepSize, 0.01\nRelTol, 1e-6\nAbsTol, 1e-9\n"
    )
    return tmp_path / "ref"


def test_update_reference_writes_the_run_driven_by_the_input_file(equilibrium_reference, test_fmus):
    fmu = test_fmus[None]
    code = main([str(fmu), "--check", "regression", "--reference", str(equilibrium_reference)])
    assert code == 1  # no _ref.csv yet
    argv = [str(fmu), "--check", "regression", "--reference", str(equilibrium_reference)]
    assert main([*argv, "--update-reference", "-q"]) == 0
    files = find_reference(equilibrium_reference, "VtSpringSound")
    assert files is not None
    names, times, values = read_csv(files.ref)
    assert names == ["position", "velocity", "energy"]
    assert len(times) == 51
    # at rest: k·x0 − force = 4·0.2 − 0.8 = 0 exactly in binary, so nothing ever moves
    assert values[:, 0].tolist() == [0.2] * 51
    assert values[:, 1].tolist() == [0.0] * 51
    assert files.tolerances.read_text().splitlines()[0] == '"signal","rtol","atol"'
    assert main([*argv, "-q"]) == 0


def test_drift_is_reported_with_the_worst_deviation_per_signal(equilibrium_reference, test_fmus):
    fmu = test_fmus[None]
    options = Options(reference=str(equilibrium_reference), update_reference=True)
    validate_fmu(fmu, ["regression"], options)
    files = find_reference(equilibrium_reference, "VtSpringSound")
    names, times, values = read_csv(files.ref)
    values[20, 1] += 3e-4  # velocity at t = 0.2 drifts
    write_csv(files.ref, names, times.tolist(), values.tolist())
    report = validate_fmu(fmu, ["regression"], Options(reference=str(equilibrium_reference)))
    result = report.result("regression")
    assert result.verdict == "fail"
    assert result.detail.startswith("1 of 3 signals × 51 samples out of tolerance: velocity")
    table = {row["signal"]: row for row in result.data["signals"]}
    assert table["velocity"]["max_abs_deviation"] == pytest.approx(3e-4, rel=1e-9)
    assert table["velocity"]["time"] == pytest.approx(0.2)
    assert table["position"]["passed"]
    assert table["position"]["max_abs_deviation"] == 0.0
    # a deliberate rewrite says what it changes, then the reference passes again
    rewrite = validate_fmu(fmu, ["regression"], options).result("regression")
    assert rewrite.detail.endswith("; 1 of 3 signals had left their tolerance (velocity)")
    assert validate_fmu(fmu, ["regression"], Options(reference=str(equilibrium_reference))).passed
