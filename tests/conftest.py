"""Session-wide fixtures: each FMU is built once per test session from the real build path."""

from __future__ import annotations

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
