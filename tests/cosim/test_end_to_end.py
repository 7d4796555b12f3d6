"""End-to-end co-simulations of the controller FMU and the robot FMU (short horizons).

Expected values come from the plant's Python twin (:mod:`plant_models.dynamics`) and the static
balance of a PD without integral action under gravity, never from the co-simulation itself.
"""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import fsolve

from cosim.master import run_system
from cosim.runner import run_scenario
from cosim.scenario import load_scenario

KP, KD = 10.0, 5.0


def _pd(plant_fmu: Path, controller_fmu: Path, *extra: str, stop: float = 10.0):
    overrides = [
        f"components.plant.fmu={plant_fmu}",
        f"components.controller.fmu={controller_fmu}",
        "sources.reference.period=1e6",  # θ2* stays at +1
        *extra,
    ]
    return load_scenario("pd_b", overrides, stop_time=stop)


def test_pd_loop_equals_the_twin_with_a_zero_delay_sampled_pd(plant_fmu, controller_fmu):
    from plant_models.dynamics import simulate
    from plant_models.parameters import RobotParameters

    scenario = _pd(plant_fmu, controller_fmu, stop=5.0)
    h = scenario.simulation.step_size
    result = run_scenario(scenario).outcome.result
    ref = np.array([3.0, 1.0])

    def pd(t, theta, dtheta):  # (87), computed from θ(t_k) and held over [t_k, t_k + h]
        return -KP * (theta - ref) - KD * dtheta

    twin = simulate(RobotParameters(), pd, 5.0, h)
    every = round(scenario.simulation.output_interval / h)
    for i in (1, 2):
        np.testing.assert_allclose(
            result[f"plant.theta[{i}]"], twin.theta[::every, i - 1], rtol=0, atol=1e-9
        )


def test_pd_stays_bounded_and_settles_at_the_static_gravity_offset(plant_fmu, controller_fmu):
    from plant_models.dynamics import gravity_torque
    from plant_models.parameters import RobotParameters

    p = RobotParameters()
    ref = np.array([3.0, 1.0])
    # at rest τ = G(θ) and τ = −Kp(θ − θ*): Kp(θ − θ*) + G(θ) = 0
    theta_eq = fsolve(lambda th: KP * (th - ref) + gravity_torque(th, p.m, p.l, p.g), ref)
    assert np.abs(theta_eq - ref).max() > 0.05  # a real offset, not a trivial check
    result = run_scenario(_pd(plant_fmu, controller_fmu, stop=60.0)).outcome.result
    theta = np.column_stack([result["plant.theta[1]"], result["plant.theta[2]"]])
    assert np.abs(theta).max() < 2 * np.pi
    np.testing.assert_allclose(theta[-1], theta_eq, atol=1e-4)
    assert np.abs(result["plant.dtheta[1]"][-1]) < 1e-4


def test_too_long_a_step_makes_the_sampled_pd_diverge_and_is_detected(plant_fmu, controller_fmu):
    # sampled derivative action is unstable when h·Kd·λmax(M⁻¹) > 2; λmax(M⁻¹) ≈ 64 at θ2 = 0
    # for the paper's robot, so h = 10 ms (3.2) is unstable and h = 5 ms (1.6) is not
    from plant_models.dynamics import mass_matrix
    from plant_models.parameters import RobotParameters

    p = RobotParameters()
    lam = np.linalg.eigvalsh(np.linalg.inv(mass_matrix(np.zeros(2), p.m, p.l, p.r))).max()
    assert 0.01 * KD * lam > 2 > 0.005 * KD * lam
    bounds = ["divergence.bounds.plant.dtheta=50.0"]
    fast = run_scenario(_pd(plant_fmu, controller_fmu, *bounds, stop=5.0)).outcome
    assert not fast.diverged
    slow = _pd(plant_fmu, controller_fmu, *bounds, "simulation.step_size=0.01", stop=5.0)
    outcome = run_scenario(slow).outcome
    assert outcome.diverged
    assert "plant.dtheta" in outcome.reason
    assert 0.0 < outcome.diverged_at < 5.0
    assert outcome.result["time"][-1] == outcome.diverged_at


def test_ssp_cross_check_with_the_robot_and_the_controller(plant_fmu, controller_fmu, tmp_path):
    from fmpy.ssp.simulation import simulate_ssp

    from cosim.ssp import export_ssp, read_parameter_set, sources_as_fmus
    from plant_models.build import build_reference_fmu

    scenario = _pd(plant_fmu, controller_fmu, "sources.reference.period=4.0", stop=2.0)
    build_reference_fmu(tmp_path)
    system, h = sources_as_fmus(scenario.system, tmp_path), scenario.simulation.step_size
    ssp = export_ssp(system, tmp_path / "pd.ssp", stop_time=2.0, step_size=h)
    ref = simulate_ssp(str(ssp), stop_time=2.0, step_size=h, parameter_set=read_parameter_set(ssp))
    ours = run_system(system, 2.0, h, algorithm="jacobi", ssp_compatible=True).result
    n = min(len(ref), len(ours) - 1)
    assert n >= 399
    for name in ("plant.theta[1]", "plant.theta[2]", "controller.u[1]", "controller.u[2]"):
        np.testing.assert_allclose(ref[name][:n], ours[name][1 : n + 1], rtol=0, atol=1e-12)
    assert np.abs(ref["plant.theta[2]"]).max() > 0.1


