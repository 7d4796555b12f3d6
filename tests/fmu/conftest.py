"""Fixtures of the controller-FMU tests: the session FMU, unpacked once, and an n = 3 variant."""

from __future__ import annotations

from pathlib import Path

import pytest
from c_host_harness import compile_host
from controller_fmu_harness import Unpacked


@pytest.fixture(scope="session")
def unpacked(controller_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> Unpacked:
    """The session ``NeuroController.fmu`` (n = 2) extracted once."""
    return Unpacked.of(controller_fmu, tmp_path_factory.mktemp("controller-unpacked"))


@pytest.fixture(scope="session")
def controller_fmu_n3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A variant built for n = 3 with m = 2 QP constraint rows (structural build options)."""
    from fmu_controller.build import build_controller_fmu

    return build_controller_fmu(tmp_path_factory.mktemp("dist-controller-n3"), n=3, n_constraints=2)


@pytest.fixture(scope="session")
def unpacked_n3(controller_fmu_n3: Path, tmp_path_factory: pytest.TempPathFactory) -> Unpacked:
    return Unpacked.of(controller_fmu_n3, tmp_path_factory.mktemp("controller-n3-unpacked"))


@pytest.fixture(scope="session")
def unpacked_native(native_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> Unpacked:
    return Unpacked.of(native_fmu, tmp_path_factory.mktemp("native-unpacked"))


@pytest.fixture(scope="session")
def host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The project's minimal C host, compiled once."""
    return compile_host(tmp_path_factory.mktemp("c-host"))
