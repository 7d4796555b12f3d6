"""Session-wide fixtures: each FMU is built once per test session from the real build path."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def plant_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``TwoLinkRobot.fmu`` built by :func:`plant_models.build.build_plant_fmu`."""
    from plant_models.build import build_plant_fmu

    return build_plant_fmu(tmp_path_factory.mktemp("dist-plant"))


@pytest.fixture(scope="session")
def controller_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``NeuroController.fmu`` (n = 2) from :func:`fmu_controller.build.build_controller_fmu`."""
    from fmu_controller.build import build_controller_fmu

    return build_controller_fmu(tmp_path_factory.mktemp("dist-controller"), n=2)


@pytest.fixture(scope="session")
def fmu_dist(
    tmp_path_factory: pytest.TempPathFactory, plant_fmu: Path, controller_fmu: Path
) -> Path:
    """A ``--dist`` folder holding both FMUs (plant and n = 2 controller); tests only read it."""
    import shutil

    folder = tmp_path_factory.mktemp("dist")
    shutil.copy(plant_fmu, folder / "TwoLinkRobot.fmu")
    shutil.copy(controller_fmu, folder / "NeuroController.fmu")
    return folder


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``NeuroControllerNative.fmu`` (n = 2), the Python-free twin of ``NeuroController.fmu``."""
    from fmu_controller.native_fmu.build import build_native_controller_fmu

    return build_native_controller_fmu(tmp_path_factory.mktemp("dist-native"), n=2)


#: The arms of the built-in scenarios (robot → joints): ``cosim/scenarios/<robot>_*.toml``.
ARM_JOINTS = {"ur5": 6, "panda": 7}


@pytest.fixture(scope="session")
def arm_dist(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """``arm_dist(robot)``: a ``--dist`` folder built as a user builds it for that arm
    (``build_fmu.py --n N --preset velocity --only native --plant ROBOT.urdf``: the n-joint
    native controller, the plant, its baselines and its reference), once per session."""
    import build_fmu
    from plant_models.serial_arm import ROBOTS

    built: dict[str, Path] = {}

    def dist(robot: str) -> Path:
        if robot not in built:
            folder = tmp_path_factory.mktemp(f"dist-{robot}")
            argv = ["--dist", str(folder), "--n", str(ARM_JOINTS[robot]), "--preset", "velocity"]
            argv += ["--only", "native", "--plant", str(ROBOTS / f"{robot}.urdf")]
            assert build_fmu.main(argv) == 0
            built[robot] = folder
        return built[robot]

    return dist