@pytest.mark.slow
def test_weight_search_runs_windows_and_writes_the_weights(plant_fmu, controller_fmu, tmp_path):
    scenario = load_scenario(
        "weight_search",
        [
            f"components.plant.fmu={plant_fmu}",
            f"components.controller.fmu={controller_fmu}",
            "weight_search.window=5.0",
            "weight_search.loops=3",
        ],
    )
    record = run_scenario(scenario, tmp_path)
    windows = record.extra["weight_search"]["windows"]
    assert 1 <= len(windows) <= 3
    errors = [w["rms_error"] for w in windows]
    accepted = record.extra["weight_search"]["accepted_loop"]
    # accepted windows decrease the error; the search stops at the first that does not
    assert all(a > b for a, b in itertools.pairwise(errors[:accepted]))
    if len(errors) > accepted:  # the window that stopped the search: worse or inadmissible
        assert errors[accepted] is None or errors[accepted] >= errors[accepted - 1]
    assert (tmp_path / "weight_search_weights.toml").is_file()


@pytest.mark.timeout(300)
def test_ctrl_c_ends_a_weight_search_and_its_files_are_partial(
    plant_fmu, controller_fmu, tmp_path, interrupt_after
):
    """Not only the window running: the search stops there, and its files (the weights
    snippet too) are written as partial results."""
    scenario = load_scenario(
        "weight_search",
        [f"components.plant.fmu={plant_fmu}", f"components.controller.fmu={controller_fmu}"],
    )
    interrupt_after(0.05)  # 50 ms into a window of 20,000 steps
    record = run_scenario(scenario, tmp_path, progress=False)
    search = record.extra["weight_search"]
    assert search["stop_reason"] == f"interrupted in window {len(search['windows'])}"
    assert record.partial
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == [
        "weight_search.partial.csv",
        "weight_search.partial.json",
        "weight_search_weights.partial.toml",
    ]


def test_effective_gains_of_the_pd_baseline_are_its_gains(plant_fmu, controller_fmu):
    from cosim.runner import effective_gains

    # (87): τ = −Kp(θ − θ*) − Kd(θ̇ − θ̇*), so −∂τ/∂θ = Kp and −∂τ/∂θ̇ = Kd exactly
    kp, kd = effective_gains(_pd(plant_fmu, controller_fmu), [3.0, 1.0], 1e-4)
    np.testing.assert_allclose(kp, KP * np.eye(2), atol=1e-8)
    np.testing.assert_allclose(kd, KD * np.eye(2), atol=1e-8)


def test_velocity_level_cosimulation_equals_the_monolithic_loop(plant_fmu, controller_fmu):
    """The master's ordering and wiring (x ← θ̇, dx ← θ̈, q ← θ, ...) reproduce a loop that
    calls the controller core and the plant's twin directly, with the same sampled timing.

    The core is the native one the FMU steps (held equal to the NumPy reference to rounding in
    tests/fmu_controller/test_native_core.py): this learning loop crosses the dead-zone boundary,
    so a rounding-level difference would grow to ~1e-4 here and hide a wiring error."""
    from cosim.sources import Reference
    from fmu_controller.controller_config import Compensator, ControllerConfig
    from fmu_controller.native_core import NativeCore
    from plant_models import dynamics
    from plant_models.parameters import RobotParameters

    overrides = [f"components.plant.fmu={plant_fmu}", f"components.controller.fmu={controller_fmu}"]
    scenario = load_scenario("velocity", overrides, stop_time=2.0)
    h = scenario.simulation.step_size
    every = round(scenario.simulation.output_interval / h)
    result = run_scenario(scenario).outcome.result

    # the core configured with the scenario's parameters (independent of the FMU's defaults)
    given = scenario.system.component("controller").parameters
    base = ControllerConfig.velocity_level(Compensator.EXACT)
    identifier = dataclasses.replace(
        base.identifier,
        a_matrix=np.array(given["A"], dtype=float),
        w1_0=np.array(given["W1_0"], dtype=float),
        w2_0=np.array(given["W2_0"], dtype=float),
        r=float(given["r"]),
    )
    config = base.replace(
        identifier=identifier,
        torque_limit=float(given["torque_limit"]),
        lambda_outer=np.array(given["lambda_outer"], dtype=float),
    )
    params = RobotParameters(D=1.0)
    reference = Reference(transition=2.0)
    x = np.zeros(4)
    ddtheta = dynamics.forward_dynamics(x[:2], x[2:], np.zeros(2), 0.0, params)  # τ = 0 before
    core = NativeCore(config)
    core.reset(x[2:])
    theta = [x[:2].copy()]
    for k in range(round(2.0 / h)):
        t = k * h
        r = reference.values(t)
        # inputs in the FMU's order: x, dx, x_ref, dx_ref, u_excitation, q, q_ref
        inputs = [*x[2:], *ddtheta, *r[2:4], *r[4:6], 0.0, 0.0, *x[:2], *r[0:2]]
        u = np.array(core.step(inputs, h)[0:2])
        x = dynamics.advance(x, u, t, h, params)
        ddtheta = dynamics.forward_dynamics(x[:2], x[2:], u, t + h, params)
        theta.append(x[:2].copy())
    theta = np.array(theta)[::every]
    assert np.abs(theta).max() > 0.5  # the arm moved
    for i in (1, 2):
        np.testing.assert_allclose(result[f"plant.theta[{i}]"], theta[:, i - 1], atol=1e-8)


