"""Campaign files, overrides, axis expansion, Monte Carlo draws and run keys."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from cosim.sweep.campaign import CampaignError, load_campaign, parse_campaign, parse_override
from cosim.sweep.runs import expand_runs, run_key

GRID = """
[campaign]
name = "grid"
scenario = "neuro_b"

[base]
plant.t_change = 5.0

[grid]
plant.m_after = [1.0, 2.0, 3.0]
"plant.D" = { start = 0.0, stop = 1.0, num = 2 }
"""

MONTE_CARLO = """
[campaign]
name = "mc"
scenario = "pd"
seed = 7
samples = 5

[grid]
scenario = ["pd", "neuro_b"]

[random]
"plant.m[1]" = { distribution = "uniform", low = 0.8, high = 1.2 }
"plant.noise_seed" = { distribution = "integers", low = 0, high = 1000 }
"""


def campaign_from(text: str, overrides: tuple[str, ...] = (), tmp_path: Path | None = None):
    if tmp_path is None:
        return parse_campaign(tomllib.loads(text))
    path = tmp_path / "c.toml"
    path.write_text(text)
    return load_campaign(path, overrides)


def test_grid_is_the_cartesian_product_with_the_first_axis_slowest() -> None:
    runs = expand_runs(campaign_from(GRID))
    assert [(r.axes["plant.m_after"], r.axes["plant.D"]) for r in runs] == [
        (m, d) for m in (1.0, 2.0, 3.0) for d in (0.0, 1.0)
    ]
    assert all(r.parameters["plant.t_change"] == 5.0 for r in runs)
    assert [r.index for r in runs] == list(range(6))
    assert len({r.key for r in runs}) == 6


def test_dotted_and_quoted_keys_name_the_same_parameter() -> None:
    quoted = GRID.replace("plant.m_after =", '"plant.m_after" =').replace(
        "plant.t_change", '"plant.t_change"'
    )
    assert [r.key for r in expand_runs(campaign_from(quoted))] == [
        r.key for r in expand_runs(campaign_from(GRID))
    ]


def test_overrides_set_campaign_fields_axes_and_base_parameters(tmp_path: Path) -> None:
    campaign = campaign_from(
        GRID,
        ("campaign.name=renamed", "grid.plant.D=[0.5]", "plant.kp=3", "plant.m_after=9.0"),
        tmp_path,
    )
    assert campaign.name == "renamed"
    assert [a.name for a in campaign.grid] == ["plant.D"]  # base override removed the m axis
    runs = expand_runs(campaign)
    assert len(runs) == 1
    assert runs[0].parameters == {
        "plant.t_change": 5.0,
        "plant.kp": 3,
        "plant.m_after": 9.0,
        "plant.D": 0.5,
    }


def test_scenario_axis_selects_the_base_scenario_of_each_run() -> None:
    runs = expand_runs(campaign_from(MONTE_CARLO))
    assert [r.scenario for r in runs] == ["pd"] * 5 + ["neuro_b"] * 5
    assert all("scenario" not in r.parameters for r in runs)


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ("campaign.samples=0", "campaign.samples"),
        ("campaign.color=1", "campaign.color"),
        ('random.plant.D={ distribution = "gamma", k = 1 }', "random.plant.D"),
        ('random.plant.D={ distribution = "uniform", low = 2, high = 1 }', "random.plant.D"),
        ("grid.plant.D=[]", "grid.plant.D"),
        ("grid.plant.D=[1, 1]", "grid.plant.D"),
        ("campaign.format=xlsx", "campaign.format"),
    ],
)
def test_invalid_campaign_fields_raise_one_line_errors_naming_file_and_field(
    tmp_path: Path, override: str, field: str
) -> None:
    with pytest.raises(CampaignError) as info:
        campaign_from(MONTE_CARLO, (override,), tmp_path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{tmp_path / 'c.toml'}: {field}")


def test_malformed_file_error_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[campaign\n")
    with pytest.raises(CampaignError, match=r"bad\.toml: invalid TOML"):
        load_campaign(path)
    with pytest.raises(CampaignError, match=r"missing\.toml: cannot read"):
        load_campaign(tmp_path / "missing.toml")


def test_samples_without_random_axes_is_rejected() -> None:
    with pytest.raises(CampaignError, match="no \\[random\\] axis"):
        campaign_from(GRID.replace('scenario = "neuro_b"', 'scenario = "x"\nsamples = 3'))


def test_override_values_are_read_as_toml_else_kept_as_text() -> None:
    assert parse_override("plant.D=2") == ("plant.D", 2)
    assert parse_override("plant.D=2.5") == ("plant.D", 2.5)
    assert parse_override("controller.learning=false") == ("controller.learning", False)
    assert parse_override("simulation.algorithm=jacobi") == ("simulation.algorithm", "jacobi")
    with pytest.raises(CampaignError):
        parse_override("plant.D")


def test_draws_follow_their_distribution_and_are_reproducible() -> None:
    a = expand_runs(campaign_from(MONTE_CARLO))
    b = expand_runs(campaign_from(MONTE_CARLO))
    assert [r.parameters for r in a] == [r.parameters for r in b]
    masses = [r.parameters["plant.m[1]"] for r in a]
    seeds = [r.parameters["plant.noise_seed"] for r in a]
    assert all(0.8 <= m < 1.2 for m in masses)
    assert all(type(s) is int and 0 <= s < 1000 for s in seeds)
    assert all(type(m) is float for m in masses)


def test_monte_carlo_uses_common_random_numbers_across_grid_points() -> None:
    runs = expand_runs(campaign_from(MONTE_CARLO))
    pd, neuro = runs[:5], runs[5:]
    assert [r.axes["plant.m[1]"] for r in pd] == [r.axes["plant.m[1]"] for r in neuro]
    assert [r.sample for r in runs] == [0, 1, 2, 3, 4] * 2


def test_more_samples_or_another_axis_keep_earlier_draws() -> None:
    five = expand_runs(campaign_from(MONTE_CARLO))
    ten = expand_runs(campaign_from(MONTE_CARLO.replace("samples = 5", "samples = 10")))
    assert [r.key for r in ten if r.sample < 5] == [r.key for r in five]
    extra = MONTE_CARLO + '"plant.D" = { distribution = "normal", mean = 1.0, std = 0.1 }\n'
    widened = expand_runs(campaign_from(extra))
    assert [r.axes["plant.m[1]"] for r in widened] == [r.axes["plant.m[1]"] for r in five]


def test_another_seed_gives_other_draws() -> None:
    a = expand_runs(campaign_from(MONTE_CARLO))
    b = expand_runs(campaign_from(MONTE_CARLO.replace("seed = 7", "seed = 8")))
    assert [r.axes["plant.m[1]"] for r in a] != [r.axes["plant.m[1]"] for r in b]


def test_uniform_draws_have_the_uniform_mean() -> None:
    text = MONTE_CARLO.replace("samples = 5", "samples = 2000").replace(
        'scenario = ["pd", "neuro_b"]', 'scenario = ["pd"]'
    )
    masses = np.array([r.axes["plant.m[1]"] for r in expand_runs(campaign_from(text))])
    # mean of U(0.8, 1.2) is 1.0 with standard error 0.4/sqrt(12·2000) ≈ 0.0026
    assert abs(masses.mean() - 1.0) < 5 * 0.4 / np.sqrt(12 * 2000)


def test_shaped_draws_are_nested_lists() -> None:
    text = MONTE_CARLO + '"controller.W1_0" = { distribution = "normal", mean = 0, std = 1, '
    text += "shape = [2, 2] }\n"
    run = expand_runs(campaign_from(text))[0]
    w = run.parameters["controller.W1_0"]
    assert isinstance(w, list)
    assert np.array(w).shape == (2, 2)


def test_run_key_depends_on_values_not_on_order() -> None:
    assert run_key("pd", {"a": 1.0, "b": 2.0}) == run_key("pd", {"b": 2.0, "a": 1.0})
    assert run_key("pd", {"a": 1.0}) != run_key("pd", {"a": 1.0000000000000002})
    assert run_key("pd", {"a": 1.0}) != run_key("neuro_b", {"a": 1.0})
    assert len(run_key("pd", {})) == 16
