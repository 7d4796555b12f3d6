"""Closed-loop tests of the controller on an exactly matching plant (the network itself).

The plant is ``ẋ = A x + W1 σ(x) + W2 φ(x) γ(u) + d(t)`` with the identifier's own, known
weights (learning off unless stated), integrated with RK4 sub-steps while the controller's u is
held over each sample (the sampled-data loop of the FMU). Expected behaviour comes from the
theory of Section 3: (44) dΔ*/dt = AΔ* for (A), the reaching/sliding conditions (63)–(64) for (C),
the constraints of (77) for (D).
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from collections.abc import Callable

import numpy as np
import pytest
import scipy.linalg

from fmu_controller.activations import ActivationParameters, phi, sigma
from fmu_controller.controller import (
    Compensator,
    ControllerConfig,
    ControllerState,
    ControlLevel,
    Measurement,
    Mode,
    compute_control,
    controller_step,
    flat_outputs,
    initial_output,
)
from fmu_controller.errors import ConfigurationError, InfeasibleDesignError
from fmu_controller.identifier import advance
from fmu_controller.identifier_config import IdentifierConfig

W1 = np.array([[0.4, -0.3], [0.2, 0.1]])
W2 = np.array([[2.0, 0.3], [-0.2, 1.5]])
A = np.diag([-1.5, -1.0])
DT = 1e-3


def identifier(a: np.ndarray = A, learning: bool = False) -> IdentifierConfig:
    return IdentifierConfig(
        a_matrix=a,
        activation=ActivationParameters.paper(2),
        k1p=np.diag([5.0, 2.0]),
        k2p=np.diag([5.0, 2.0]),
        eta=0.01,
        q0=np.eye(2),
        r=1.0,
        w1_0=W1,
        w2_0=W2,
        input_bound=math.inf,
        series_parallel=True,
        substeps=1,
        learning=learning,
    )


def network_rhs(cfg: IdentifierConfig, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    p = cfg.activation
    return cfg.a_matrix @ x + cfg.w1_0 @ sigma(x, p) + cfg.w2_0 @ (phi(x, p) * u)


Disturbance = Callable[[float], np.ndarray]


def no_disturbance(t: float) -> np.ndarray:
    return np.zeros(2)


def simulate(
    config: ControllerConfig,
    x0: np.ndarray,
    t_end: float,
    x_ref: np.ndarray,
    disturbance: Disturbance = no_disturbance,
    substeps: int = 1,
) -> dict[str, np.ndarray]:
    """Position-level loop on the matching plant, constant reference x_ref (ϕ = 0)."""
    cfg = config.identifier
    x = np.array(x0, dtype=float)
    state = ControllerState.initial(config, x)
    u_prev = np.zeros(2)
    rows: dict[str, list] = {"t": [], "delta": [], "ddelta": [], "u": [], "u1": [], "u2": []}
    h = DT / substeps
    for k in range(round(t_end / DT)):
        t = k * DT
        dx = network_rhs(cfg, x, u_prev) + disturbance(t)  # measured with the held input
        m = Measurement(x=x.copy(), dx=dx, x_ref=x_ref, dx_ref=np.zeros(2))
        state, out = controller_step(config, state, m, DT)
        u = out.u
        rows["t"].append(t)
        rows["delta"].append(out.delta_star)
        rows["ddelta"].append(network_rhs(cfg, x, u) + disturbance(t))  # dΔ*/dt just after t
        rows["u"].append(u)
        rows["u1"].append(out.u1)
        rows["u2"].append(out.u2)
        for i in range(substeps):  # RK4 of the plant with u held
            s = t + i * h

            def f(y, s=s, u=u):
                return network_rhs(cfg, y, u) + disturbance(s)

            k1 = f(x)
            k2 = f(x + 0.5 * h * k1, s + 0.5 * h)
            k3 = f(x + 0.5 * h * k2, s + 0.5 * h)
            k4 = f(x + h * k3, s + h)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        u_prev = u
    return {key: np.array(value) for key, value in rows.items()}


def fitted_rate(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    sel = (t >= t0) & (t <= t1)
    slope, _ = np.polyfit(t[sel], np.log(np.abs(y[sel])), 1)
    return float(slope)


def controller(comp: Compensator, ident: IdentifierConfig | None = None, **kw) -> ControllerConfig:
    return ControllerConfig(identifier=ident or identifier(), compensator=comp, **kw)


X_REF = np.array([0.5, -0.2])
X0 = X_REF + np.array([1.0, -0.8])


# ----------------------------------------------------------------------------- (A) and (B)


@pytest.mark.parametrize("learning", [False, True])
def test_exact_compensation_tracking_error_decays_with_the_eigenvalues_of_a(learning):
    """(44): dΔ*/dt = AΔ* despite a disturbance; per-channel rates = eig(A) within 1%."""

    def d(t: float) -> np.ndarray:
        return np.array([0.5, -0.3]) + 0.2 * np.sin(np.array([t, 2 * t]))

    cfg = controller(Compensator.EXACT, identifier(learning=learning))
    res = simulate(cfg, X0, 4.0, X_REF, d if not learning else no_disturbance)
    for i, rate in enumerate(np.diag(A)):
        assert fitted_rate(res["t"], res["delta"][:, i], 0.2, 3.5) == pytest.approx(rate, rel=0.01)


def test_without_compensation_a_constant_disturbance_leaves_the_offset_of_41():
    """U2 = 0: (41) settles at Δ* = −A⁻¹d, which (A) removes."""
    d = np.array([0.5, -0.3])
    res = simulate(controller(Compensator.NONE), X0, 7.0, X_REF, lambda t: d)
    assert np.allclose(res["delta"][-1], -np.linalg.solve(A, d), atol=2e-3)
    res = simulate(controller(Compensator.EXACT), X0, 7.0, X_REF, lambda t: d)
    assert np.max(np.abs(res["delta"][-1])) < 1e-3


def test_exact_compensation_with_a_non_diagonal_a_follows_expm():
    a = np.array([[-1.0, 0.5], [-0.4, -2.0]])
    cfg = controller(Compensator.EXACT, identifier(a))
    res = simulate(cfg, X0, 2.0, X_REF, lambda t: np.array([0.3, 0.1]))
    delta0 = X0 - X_REF
    for t_check in (0.5, 1.0, 2.0 - DT):
        k = round(t_check / DT)
        expected = scipy.linalg.expm(a * res["t"][k]) @ delta0
        assert np.allclose(res["delta"][k], expected, rtol=0.01, atol=0.01 * np.abs(delta0).max())


@pytest.mark.parametrize("tau", [0.0, 2.5 * DT])
def test_approximate_compensation_converges_with_the_rates_of_a(tau):
    """(48): dΔ*/dt = AΔ* + δ; δ = O(τ) is small for a slowly varying disturbance."""
    cfg = controller(Compensator.APPROXIMATE, difference_interval=tau)
    res = simulate(cfg, X0, 4.0, X_REF, lambda t: np.array([0.5, -0.3]))
    for i, rate in enumerate(np.diag(A)):
        assert fitted_rate(res["t"], res["delta"][:, i], 0.2, 3.0) == pytest.approx(rate, rel=0.02)


def test_finite_difference_history_holds_only_what_tau_needs():
    cfg = controller(Compensator.APPROXIMATE, difference_interval=3.5 * DT)
    state = ControllerState.initial(cfg, X0)
    m = Measurement(x=X0, x_ref=X_REF)
    for _ in range(20):
        state, _ = controller_step(cfg, state, m, DT)
        assert len(state.history_t) <= 5
    assert state.history_t[0] <= state.time - 3.5 * DT + 1e-12


# ----------------------------------------------------------------------------- (C)

D_BAR = 0.6


def bounded_disturbance(t: float) -> np.ndarray:
    return D_BAR * np.array([math.sin(3 * t), math.cos(5 * t)]) / math.sqrt(2)  # ‖d‖ ≤ d̄


def test_sliding_mode_reaches_and_stays_in_the_boundary_layer():
    p3 = np.diag([1 / 3, 1 / 2])
    k = 1.5 * float(np.max(np.diag(p3))) * D_BAR  # (64) with margin
    eps = 0.02
    cfg = controller(Compensator.SLIDING, k_sliding=k, boundary_layer=eps, disturbance_bound=D_BAR)
    res = simulate(cfg, X0, 3.0, X_REF, bounded_disturbance)
    delta = res["delta"]
    for i, a_i in enumerate(-np.diag(A)):
        # per channel d|Δ_i|/dt ≤ −(2a_i k − d̄) outside the layer: reaching-time bound
        t_reach_bound = abs(X0[i] - X_REF[i]) / (2 * a_i * k - D_BAR)
        inside = np.abs(delta[:, i]) <= eps * 1.01
        first = int(np.argmax(inside))
        assert inside[first]
        assert res["t"][first] <= t_reach_bound + 0.01
        assert np.all(inside[first:])  # stays


def test_pure_sliding_mode_satisfies_the_sliding_condition_outside_the_chattering_band():
    """ε = 0: dV/dt = 2Δ*ᵀP3 dΔ*/dt < 0 wherever Δ* is outside the sampling band (63)."""
    p3 = np.diag([1 / 3, 1 / 2])
    k = 1.5 * 0.5 * D_BAR
    cfg = controller(Compensator.SLIDING, k_sliding=k, boundary_layer=0.0)
    res = simulate(cfg, X0, 3.0, X_REF, bounded_disturbance)
    delta, ddelta = res["delta"], res["ddelta"]
    band = 10 * (np.max(np.abs(np.linalg.inv(p3) * k)) + D_BAR + 3.0) * DT
    outside = np.max(np.abs(delta), axis=1) > band
    assert outside.sum() > 100
    vdot = 2 * np.einsum("ij,jk,ik->i", delta, p3, ddelta)
    assert np.all(vdot[outside] < 0)
    assert np.max(np.abs(delta[-500:])) < band  # reached the band and chatters in it


def test_gain_rule_64_is_checked_by_the_configuration():
    with pytest.raises(ConfigurationError) as info:
        controller(Compensator.SLIDING, k_sliding=0.29, disturbance_bound=D_BAR)
    assert info.value.field == "k_sliding"
    controller(Compensator.SLIDING, k_sliding=0.31, disturbance_bound=D_BAR)


# ----------------------------------------------------------------------------- (D)


def test_local_optimal_unconstrained_is_minus_k_delta_and_converges():
    cfg = controller(Compensator.LOCAL_OPTIMAL)
    assert np.allclose(cfg.local_optimal_gain, np.diag([20 / 3, 10.0]))  # R4⁻¹P4, Q4=I/2, R4=I/20
    res = simulate(cfg, X0, 3.0, X_REF)
    assert np.allclose(res["u2"], -res["delta"] @ cfg.local_optimal_gain.T, atol=1e-12)
    # matching plant: dΔ*/dt = (A − K)Δ*
    for i, rate in enumerate(np.diag(A - cfg.local_optimal_gain)):
        assert fitted_rate(res["t"], res["delta"][:, i], 0.05, 0.6) == pytest.approx(rate, rel=0.01)


def test_constrained_local_optimal_respects_77_and_equals_the_unconstrained_law_when_inactive():
    a0 = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    loose = controller(Compensator.LOCAL_OPTIMAL, a0=a0, b0=np.full(4, 1e3))
    free = controller(Compensator.LOCAL_OPTIMAL)
    res_loose = simulate(loose, X0, 1.0, X_REF)
    res_free = simulate(free, X0, 1.0, X_REF)
    assert np.allclose(res_loose["u"], res_free["u"], atol=1e-9)
    b0 = np.array([2.0, 2.0, 2.0, 2.0])
    tight = controller(Compensator.LOCAL_OPTIMAL, a0=a0, b0=b0)
    res = simulate(tight, X0, 1.0, X_REF)
    lhs = (res["u1"] + res["u2"]) @ a0.T
    assert np.all(lhs <= b0 + 1e-6)
    assert np.any(np.isclose(lhs, b0, atol=1e-6))  # the constraints were active


def test_constraint_on_the_applied_input_bounds_gamma_u():
    """qp_on_input: A0(U1 + [W2φ]⁻¹U2) ≤ B0, i.e. the applied γ(u) of (39) respects the bounds."""
    a0 = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    b0 = np.full(4, 0.3)
    cfg = controller(Compensator.LOCAL_OPTIMAL, a0=a0, b0=b0, qp_on_input=True)
    res = simulate(cfg, X0, 1.0, X_REF)
    assert np.all(res["u"] @ a0.T <= b0 + 1e-6)
    assert np.any(np.isclose(res["u"] @ a0.T, b0, atol=1e-6))
    free = simulate(controller(Compensator.LOCAL_OPTIMAL), X0, 1.0, X_REF)
    assert np.max(np.abs(free["u"])) > 0.3  # the bound is binding


def test_paper_lambda4_of_91_is_reported_as_infeasible():
    with pytest.raises(InfeasibleDesignError):
        controller(Compensator.LOCAL_OPTIMAL, lambda4=4.5 * np.eye(2))


# ----------------------------------------------------------------------------- velocity level


D_VEL = np.array([0.3, -0.2])


def test_velocity_level_exact_compensation_drives_the_position_error_to_zero():
    """x = θ̇ network plant, q̇ = x: Δ* = ė + Λe decays with eig(A), then e with −Λ."""
    cfg = controller(Compensator.EXACT, level=ControlLevel.VELOCITY, lambda_outer=2.0 * np.eye(2))
    icfg = cfg.identifier
    q, x = np.array([0.5, -0.5]), np.array([0.0, 0.0])
    q_ref = np.array([1.0, 0.2])
    state = ControllerState.initial(cfg, x)
    u_prev = np.zeros(2)
    deltas, times = [], []
    for k in range(6000):
        dx = network_rhs(icfg, x, u_prev) + D_VEL
        m = Measurement(x=x, dx=dx, x_ref=np.zeros(2), dx_ref=np.zeros(2), q=q, q_ref=q_ref)
        state, out = controller_step(cfg, state, m, DT)
        deltas.append(out.delta_star)
        times.append(k * DT)
        for _ in range(2):  # RK4 on (q, x) with u held
            h = DT / 2

            def f(y, u=out.u):
                return np.concatenate([y[2:], network_rhs(icfg, y[2:], u) + D_VEL])

            y = np.concatenate([q, x])
            k1 = f(y)
            k2 = f(y + 0.5 * h * k1)
            k3 = f(y + 0.5 * h * k2)
            k4 = f(y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            q, x = y[:2], y[2:]
        u_prev = out.u
    deltas_arr = np.array(deltas)
    for i, rate in enumerate(np.diag(A)):
        assert fitted_rate(np.array(times), deltas_arr[:, i], 0.2, 2.5) == pytest.approx(
            rate, rel=0.01
        )
    # (e, Δ*) obey ė = −Λe + Δ*, dΔ*/dt = AΔ*: compare with the matrix exponential
    e0 = np.array([0.5, -0.5]) - q_ref
    big = np.block([[-2.0 * np.eye(2), np.eye(2)], [np.zeros((2, 2)), A]])
    expected = (scipy.linalg.expm(big * 6.0) @ np.concatenate([e0, 2.0 * e0]))[:2]
    assert np.allclose(q - q_ref, expected, atol=2e-4)
    assert np.max(np.abs(q - q_ref)) < 5e-3


# ----------------------------------------------------------------------------- step semantics


def test_controller_step_holds_the_control_of_the_measurement_and_then_advances():
    cfg = controller(Compensator.SLIDING, identifier(learning=True), boundary_layer=0.1)
    state = ControllerState.initial(cfg, X0 + 0.1)
    before = state.to_dict()
    m = Measurement(x=X0, dx=np.zeros(2), x_ref=X_REF)
    control = compute_control(cfg, state, m)
    new_state, out = controller_step(cfg, state, m, DT)
    assert state.to_dict() == before  # pure
    assert np.array_equal(out.u, control.u)
    assert np.array_equal(new_state.u_prev, control.u)
    expected_ident, info = advance(cfg.identifier, state.identifier, X0, control.u, DT)
    assert np.array_equal(new_state.identifier.x_hat, expected_ident.x_hat)
    assert np.array_equal(new_state.identifier.w2, expected_ident.w2)
    assert out.identification_error == info.identification_error
    assert new_state.time == DT
    first = initial_output(cfg, state, m)
    assert np.array_equal(first.u, control.u)
    assert np.array_equal(first.x_hat, state.identifier.x_hat)


def test_identify_mode_applies_the_excitation():
    cfg = controller(Compensator.SLIDING, mode="identify", torque_limit=5.0)
    state = ControllerState.initial(cfg, X0)
    m = Measurement(x=X0, x_ref=X_REF, u_excitation=np.array([7.0, -1.0]))
    _, out = controller_step(cfg, state, m, DT)
    assert np.array_equal(out.u, [5.0, -1.0])
    assert np.array_equal(out.u2, [0.0, 0.0])


def test_pd_baseline_in_the_controller_is_87_at_both_levels():
    cfg = controller(Compensator.PD)
    m = Measurement(x=np.array([1.0, 2.0]), dx=np.array([0.5, 0.0]), x_ref=np.array([3.0, 0.0]))
    out = compute_control(cfg, ControllerState.initial(cfg, m.x), m)
    assert np.allclose(out.u, [-10 * (1 - 3) - 5 * 0.5, -10 * 2.0])
    cfg = controller(Compensator.PD, level=ControlLevel.VELOCITY)
    m = Measurement(x=np.array([0.5, 0.0]), q=np.array([1.0, 2.0]), q_ref=np.array([3.0, 0.0]))
    out = compute_control(cfg, ControllerState.initial(cfg, m.x), m)
    assert np.allclose(out.u, [-10 * (1 - 3) - 5 * 0.5, -10 * 2.0])


def test_indefinite_pd_gains_are_rejected_unless_requested_as_a_linear_law():
    kp = np.array([[-0.86, 0.40], [-1.31, 0.49]])  # the linearised gains of a neurocontroller
    kd = np.array([[-0.58, 0.40], [-0.87, 0.49]])
    with pytest.raises(ConfigurationError, match="kp"):
        controller(Compensator.PD, kp=kp, kd=kd)
    cfg = controller(Compensator.PD, kp=kp, kd=kd, pd_any_gains=True)
    m = Measurement(x=np.array([1.0, 2.0]), dx=np.array([0.5, -0.2]), x_ref=np.array([3.0, 0.0]))
    out = compute_control(cfg, ControllerState.initial(cfg, m.x), m)
    error, rate = m.x - m.x_ref, m.dx
    np.testing.assert_allclose(out.u, -kp @ error - kd @ rate, rtol=1e-12)  # still (87)
    with pytest.raises(ConfigurationError, match="pd_any_gains"):
        controller(Compensator.PD, pd_any_gains="yes")


def test_singular_w2_gives_finite_control_and_reports_the_condition():
    cfg = controller(Compensator.LOCAL_OPTIMAL)
    state = ControllerState.initial(cfg, X0)
    state.identifier.w2 = np.array([[1.0, 2.0], [0.5, 1.0]])  # rank one
    out = compute_control(cfg, state, Measurement(x=X0, x_ref=X_REF))
    assert np.all(np.isfinite(out.u))
    assert out.w2phi_condition > 1e15


def test_state_round_trip_is_exact_and_the_run_continues_identically():
    cfg = controller(Compensator.APPROXIMATE, identifier(learning=True), difference_interval=2.5e-3)
    state = ControllerState.initial(cfg, X0)
    for k in range(7):
        m = Measurement(x=X0 + 0.01 * k, x_ref=X_REF)
        state, _ = controller_step(cfg, state, m, DT)
    restored = ControllerState.from_dict(json.loads(json.dumps(state.to_dict())), 2)
    assert restored.to_dict() == state.to_dict()
    m = Measurement(x=X0 + 0.1, x_ref=X_REF)
    a_state, a_out = controller_step(cfg, state, m, DT)
    b_state, b_out = controller_step(cfg, restored, m, DT)
    assert np.array_equal(a_out.u, b_out.u)
    assert a_state.to_dict() == b_state.to_dict()
    copy = state.copy()
    copy.history_x[0][0] = 99.0
    assert state.history_x[0][0] != 99.0


@pytest.mark.parametrize(
    "mutate",
    [
        lambda d: d.pop("time"),
        lambda d: d.update(u_prev=[1.0]),
        lambda d: d.update(u_prev=[1.0, math.nan]),
        lambda d: d.update(time="0"),
        lambda d: d.update(history_t=[0.0, 0.0], history_x=[[0, 0], [0, 0]]),
        lambda d: d.update(history_x=[]),
        lambda d: d.update(extra=1),
    ],
)
def test_hostile_state_dicts_are_rejected(mutate):
    cfg = controller(Compensator.APPROXIMATE)
    state, _ = controller_step(cfg, ControllerState.initial(cfg, X0), Measurement(x=X0), DT)
    data = state.to_dict()
    mutate(data)
    with pytest.raises(ValueError, match=r"\w"):
        ControllerState.from_dict(data, 2)


# ----------------------------------------------------------------------------- configuration


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("compensator", 7),
        ("compensator", "fuzzy"),
        ("level", 2),
        ("mode", "bogus"),
        ("kp", np.eye(3)),
        ("kp", -np.eye(2)),
        ("kd", [[1.0, math.nan], [0.0, 1.0]]),
        ("k_sliding", 0.0),
        ("k_sliding", math.inf),
        ("boundary_layer", -0.1),
        ("disturbance_bound", math.nan),
        ("difference_interval", -1e-3),
        ("q4", [[1.0, 0.5], [0.0, 1.0]]),
        ("r4", -np.eye(2)),
        ("lambda4", np.zeros((2, 2))),
        ("k_local_optimal", 0.0),
        ("k_local_optimal", math.inf),
        ("k_local_optimal", "x"),
        ("a0", np.ones((2, 3))),
        ("b0", np.ones(3)),
        ("torque_limit", -1.0),
        ("torque_limit", math.nan),
        ("lambda_outer", -np.eye(2)),
        ("inverse_method", "magic"),
        ("inverse_threshold", 0.0),
        ("sliding_p3_inverse", "yes"),
        ("qp_on_input", 1),
        ("identifier_uses_dx", "no"),
        ("identifier", None),
    ],
)
def test_every_configuration_error_names_its_field(field, value):
    kwargs = {"identifier": identifier(), "compensator": Compensator.SLIDING}
    if field == "b0":
        kwargs["a0"] = np.ones((2, 2))
    kwargs[field] = value
    with pytest.raises(ConfigurationError) as info:
        ControllerConfig(**kwargs)
    assert info.value.field == field


def test_enums_accept_names_and_fmu_integers_and_negative_k_means_lq_gain():
    cfg = ControllerConfig(
        identifier=identifier(), compensator=4, level="velocity", mode=1, k_local_optimal=-1.0
    )
    assert cfg.compensator is Compensator.LOCAL_OPTIMAL
    assert cfg.level is ControlLevel.VELOCITY
    assert cfg.mode is Mode.CONTROL
    assert cfg.k_local_optimal is None
    assert np.allclose(cfg.local_optimal_gain, np.diag([20 / 3, 10.0]))
    assert dataclasses.replace(cfg, k_sliding=3.0).k_sliding == 3.0
    with pytest.raises(ConfigurationError):
        dataclasses.replace(cfg, k_sliding=-3.0)


@pytest.mark.parametrize("comp", list(Compensator))
def test_paper_and_velocity_level_configurations_build(comp):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper's W2⁰ is nearly singular (r ≥ σmin)
        paper = ControllerConfig.paper(comp)
    assert paper.level is ControlLevel.POSITION
    assert np.array_equal(paper.kp, 10 * np.eye(2))
    if comp is Compensator.LOCAL_OPTIMAL:
        assert np.allclose(paper.local_optimal_gain, 20 * np.eye(2))  # printed (92)
    if comp is Compensator.SLIDING:
        assert np.allclose(paper.sliding_gain_matrix, 10 * np.eye(2))  # printed (90)
    vel = ControllerConfig.velocity_level(comp)
    assert vel.level is ControlLevel.VELOCITY


_NATIVE_VARIANTS = [
    {},
    {"mode": Mode.IDENTIFY, "identifier_uses_dx": True},
    {"boundary_layer": 0.05, "torque_limit": 3.0, "identifier_uses_dx": True},
    {"difference_interval": 2.5e-3, "inverse_method": "damped", "inverse_threshold": 0.5},
    {"a0": np.array([[1.0, 0.0], [0.0, -1.0]]), "b0": np.array([0.5, 0.5])},
    {"a0": np.array([[1.0, 1.0]]), "b0": np.array([0.2]), "qp_on_input": True},
]


@pytest.mark.parametrize("comp", list(Compensator))
@pytest.mark.parametrize("level", list(ControlLevel))
def test_native_core_step_equals_the_numpy_step_on_random_samples(comp, level):
    """One step of the native core (the FMUs' path) from the state of the NumPy reference, on
    random measurements: outputs and the new state agree (the long runs are in
    test_native_core.py)."""
    from fmu_controller.native_core import NativeCore

    rng = np.random.default_rng(100 + int(comp) * 10 + int(level))
    for changes in _NATIVE_VARIANTS:
        ident_cfg = dataclasses.replace(
            identifier(learning=True),
            series_parallel=bool(rng.integers(2)),
            input_bound=float(rng.choice([math.inf, 2.0])),
            substeps=int(rng.integers(1, 3)),
            eta=float(rng.choice([0.01, 10.0])),  # 10: inside the dead zone (17)
        )
        cfg = controller(comp, ident_cfg, level=level, **changes)
        core = NativeCore(cfg, history_capacity=8)
        state = ControllerState.initial(cfg, rng.normal(size=2))
        for _ in range(8):
            values = rng.normal(size=(7, 2))
            core.load_state_dict(state.to_dict())
            native = core.step(values.ravel().tolist(), DT)
            state, out = controller_step(cfg, state, Measurement(*values), DT)
            flat = flat_outputs(out)
            assert np.allclose(native[: len(flat)], flat, rtol=1e-10, atol=1e-10)
            assert native[core.layout.qp_exitflag] == out.qp_exitflag
            got = core.state_dict()
            assert got["history_t"] == state.to_dict()["history_t"]
            assert np.allclose(got["identifier"]["w2"], state.identifier.w2, atol=1e-10)


def test_native_core_rejects_what_controller_step_rejects():
    from fmu_controller.native_core import NativeCore, NativeCoreError

    cfg = controller(Compensator.EXACT)
    state = ControllerState.initial(cfg, np.zeros(2))
    core = NativeCore(cfg)
    core.reset(np.zeros(2))
    bad = [math.nan] + [0.0] * 13
    with pytest.raises(ValueError, match=r"SVD|finite"):  # LinAlgError: NaN in W2φ
        controller_step(cfg, state, Measurement(*np.array(bad).reshape(7, 2)), DT)
    with pytest.raises(NativeCoreError, match="finite"):
        core.step(bad, DT)
    with pytest.raises(ValueError, match="dt"):
        controller_step(cfg, state, Measurement(np.zeros(2)), 0.0)
    with pytest.raises(NativeCoreError, match="dt"):
        core.step([0.0] * 14, 0.0)


# ----------------------------------------------------------------------------- on the robot twin


def robot_rms_after_change(config: ControllerConfig, t_end: float = 16.0) -> float:
    """Velocity-level loop on the robot twin (change at 8 s); RMS ‖θ − θ*‖ over [8 s, t_end].

    The controller is the native core (held equal to controller_step in test_native_core.py;
    16,000 NumPy steps per run would cost ≈ 4 s each)."""
    from fmu_controller.native_core import NativeCore
    from plant_models import dynamics
    from plant_models.parameters import RobotParameters

    params = RobotParameters(t_change=8.0)
    x4 = np.zeros(4)
    core = NativeCore(config)
    core.reset(x4[2:])
    tau = np.zeros(2)
    q_ref = np.array([1.0, -0.5])
    err2, count = 0.0, 0
    zeros = [0.0, 0.0]
    for k in range(round(t_end / DT)):
        t = k * DT
        dd = dynamics.forward_dynamics(x4[:2], x4[2:], tau, t, params)
        inputs = [*x4[2:], *dd, *zeros, *zeros, *zeros, *x4[:2], *q_ref]
        tau = np.array(core.step(inputs, DT)[0:2])
        x4 = dynamics.advance(x4, tau, t, DT, params)
        assert np.all(np.abs(x4) < 100.0), f"diverged at t = {t}"
        if t >= params.t_change:
            e = x4[:2] - q_ref
            err2 += float(e @ e)
            count += 1
    return math.sqrt(err2 / count)


@pytest.mark.slow
def test_velocity_level_defaults_track_the_changed_robot_far_better_than_pd():
    """The issue's claim at velocity level: bounded, and much better than PD (87) after t_change."""
    pd = robot_rms_after_change(ControllerConfig.velocity_level(Compensator.PD))
    assert pd > 0.1  # PD leaves the gravity offset of the heavier arm
    for comp in (
        Compensator.EXACT,
        Compensator.APPROXIMATE,
        Compensator.SLIDING,
        Compensator.LOCAL_OPTIMAL,
    ):
        rms = robot_rms_after_change(ControllerConfig.velocity_level(comp))
        assert rms < 0.2 * pd, comp.name


def test_velocity_level_scales_w2_0_with_the_control_period():
    base = ControllerConfig.velocity_level(Compensator.SLIDING)
    coarse = ControllerConfig.velocity_level(Compensator.SLIDING, control_period=5e-3)
    assert np.allclose(coarse.identifier.w2_0, 5.0 * base.identifier.w2_0)
    assert coarse.identifier.r == pytest.approx(5.0 * base.identifier.r)
    exact = ControllerConfig.velocity_level(Compensator.EXACT, control_period=5e-3)
    assert np.allclose(exact.identifier.w2_0, 60.0 * np.eye(2))  # (A)/(B) are not scaled
    with pytest.raises(ConfigurationError) as info:
        ControllerConfig.velocity_level(Compensator.SLIDING, control_period=0.0)
    assert info.value.field == "control_period"
