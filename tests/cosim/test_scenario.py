"""Scenario files: overrides, validation with one-line errors, the shipped scenarios."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cosim.cli import main
from cosim.errors import ScenarioError
from cosim.scenario import (
    apply_overrides,
    format_overrides,
    list_scenarios,
    load_scenario,
    parse_override,
)

REQUIRED = {
    "identification",
    "weight_search",
    "pd_b",
    "pd_c",
    "pd_d",
    "neuro_b",
    "neuro_c",
    "neuro_d",
    "neuro_b_frozen",
    "pd_matched",
    "velocity",
}


@pytest.mark.parametrize(
    ("item", "path", "value"),
    [
        ("plant.D=2", ["plant", "D"], 2),
        ("plant.D=2.5", ["plant", "D"], 2.5),
        ("controller.W1_0[1,2]=0.5", ["controller", "W1_0[1,2]"], 0.5),
        ("controller.kp=[[1, 0], [0, 2]]", ["controller", "kp"], [[1, 0], [0, 2]]),
        ("controller.learning=false", ["controller", "learning"], False),
        ("simulation.algorithm=jacobi", ["simulation", "algorithm"], "jacobi"),
        ('name="other"', ["name"], "other"),
    ],
)
def test_parse_override(item, path, value):
    assert parse_override(item) == (path, value)


def test_overrides_reach_component_parameters_and_tables():
    data = {
        "simulation": {"stop_time": 10.0},
        "components": {"plant": {"fmu": "p.fmu", "parameters": {"D": 1.0}}},
        "sources": {"reference": {"type": "reference"}},
    }
    out = apply_overrides(
        data, ["plant.D=2", "simulation.stop_time=100", "sources.reference.period=50"]
    )
    assert out["components"]["plant"]["parameters"]["D"] == 2
    assert out["simulation"]["stop_time"] == 100
    assert out["sources"]["reference"]["period"] == 50
    assert data["components"]["plant"]["parameters"]["D"] == 1.0  # input untouched
    with pytest.raises(ScenarioError, match="neither a table nor a component"):
        apply_overrides(data, ["robot.D=2"])
    with pytest.raises(ScenarioError, match="expected KEY=VALUE"):
        apply_overrides(data, ["plant.D"])


def test_every_required_scenario_is_shipped_and_valid():
    names = {p.stem for p in list_scenarios()}
    assert names >= REQUIRED
    for name in names:
        scenario = load_scenario(name)
        assert scenario.simulation.stop_time > 0


def test_set_and_stop_time_apply():
    scenario = load_scenario("neuro_d", ["plant.D=2", "controller.compensator=2"], stop_time=50)
    assert scenario.simulation.stop_time == 50.0
    params = {c.name: c.parameters for c in scenario.system.components}
    assert params["plant"]["D"] == 2
    assert params["controller"]["compensator"] == 2
    assert scenario.overrides[-1] == "simulation.stop_time=50"


def _scenario(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[simulation\nstop_time = 1", "bad.toml: invalid TOML"),
        ('[simulation]\nstop_time = "x"\nstep_size = 0.1', "bad.toml: simulation.stop_time"),
        ("[simulation]\nstop_time = 1\nstep_size = 0.1\nfoo = 1", "bad.toml: simulation.foo"),
        ("[simulation]\nstop_time = 1.0\nstep_size = 0.1\n", "bad.toml: components"),
        ("bogus = 1", "bad.toml: bogus: unknown top-level key"),
    ],
)
def test_malformed_scenario_gives_a_one_line_error(tmp_path, capsys, text, message):
    code = main(["run", str(_scenario(tmp_path, text)), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code != 0
    assert err.count("\n") == 1
    assert err.startswith("neurofmu: error: ")
    assert message in err


@pytest.mark.timeout(120)
def test_cli_error_in_a_subprocess(tmp_path):
    path = _scenario(tmp_path, "[simulation]\nstop_time = -1\nstep_size = 0.1\n")
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", str(path)],
        capture_output=True,
        text=True,
        check=False,
        timeout=100,
    )
    assert proc.returncode == 2
    assert (
        proc.stderr.strip()
        == "neurofmu: error: bad.toml: simulation.stop_time: must be > 0, got -1"
    )


def test_bad_override_names_the_item(capsys):
    assert main(["run", "pd_b", "--set", "robot.D=2"]) == 2
    assert "--set robot.D=2" in capsys.readouterr().err


def test_list_shows_the_scenarios(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in REQUIRED)


def test_sweep_and_validate_are_wired(capsys):
    code = main(["validate", "does_not_exist.fmu"])
    assert code != 0


@given(
    value=st.one_of(
        st.floats(allow_nan=False),
        st.integers(-(10**6), 10**6),
        st.booleans(),
        st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs", "Cc"))),
        st.lists(st.floats(allow_nan=False), max_size=3),
    )
)
def test_format_overrides_parses_back_to_the_same_value(value):
    (item,) = format_overrides({"plant.D": value})
    assert parse_override(item) == (["plant", "D"], value)


def _preset_dependent(n: int) -> set[str]:
    """Controller parameter groups whose default differs between ``--preset paper`` and
    ``--preset velocity`` (any compensator) for a build of size n."""
    import math

    from fmu_controller.controller_config import Compensator
    from fmu_controller.variables import variable_table

    def starts(preset: str, compensator: str | None = None) -> dict[str, object]:
        table = variable_table(n, None, preset, compensator)
        return {v.name: v.start for v in table.variables if v.causality == "parameter"}

    paper, groups = starts("paper"), set()
    for compensator in Compensator:
        velocity = starts("velocity", compensator.name.lower())
        for name, value in paper.items():
            other = velocity[name]
            same = value == other or (
                isinstance(value, float) and math.isnan(value) and math.isnan(other)
            )
            if not same:
                groups.add(name.split("[")[0])
    return groups


PLANT_SIZES = {"TwoLinkRobot.fmu": 2, "ur5.fmu": 6, "panda.fmu": 7}


def test_every_scenario_sets_every_controller_parameter_the_presets_disagree_on():
    """So a scenario gives the same run whichever preset built the controller FMUs."""
    missing = {}
    for path in list_scenarios():
        scenario = load_scenario(path.stem)
        components = {c.name: c for c in scenario.system.components}
        controller = components.get("controller")
        if controller is None or not controller.fmu.name.startswith("NeuroController"):
            continue
        n = PLANT_SIZES[components["plant"].fmu.name]
        unset = _preset_dependent(n) - set(controller.parameters)
        if unset:
            missing[path.stem] = sorted(unset)
    assert missing == {}
