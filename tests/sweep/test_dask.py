"""Campaigns on a 2-worker local Dask cluster: same rows as serial, worker deaths survived."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest
from sweep_helpers import comparable, invocations, logged_run

from cosim.sweep import DaskExecutor, ResultStore, main, run_campaign
from cosim.sweep.campaign import parse_campaign

# a stalled cluster fails the test that waits on it (cluster start is generous, see conftest)
pytestmark = pytest.mark.timeout(600)

TIMING = frozenset({"wall_time_s", "cpu_time_s", "worker"})


def campaign(
    tmp_path: Path, name: str, base: dict | None = None, grid: dict | None = None, samples: int = 3
):
    return parse_campaign(
        {
            "campaign": {
                "name": name,
                "scenario": "synthetic",
                "seed": 3,
                "samples": samples,
                "output": str(tmp_path / f"{name}.parquet"),
            },
            "base": {"stop_time": 2.0, "t_change": 1.0, **(base or {})},
            "grid": grid or {"plant.D": [0.0, 2.0], "kd": [1.0, 5.0]},
            "random": {"plant.m_after": {"distribution": "uniform", "low": 0.5, "high": 5.0}},
        }
    )


def without_timing(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return comparable(rows, TIMING)


def test_two_workers_give_exactly_the_serial_rows(tmp_path: Path, client: Any) -> None:
    # t_change = 5 > stop_time = 2 is invalid: error rows must match too
    grid = {"plant.D": [0.0, 2.0], "t_change": [1.0, 5.0]}
    serial = run_campaign(campaign(tmp_path, "serial", grid=grid), logged_run)
    parallel = run_campaign(
        campaign(tmp_path, "parallel", grid=grid), logged_run, executor=DaskExecutor(client)
    )
    assert parallel.complete
    assert len(parallel.rows) == 12
    assert [r["status"] for r in parallel.rows].count("error") == 6
    assert without_timing(parallel.rows) == without_timing(serial.rows)
    assert len({row["worker"] for row in parallel.rows}) == 2  # both workers took part
    reread = ResultStore(tmp_path / "parallel.parquet").load()
    assert without_timing([reread[r["run_key"]] for r in serial.rows]) == without_timing(
        serial.rows
    )


def test_a_worker_killed_mid_campaign_loses_no_row(tmp_path: Path, own_client: Any) -> None:
    client = own_client
    log, marker = tmp_path / "log", tmp_path / "crashed"
    base = {
        "sleep": 0.1,
        "test.log": str(log),
        "test.crash_marker": str(marker),
        "test.crash_if": ["plant.D", 3.0],  # the run with D = 3 kills its worker, once
    }
    grid = {"plant.D": [float(d) for d in range(8)]}
    result = run_campaign(
        campaign(tmp_path, "killed", base, grid, samples=2),
        logged_run,
        executor=DaskExecutor(client),
    )
    assert marker.exists()  # one worker process did die in the middle of a run
    assert result.complete
    assert len(result.rows) == 16
    assert [r["message"] for r in result.rows if r["status"] != "ok"] == []
    calls = [(pid, (p["plant.D"], p["plant.m_after"])) for pid, p in invocations(log, True)]
    assert len({run for _, run in calls}) == 16  # every run started
    crash_pid = next(pid for pid, (d, _) in calls if d == 3.0)  # the first D = 3 run died
    first_pid: dict[tuple, int] = {}
    for pid, run in calls:
        if run in first_pid:
            # a repeat is only work lost with the dead worker: the run that killed it, or a
            # run it had finished whose result the client had not fetched yet
            assert first_pid[run] == crash_pid
        first_pid.setdefault(run, pid)
    assert 17 <= len(calls) <= 19
    assert len(ResultStore(tmp_path / "killed.parquet").load()) == 16


def test_a_run_that_always_kills_its_worker_becomes_an_error_row(
    tmp_path: Path, own_client: Any
) -> None:
    client = own_client
    grid = {"plant.D": [0.0, 1.0], "test.always_crash": [False, True]}
    result = run_campaign(
        campaign(tmp_path, "poison", {"sleep": 0.05}, grid, samples=1),
        logged_run,
        executor=DaskExecutor(client),
    )
    assert result.complete
    statuses = {(r["plant.D"], r["test.always_crash"]): r["status"] for r in result.rows}
    assert statuses == {
        (0.0, False): "ok",
        (1.0, False): "ok",
        (0.0, True): "error",
        (1.0, True): "error",
    }
    assert all("KilledWorker" in r["message"] for r in result.rows if r["status"] == "error")


def test_a_run_over_its_run_timeout_ends_its_worker_and_becomes_an_error_row(
    tmp_path: Path, own_client: Any
) -> None:
    """A run that never returns (as a call hung inside an FMU would) is ended with its worker
    after campaign.run_timeout, retried once, then recorded as an error saying so; the other
    runs complete."""
    import time

    grid = {"plant.D": [0.0, 1.0], "test.hang": [False, True]}
    plan = campaign(tmp_path, "hung", {"sleep": 0.05}, grid, samples=1)
    plan = dataclasses.replace(plan, run_timeout=3.0)
    started = time.monotonic()
    result = run_campaign(
        plan, logged_run, executor=DaskExecutor(own_client, run_timeout=plan.run_timeout)
    )
    assert time.monotonic() - started < 300
    assert result.complete
    statuses = {(r["plant.D"], r["test.hang"]): r["status"] for r in result.rows}
    assert statuses == {
        (0.0, False): "ok",
        (1.0, False): "ok",
        (0.0, True): "error",
        (1.0, True): "error",
    }
    for row in result.rows:
        if row["status"] == "error":
            assert "run_timeout of 3 s" in row["message"], row["message"]


def test_a_run_timeout_must_be_a_positive_number_of_seconds(tmp_path: Path) -> None:
    from cosim.sweep.campaign import CampaignError

    for bad in (0, -1.0, float("nan"), "10", True):
        with pytest.raises(CampaignError, match=r"campaign\.run_timeout"):
            parse_campaign({"campaign": {"scenario": "synthetic", "name": "x", "run_timeout": bad}})


def test_cli_runs_on_an_existing_scheduler_and_resumes(tmp_path: Path, client: Any, capsys) -> None:
    path = tmp_path / "c.toml"
    path.write_text(
        "[campaign]\n"
        'name = "remote"\nscenario = "synthetic"\nrunner = "sweep_helpers:logged_run"\n'
        f'output = "{tmp_path / "remote.csv"}"\n'
        f'[base]\nstop_time = 1.0\nt_change = 0.5\n"test.log" = "{tmp_path / "log"}"\n'
        '[grid]\n"plant.D" = [0.0, 1.0, 2.0, 3.0]\n'
    )
    address = client.scheduler.address
    argv = [str(path), "--scheduler", address, "--no-progress", "--no-plots"]
    assert main(argv) == 0
    assert "remote: 4/4 runs" in capsys.readouterr().out
    assert main(argv) == 0
    assert "(0 run now" in capsys.readouterr().out
    assert len(invocations(tmp_path / "log")) == 4
    assert client.status == "running"  # the sweep closed its own client, not the cluster


def test_ctrl_c_at_the_terminal_ends_a_sweep_with_one_line_and_no_traceback(tmp_path: Path):
    """SIGINT to the whole process group (what a terminal's Ctrl-C does): the workers ignore
    it, the client prints one summary line, exit 1; the finished runs stay in the table."""
    import os
    import signal
    import subprocess
    import sys
    import time

    table = tmp_path / "slow.csv"
    argv = [sys.executable, "-m", "cosim.cli", "sweep", "cosim/campaigns/synthetic_grid.toml"]
    argv += ["--set", "base.sleep=1.0", "--set", f"campaign.output={str(table)!r}", "--no-plots"]
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    deadline = time.monotonic() + 300
    while len(ResultStore(table).load()) < 2:  # two runs finished: the workers are busy
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    done = int(lines[0].split("interrupted; ", 1)[1].split("/", 1)[0])
    assert lines[0] == (
        f"neurofmu sweep: interrupted; {done}/48 runs finished, in {table} "
        "(run the same command again to resume)"
    )
    assert 2 <= done < 48
    assert len(ResultStore(table).load()) == done
