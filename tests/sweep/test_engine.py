"""Campaign execution in-process: failures are rows, finished runs are never repeated."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sweep_helpers import invocations, logged_run

from cosim.sweep import CampaignError, ResultStore, main, run_campaign
from cosim.sweep.campaign import parse_campaign
from cosim.sweep.runs import expand_runs
from cosim.sweep.synthetic import synthetic_run


def small_campaign(tmp_path: Path, grid: dict, base: dict | None = None, **head):
    data = {
        "campaign": {
            "name": "small",
            "scenario": "synthetic",
            "output": str(tmp_path / "small.parquet"),
            **head,
        },
        "base": {
            "stop_time": 2.0,
            "t_change": 1.0,
            "test.log": str(tmp_path / "log"),
            **(base or {}),
        },
        "grid": grid,
    }
    return parse_campaign(data)


def test_an_invalid_combination_is_an_error_row_and_the_others_complete(tmp_path: Path) -> None:
    # t_change must lie in [0, stop_time): (t_change = 3, stop_time = 2) is invalid
    campaign = small_campaign(tmp_path, {"t_change": [0.5, 3.0], "plant.D": [0.0, 1.0]})
    result = run_campaign(campaign, logged_run)
    assert result.complete
    by_status = {row["run_index"]: row["status"] for row in result.rows}
    assert by_status == {0: "ok", 1: "ok", 2: "error", 3: "error"}
    message = result.rows[2]["message"]
    assert message.startswith("ValueError: t_change: must lie in [0, stop_time = 2)")
    assert result.rows[0]["rms_after"] > 0
    assert result.rows[2].get("rms_after") is None


def test_a_diverged_run_is_a_row_with_the_time_it_diverged(tmp_path: Path) -> None:
    campaign = small_campaign(tmp_path, {"kp": [10.0, -50.0]}, {"bound": 10.0})
    rows = run_campaign(campaign, logged_run).rows
    assert [r["status"] for r in rows] == ["ok", "diverged"]
    assert rows[1]["diverged"] is True
    assert 0 < rows[1]["diverged_at"] < 2.0
    assert rows[1]["message"].startswith(f"diverged at t = {rows[1]['diverged_at']:g} s")


def test_resume_runs_only_what_is_missing(tmp_path: Path) -> None:
    campaign = small_campaign(tmp_path, {"plant.D": [0.0, 1.0, 2.0, 3.0, 4.0]})
    first = run_campaign(campaign, logged_run, limit=2)
    assert (first.executed, len(first.rows), first.complete) == (2, 2, False)
    second = run_campaign(campaign, logged_run)
    assert (second.executed, second.skipped, second.complete) == (3, 2, True)
    third = run_campaign(campaign, logged_run)
    assert third.executed == 0
    runs = [p["plant.D"] for p in invocations(tmp_path / "log")]
    assert sorted(runs) == [0.0, 1.0, 2.0, 3.0, 4.0]  # each run executed exactly once


def test_retry_errors_reruns_only_the_failed_runs(tmp_path: Path) -> None:
    campaign = small_campaign(tmp_path, {"t_change": [0.5, 3.0]})
    run_campaign(campaign, logged_run)
    again = run_campaign(campaign, logged_run, retry_errors=True)
    assert again.executed == 1
    assert [p["t_change"] for p in invocations(tmp_path / "log")] == [0.5, 3.0, 3.0]


def test_a_changed_campaign_reuses_the_rows_of_identical_runs(tmp_path: Path) -> None:
    run_campaign(small_campaign(tmp_path, {"plant.D": [0.0, 1.0]}), logged_run)
    wider = run_campaign(small_campaign(tmp_path, {"plant.D": [0.0, 1.0, 2.0]}), logged_run)
    assert (wider.executed, wider.skipped) == (1, 2)


def test_rows_equal_a_direct_call_of_the_run_function(tmp_path: Path) -> None:
    campaign = parse_campaign(
        {
            "campaign": {"name": "d", "scenario": "synthetic", "output": str(tmp_path / "d.csv")},
            "base": {"stop_time": 2.0, "t_change": 1.0},
            "grid": {"plant.m_after": [1.0, 4.0]},
        }
    )
    rows = run_campaign(campaign, synthetic_run).rows
    for spec, row in zip(expand_runs(campaign), rows, strict=True):
        expected = synthetic_run("synthetic", spec.parameters)
        assert {k: row[k] for k in expected} == expected
    reread = ResultStore(tmp_path / "d.csv").load()
    assert [reread[s.key]["rms_after"] for s in expand_runs(campaign)] == [
        r["rms_after"] for r in rows
    ]


CLI_CAMPAIGN = """
[campaign]
name = "cli"
scenario = "synthetic"
runner = "sweep_helpers:logged_run"
output = "{out}"

