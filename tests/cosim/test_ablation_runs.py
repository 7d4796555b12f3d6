"""The runs behind the report's ablation: gain-matched PD, diverged runs recorded every step.

Short horizons (a few seconds of simulated time) keep these cheap.
"""

from __future__ import annotations

import numpy as np
import pytest

from cosim.runner import run_scenario
from cosim.scenario import load_scenario


def test_gain_matched_pd_with_indefinite_gains_runs_as_a_requested_linear_law(fmu_dist, tmp_path):
    # neuro_b's linearisation is indefinite: before, the FMU rejected it at start-up
    record = run_scenario(load_scenario("pd_matched", dist=fmu_dist, stop_time=2.0), tmp_path)
    assert not record.extra.get("failed")
    assert record.outcome.rows > 0  # streamed to tmp_path/pd_matched.csv
    mp = record.extra["matched_pd"]
    kp = np.array(mp["kp"])
    assert min(mp["kp_eigenvalues"]) < 0.0  # indefinite, and run anyway
    np.testing.assert_allclose(mp["kp_eigenvalues"], np.linalg.eigvalsh(0.5 * (kp + kp.T)))
    params = record.scenario.system.component("controller").parameters
    assert params["pd_any_gains"] is True  # explicitly requested, never silently


def test_a_diverged_run_is_recorded_at_every_step_over_its_lifetime(fmu_dist, tmp_path):
    scenario = load_scenario("neuro_d", dist=fmu_dist, stop_time=5.0)
    record = run_scenario(scenario, tmp_path)
    assert record.outcome.diverged
    assert record.extra["recorded_every_step"] is True
    time = record.outcome.result["time"]
    h = scenario.simulation.step_size
    assert scenario.simulation.output_interval > h  # the coarse record would have had few rows
    # every step (the master repeats the last good row at the failure time)
    np.testing.assert_allclose(np.diff(np.unique(time)), h, rtol=1e-9)
    assert time[-1] == pytest.approx(record.outcome.diverged_at, abs=h)
    assert len(time) > 20