def test_identification_input_drives_the_robot_with_a_zero_order_hold(plant_fmu, controller_fmu):
    from plant_models.dynamics import simulate
    from plant_models.parameters import RobotParameters

    overrides = [
        f"components.plant.fmu={plant_fmu}",
        f"components.controller.fmu={controller_fmu}",
        "simulation.output_interval=0.005",
    ]
    scenario = load_scenario("identification", overrides, stop_time=3.0)
    h = scenario.simulation.step_size
    result = run_scenario(scenario).outcome.result
    t = result["time"]
    np.testing.assert_allclose(result["excitation.value[1]"], 7.0 * np.sin(t), atol=1e-12)
    # identify mode: u = u_excitation; the row at t_k holds the torque of [t_{k−1}, t_k]
    np.testing.assert_allclose(result["controller.u[1]"][1:], 7.0 * np.sin(t[:-1]), atol=1e-12)
    np.testing.assert_allclose(result["controller.u[2]"], 0.0, atol=0.0)
    twin = simulate(
        RobotParameters(t_change=1e9), lambda tk, th, dth: [7.0 * np.sin(tk), 0.0], 3.0, h
    )
    for i in (1, 2):
        np.testing.assert_allclose(
            result[f"plant.theta[{i}]"], twin.theta[:, i - 1], rtol=0, atol=1e-9
        )


@pytest.mark.parametrize(
    "bad",
    ["controller.kp=[[-1.0, 0.0], [0.0, -1.0]]", "plant.D=inf", "controller.compensator=9"],
    ids=["kp", "D-inf", "compensator"],
)
def test_a_run_that_cannot_start_writes_nothing_and_keeps_the_earlier_result(
    plant_fmu, controller_fmu, tmp_path, capsys, bad
):
    from cosim.cli import main

    args = [
        "run",
        "pd_b",
        "--set",
        f"components.plant.fmu={plant_fmu}",
        "--set",
        f"components.controller.fmu={controller_fmu}",
        "--stop-time",
        "1",
        "--out",
        str(tmp_path),
        "--no-progress",
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert f"wrote {tmp_path / 'pd_b.csv'}, {tmp_path / 'pd_b.json'}" in out
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert len(before["pd_b.csv"]) > 1000
    assert main([*args, "--set", bad]) != 0
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1
    assert bad.split("=")[0].split(".")[-1] in captured.err
    assert "nothing written" in captured.err
    assert "wrote" not in captured.out
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert after == before  # same files, same bytes, no temporary file left behind
    scenario = _pd(plant_fmu, controller_fmu, bad)
    record = run_scenario(scenario, tmp_path / "kept", keep_failures=True)
    assert record.failed
    assert record.files == []
    assert not (tmp_path / "kept").exists() or not any((tmp_path / "kept").iterdir())


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_demo_runs_scenarios_in_workers_and_a_scenario_that_cannot_start_fails_it(
    fmu_dist, tmp_path, capsys
):
    from cosim.cli import main

    dist = fmu_dist
    broken = tmp_path / "pd_rejected.toml"  # a user's file extending a built-in scenario
    broken.write_text(
        'extends = "pd_b"\n[simulation]\nstop_time = 1.0\n'
        "[components.controller.parameters]\nkp = [[-1.0, 0.0], [0.0, -1.0]]\n"
    )
    args = [
        "demo",
        "--dist",
        str(dist),
        "--out",
        str(tmp_path / "r"),
        "--reports",
        str(tmp_path / "reports"),
        "--only",
        "neuro_d",
    ]
    assert main(args) == 0  # a diverged run is a result
    out = capsys.readouterr().out
    assert "neuro_d: stopped at" in out
    index = (tmp_path / "reports" / "paper" / "index.md").read_text()
    assert "neuro_d" in index
    assert (tmp_path / "r" / "neuro_d.csv").is_file()
    assert main([*args, "--only", str(broken)]) == 1  # ... one that cannot start is an error
    out = capsys.readouterr().out
    assert "pd_rejected: error: could not start" in out
    assert "kp" in out
    assert not (tmp_path / "r" / "pd_rejected.csv").exists()