[base]
stop_time = 1.0
t_change = 0.5
sleep = {sleep}
"test.log" = "{log}"

[grid]
"plant.D" = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
"""


def write_cli_campaign(tmp_path: Path, sleep: float) -> Path:
    path = tmp_path / "cli.toml"
    text = CLI_CAMPAIGN.format(out=tmp_path / "cli.parquet", log=tmp_path / "log", sleep=sleep)
    path.write_text(text)
    return path


def test_cli_serial_campaign_writes_table_summary_and_figures(tmp_path: Path, capsys) -> None:
    path = write_cli_campaign(tmp_path, 0.0)
    assert main([str(path), "--serial", "--no-progress", "--set", "grid.kd=[1.0, 5.0]"]) == 0
    out = capsys.readouterr().out
    assert "cli: 12/12 runs" in out
    assert (tmp_path / "cli.parquet").exists()
    assert (tmp_path / "cli.summary.csv").exists()
    assert {p.name for p in (tmp_path / "cli-plots").iterdir()} == {"heatmap.png", "heatmap.svg"}


def test_cli_reports_an_invalid_campaign_in_one_line(tmp_path: Path, capsys) -> None:
    path = write_cli_campaign(tmp_path, 0.0)
    assert main([str(path), "--set", "campaign.samples=-1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("neurofmu sweep: ")
    assert "campaign.samples" in err
    assert "\n" not in err
    assert isinstance(CampaignError("a", "b"), ValueError)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("where", [["--serial"], ["--workers", "1"]], ids=["serial", "dask"])
def test_a_killed_campaign_resumes_without_repeating_finished_runs(
    tmp_path: Path, where: list[str]
) -> None:
    """SIGKILL the campaign process mid-way (no cleanup at all), then run it again."""
    path = write_cli_campaign(tmp_path, 0.3)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), *sys.path])}
    journal = tmp_path / "cli.parquet.journal.jsonl"
    command = [sys.executable, "-m", "cosim.sweep", str(path), *where, "--no-plots"]
    process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 240  # generous: the machine may be loaded
    while time.monotonic() < deadline:
        if journal.exists() and len(journal.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    finished = ResultStore(tmp_path / "cli.parquet").load()
    assert 2 <= len(finished) < 6
    before = {k: dict(v) for k, v in finished.items()}
    resumed = subprocess.run(command, env=env, stdout=subprocess.DEVNULL, timeout=240)
    assert resumed.returncode == 0
    after = ResultStore(tmp_path / "cli.parquet").load()
    assert len(after) == 6
    for key, row in before.items():  # rows written before the kill are kept as they were
        assert after[key]["wall_time_s"] == row["wall_time_s"]
        assert after[key]["worker"] == row["worker"]
    started = [p["plant.D"] for p in invocations(tmp_path / "log")]
    # every run started once, except the one in flight when the process was killed
    assert len(started) in (6, 7)
    assert sorted(set(started)) == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]


def test_cli_limit_leaves_runs_pending_and_dry_run_lists_them(tmp_path: Path, capsys) -> None:
    path = write_cli_campaign(tmp_path, 0.0)
    argv = [str(path), "--serial", "--no-progress", "--no-plots"]
    assert main([*argv, "--limit", "2"]) == 1  # runs remain pending
    capsys.readouterr()
    assert main([str(path), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[2] for line in lines[:6]] == ["ok", "ok"] + ["pending"] * 4
    assert lines[-1].startswith("6 runs, 2 in ")
    assert main(argv) == 0
