"""'No limit' is a finite 0 in every FMU we build, and means exactly what INF means.

Hosts read every start value; OMSimulator logs 'getReal returned +/-inf' for each INF one. The
controller's ``input_bound``/``torque_limit`` and the plant's ``torque_limit`` therefore default
to 0, documented as "0 (or inf) = none".
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
from fmpy import read_model_description

from cosim.runner import run_scenario
from cosim.scenario import load_scenario
from plant_models.build import build_reference_fmu

pytestmark = pytest.mark.timeout(600)


def test_every_start_value_of_our_fmus_is_finite(plant_fmu, controller_fmu, native_fmu, tmp_path):
    fmus = [plant_fmu, controller_fmu, native_fmu, build_reference_fmu(tmp_path)]
    for fmu in fmus:
        md = read_model_description(str(fmu))
        infinite = [
            v.name
            for v in md.modelVariables
            if v.type == "Real" and v.start is not None and not math.isfinite(float(v.start))
        ]
        assert infinite == [], f"{fmu.name}: {infinite}"
        starts = {v.name: v.start for v in md.modelVariables}
        for name in ("torque_limit", "torque_limit[1]", "input_bound[1]"):
            if name in starts:
                assert float(starts[name]) == 0.0, (fmu.name, name)


@pytest.mark.parametrize("name", ["NeuroController.fmu", "NeuroControllerNative.fmu"])
def test_zero_and_inf_mean_no_limit_alike(plant_fmu, controller_fmu, native_fmu, name, tmp_path):
    dist = tmp_path / "dist"
    dist.mkdir()
    shutil.copy(plant_fmu, dist / "TwoLinkRobot.fmu")
    shutil.copy(controller_fmu if name == "NeuroController.fmu" else native_fmu, dist / name)
    runs = []
    for limit in ("0.0", "inf", "20.0"):
        overrides = [f"components.controller.fmu={name}", f"controller.torque_limit={limit}"]
        overrides += [f"controller.input_bound={limit}", f"plant.torque_limit={limit}"]
        scenario = load_scenario("pd_b", overrides, stop_time=3.0, dist=dist)
        runs.append(run_scenario(scenario).outcome.result)
    for column in runs[0].dtype.names:
        np.testing.assert_array_equal(runs[0][column], runs[1][column], err_msg=column)
    # a real limit would have bitten: the unlimited PD asks for 30 N·m at the start
    assert np.abs(runs[0]["controller.u[1]"]).max() > 20.0
    assert np.abs(runs[2]["controller.u[1]"]).max() == 20.0
