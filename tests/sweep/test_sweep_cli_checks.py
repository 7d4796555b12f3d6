"""``neurofmu sweep``: bad options and campaigns are refused before anything runs; exit codes."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.sweep import main

CAMPAIGN = """
[campaign]
name = "{name}"
scenario = "synthetic"
runner = "synthetic"
metric = "{metric}"
output = "{out}"

[base]
stop_time = 1.0
t_change = 0.5

[grid]
{grid}
"""


def write(
    tmp_path: Path,
    *,
    file: str = "c.toml",
    name: str = "checks",
    metric: str = "rms_after",
    grid: str = '"plant.D" = [0.0, 1.0]',
    out: str = "table.parquet",
) -> Path:
    path = tmp_path / file
    text = CAMPAIGN.format(name=name, metric=metric, out=tmp_path / out, grid=grid)
    path.write_text(text)
    return path


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    ("option", "fragment"),
    [
        (["--workers", "-2"], "--workers"),
        (["--jobs", "0"], "--jobs"),
        (["--stop-time", "inf"], "--stop-time"),
        (["--stop-time", "nan"], "--stop-time"),
        (["--stop-time", "-1"], "--stop-time"),
        (["--limit", "0"], "--limit"),
    ],
)
def test_a_bad_numeric_option_is_a_one_line_usage_error(tmp_path, capsys, option, fragment):
    path = write(tmp_path)
    with pytest.raises(SystemExit) as stop:
        main([str(path), *option, "--no-plots"])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert fragment in err[-1]
    assert not (tmp_path / "table.parquet").exists()  # nothing ran


def test_a_sweep_in_which_every_run_errors_exits_non_zero(tmp_path, capsys):
    path = write(tmp_path, grid='"plant.nosuch" = [0.0, 1.0]')
    assert main([str(path), "--serial", "--no-progress", "--no-plots"]) == 3
    captured = capsys.readouterr()
    assert "0 ok, 0 diverged, 2 error" in captured.out
    assert "2 of 2 runs failed" in captured.err


def test_a_partly_failed_sweep_exits_non_zero_too(tmp_path, capsys):
    path = write(tmp_path, grid='"t_change" = [0.5, 5.0]')  # t_change > stop_time: error
    assert main([str(path), "--serial", "--no-progress", "--no-plots"]) == 3
    assert "1 of 2 runs failed" in capsys.readouterr().err


def test_an_unknown_metric_is_an_error_before_anything_runs(tmp_path, capsys):
    path = write(tmp_path, metric="rms_aftr")
    assert main([str(path), "--serial", "--no-progress", "--no-plots"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert "campaign.metric" in err
    assert "rms_aftr" in err
    assert not (tmp_path / "table.parquet").exists()


def test_the_output_extension_is_honoured_or_refused(tmp_path, capsys):
    path = write(tmp_path)
    argv = [str(path), "--serial", "--no-progress", "--no-plots"]
    assert main([*argv, "-o", str(tmp_path / "x.txt")]) == 2
    assert ".txt" in capsys.readouterr().err
    assert not (tmp_path / "x.txt").exists()
    assert main([*argv, "-o", str(tmp_path / "x.csv")]) == 0
    assert (tmp_path / "x.csv").read_text().startswith("run_key,run_index")


def test_two_campaigns_with_the_same_name_do_not_share_a_table(tmp_path, capsys):
    first = write(tmp_path, file="a.toml")
    second = write(tmp_path, file="b.toml", grid='"plant.D" = [5.0, 6.0]')
    argv = ["--serial", "--no-progress", "--no-plots"]
    assert main([str(first), *argv]) == 0
    assert main([str(first), *argv]) == 0  # the same campaign resumes
    capsys.readouterr()
    assert main([str(second), *argv]) == 2
    err = capsys.readouterr().err
    assert "another campaign" in err
    assert "a.toml" in err
    assert main([str(second), *argv, "--fresh"]) == 0


def test_a_stop_time_that_is_not_a_whole_number_of_steps_is_refused_before_any_run(
    tmp_path, capsys, fmu_dist
):
    dist = fmu_dist
    path = tmp_path / "c.toml"
    path.write_text(
        '[campaign]\nname = "timing"\nscenario = "pd_b"\n'
        f'output = "{tmp_path / "t.parquet"}"\n[grid]\n"plant.D" = [0.0, 1.0]\n'
    )
    argv = [str(path), "--dist", str(dist), "--serial", "--no-progress", "--no-plots"]
    assert main([*argv, "--stop-time", "1.0003"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert "simulation.stop_time" in err
    assert "whole number of steps" in err
    assert not (tmp_path / "t.parquet").exists()
    assert not (tmp_path / "t.parquet.journal.jsonl").exists()
