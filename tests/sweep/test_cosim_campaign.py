"""End-to-end campaign of real co-simulations (plant and controller FMUs), very short horizons."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pytest
from sweep_helpers import comparable

from cosim.runner import run_scenario
from cosim.scenario import format_overrides, load_scenario
from cosim.sweep import DaskExecutor, run_campaign
from cosim.sweep.campaign import parse_campaign
from cosim.sweep.runs import expand_runs
from cosim.sweep.scenario_runner import ScenarioRunner

# timing, and where the run happened to find a warm master, differ between executions
VOLATILE = frozenset({"wall_time_s", "cpu_time_s", "worker", "metric.wall_time_s", "us_per_step"})
VOLATILE_PLACEMENT = VOLATILE | {"reused_instances"}


def campaign(tmp_path: Path, name: str):
    return parse_campaign(
        {
            "campaign": {"name": name, "scenario": "pd_b", "output": str(tmp_path / f"{name}.csv")},
            "base": {"simulation.stop_time": 1.0, "plant.t_change": 0.5},
            "grid": {
                "scenario": ["pd_b", "neuro_b"],
                "plant.D": [0.0, 3.0],
                "plant.m_after[2]": [2.5, -1.0],  # a negative mass is invalid
            },
        }
    )


@pytest.mark.slow
def test_cosim_campaign_on_dask_equals_serial_and_fresh_instances(
    tmp_path: Path, fmu_dist: Path, client: Any
) -> None:
    serial_campaign = campaign(tmp_path, "serial")
    runner = ScenarioRunner.for_campaign(serial_campaign, fmu_dist)
    serial = run_campaign(serial_campaign, runner)
    parallel = run_campaign(campaign(tmp_path, "dask"), runner, executor=DaskExecutor(client))
    assert serial.complete
    assert parallel.complete
    assert comparable(parallel.rows, VOLATILE_PLACEMENT) == comparable(
        serial.rows, VOLATILE_PLACEMENT
    )

    status = {(r["scenario"], r["plant.D"], r["plant.m_after[2]"]): r for r in serial.rows}
    for (_scenario, _, mass), row in status.items():
        if mass < 0:
            assert row["status"] == "error"
            assert "m_after[2]" in row["message"]
        else:
            assert row["status"] in ("ok", "diverged")
    pd_rows = [r for r in serial.rows if r["scenario"] == "pd_b" and r["status"] == "ok"]
    assert len(pd_rows) == 2  # PD (87) keeps the arm bounded over this short horizon
    assert any(r["reused_instances"] for r in serial.rows if r["status"] != "error")

    # the reused, reset instances give exactly the metrics of a fresh co-simulation
    for spec, row in zip(expand_runs(serial_campaign), serial.rows, strict=True):
        if row["status"] == "error":
            continue
        overrides = format_overrides(spec.parameters)
        fresh = run_scenario(load_scenario(spec.scenario, overrides, dist=fmu_dist), None).metrics
        expected = comparable([{k: v for k, v in fresh.items() if k not in VOLATILE}])[0]
        got = comparable([{k: row.get(k) for k in expected}])[0]
        assert got == expected, spec.axes


@pytest.mark.slow
def test_workers_get_the_fmus_as_bytes_not_from_the_clients_folder(
    tmp_path: Path, fmu_dist: Path, client: Any
) -> None:
    private = tmp_path / "private-dist"
    shutil.copytree(fmu_dist, private)
    small = parse_campaign(
        {
            "campaign": {"name": "bytes", "scenario": "pd_b", "output": str(tmp_path / "b.csv")},
            "base": {"simulation.stop_time": 0.5},
            "grid": {"plant.D": [0.0, 1.0]},
        }
    )
    runner = ScenarioRunner.for_campaign(small, private)
    shutil.rmtree(private)  # what the workers can reach of the client's files: nothing
    result = run_campaign(small, runner, executor=DaskExecutor(client))
    assert [row["status"] for row in result.rows] == ["ok", "ok"], result.rows
    assert runner.metadata()["fmus"]["TwoLinkRobot.fmu"]["guid"]


@pytest.mark.slow
def test_dask_workers_run_the_c_loop_with_the_fmus_the_runs_name(
    tmp_path: Path, fmu_dist: Path, native_fmu: Path, client: Any
) -> None:
    """The FMU a run's parameters name (``components.controller.fmu``) and the reference FMU
    the C loop computes the sources with are shipped: every run on the workers takes the C
    loop, with the serial rows."""
    from plant_models.build import build_reference_fmu

    dist = tmp_path / "dist"
    shutil.copytree(fmu_dist, dist)
    shutil.copy(native_fmu, dist / "NeuroControllerNative.fmu")
    build_reference_fmu(dist)

    def plan(name: str):
        return parse_campaign(
            {
                "campaign": {
                    "name": name,
                    "scenario": "velocity_d",
                    "output": str(tmp_path / f"{name}.csv"),
                },
                "base": {
                    "simulation.stop_time": 0.5,
                    "components.controller.fmu": "NeuroControllerNative.fmu",
                },
                "grid": {"plant.D": [1.0, 2.0, 3.0]},
            }
        )

    runner = ScenarioRunner.for_campaign(plan("serial"), dist)
    serial = run_campaign(plan("serial"), runner)
    parallel = run_campaign(plan("dask"), runner, executor=DaskExecutor(client))
    assert parallel.complete
    assert [row["status"] for row in parallel.rows] == ["ok"] * 3, parallel.rows[0]["message"]
    assert {row["loop"] for row in parallel.rows} == {"fast"}
    assert comparable(parallel.rows, VOLATILE_PLACEMENT) == comparable(
        serial.rows, VOLATILE_PLACEMENT
    )
