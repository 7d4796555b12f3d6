"""Fixtures of the plant tests: the FMU (built once per session by tests/conftest.py) unpacked
once, and a factory of instrumented instances."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from plant_fmu_harness import Plant


@pytest.fixture(scope="session")
def plant_unzipped(plant_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """``(unzip directory, guid)`` of the session's TwoLinkRobot.fmu."""
    target = tmp_path_factory.mktemp("plant-unzipped")
    extract(str(plant_fmu), str(target))
    return target, read_model_description(str(plant_fmu)).guid


@pytest.fixture
def make_plant(plant_unzipped: tuple[Path, str]) -> Iterator[Callable[..., Plant]]:
    """Factory of plant instances, freed at the end of the test."""
    made: list[Plant] = []

    def factory(name: str = "plant") -> Plant:
        plant = Plant(*plant_unzipped, name=name)
        made.append(plant)
        return plant

    yield factory
    for plant in made:
        plant.free()


@pytest.fixture
def plant(make_plant: Callable[..., Plant]) -> Plant:
    """One fresh plant instance."""
    return make_plant()
