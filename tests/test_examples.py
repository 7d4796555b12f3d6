"""The examples run as documented and agree with the project's own master."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "closed_loop_fmpy.py"


@pytest.fixture(scope="module")
def velocity_dist(tmp_path_factory: pytest.TempPathFactory, plant_fmu: Path) -> Path:
    """What ``python build_fmu.py --preset velocity --dist dist-velocity`` gives the example."""
    from fmu_controller.native_fmu.build import build_native_controller_fmu

    dist = tmp_path_factory.mktemp("dist-velocity")
    build_native_controller_fmu(dist, n=2, preset="velocity")
    shutil.copy(plant_fmu, dist / "TwoLinkRobot.fmu")
    return dist


def _master_rms(dist: Path, stop: float) -> float:
    """The example's loop run by cosim's master: θi* = ai (1 − cos t/2) from sine sources."""
    import numpy as np

    from cosim.master import run_system
    from cosim.sources import Sine
    from cosim.system import Component, Connection, System

    a = np.array([1.0, -0.5])
    half = math.pi / 2
    sources = {  # θ* = a − a sin(t/2 + π/2), θ̇* = a/2 sin(t/2), θ̈* = a/4 sin(t/2 + π/2)
        "q_ref": Sine(tuple(-a), 0.5, half, tuple(a)),
        "x_ref": Sine(tuple(a / 2), 0.5),
        "dx_ref": Sine(tuple(a / 4), 0.5, half),
    }
    wires = {"q": "plant.theta", "x": "plant.dtheta", "dx": "plant.ddtheta"}
    wires |= {name: f"{name}.value" for name in sources}
    connections = [
        Connection(f"{start}[{i}]", f"controller.{end}[{i}]")
        for end, start in wires.items()
        for i in (1, 2)
    ] + [Connection(f"controller.u[{i}]", f"plant.tau[{i}]") for i in (1, 2)]
    system = System(
        [
            Component("controller", dist / "NeuroControllerNative.fmu", {}),
            Component("plant", dist / "TwoLinkRobot.fmu", {}),
        ],
        connections,
        sources,
        order=["controller", "plant"],
        outputs=["plant.theta"],
    )
    result = run_system(system, stop, 0.001, progress=False).result
    later = result["time"] > stop / 2
    e = [result[f"plant.theta[{i}]"][later] - result[f"q_ref.value[{i}]"][later] for i in (1, 2)]
    return math.sqrt(float(np.mean(e[0] ** 2 + e[1] ** 2)))


@pytest.mark.timeout(600)
def test_the_closed_loop_fmpy_example_runs_and_agrees_with_the_master(velocity_dist):
    assert len(EXAMPLE.read_text().splitlines()) < 60
    done = subprocess.run(
        [sys.executable, str(EXAMPLE), str(velocity_dist), "20"],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    head, _, value = done.stdout.strip().rpartition(": ")
    assert head == "RMS |theta - theta*| over (10 s, 20 s]"
    rms = float(value.removesuffix(" rad"))
    assert rms == pytest.approx(_master_rms(velocity_dist, 20.0), rel=5e-3)  # printed to 3 digits
    assert rms < 0.2  # tracking: the reference swings by 2 rad on joint 1


OWN_PLANT = ROOT / "docs" / "own_plant.md"
RENAMED = {"theta": "q", "dtheta": "qd", "ddtheta": "qdd", "tau": "torque"}
RENAMED_PARAMETERS = {"t_change": "t_switch", "D": "disturbance"}


def _renamed_plant(plant_fmu: Path, out: Path) -> Path:
    """``TwoLinkRobot.fmu`` with other variable names (the code finds variables by reference)."""
    import re
    import zipfile

    def rename(xml: str) -> str:
        for old, new in RENAMED.items():
            xml = xml.replace(f'name="{old}[', f'name="{new}[')
        for old, new in RENAMED_PARAMETERS.items():
            xml = xml.replace(f'name="{old}"', f'name="{new}"')
        assert not re.search(r'name="(d?d?theta|tau)\[', xml)
        return xml

    with zipfile.ZipFile(plant_fmu) as source, zipfile.ZipFile(out, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                data = rename(data.decode()).encode()
            target.writestr(item, data)
    return out


@pytest.mark.timeout(600)
def test_the_own_plant_recipe_runs_a_plant_with_other_names_as_velocity_runs_ours(
    fmu_dist, plant_fmu, tmp_path
):
    from cosim.cli import main

    text = OWN_PLANT.read_text()
    recipe = text.split("```toml\n", 1)[1].split("```", 1)[0]
    arm = _renamed_plant(plant_fmu, tmp_path / "my_arm.fmu")
    assert recipe.count('fmu = "/path/to/my_arm.fmu"') == 1
    scenario = tmp_path / "my_arm.toml"
    scenario.write_text(recipe.replace("/path/to/my_arm.fmu", str(arm)))
    common = ["--stop-time", "20", "--dist", str(fmu_dist), "--no-progress"]
    assert main(["run", str(scenario), "--out", str(tmp_path / "mine"), *common]) == 0
    assert main(["run", "velocity", "--out", str(tmp_path / "ours"), *common]) == 0
    mine = json.loads((tmp_path / "mine" / "my_arm.json").read_text())
    ours = json.loads((tmp_path / "ours" / "velocity.json").read_text())
    assert mine["components"]["plant"]["path"] == str(arm)
    assert not mine["diverged"]
    for key in ("rms_theta1_before", "rms_theta2_before", "final_error_theta1", "max_abs_torque"):
        assert mine["metrics"][key] == ours["metrics"][key], key
    assert mine["metrics"]["rms_theta1_before"] < 1.0  # it tracks (θ1* = 3 rad from rest)
