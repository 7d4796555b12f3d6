"""The controller at any n: presets sized for n, per-joint limits, learning from the applied u.

The closed loops here use the exactly matching plant of Remark 6 (the network itself,
``ẋ = A x + W1 σ(x) + W2 φ(x) u`` with the identifier's own weights) at n = 6, driven by the
torque that the controller applies after its per-joint limits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_controller import identifier as ident
from fmu_controller.activations import phi, sigma
from fmu_controller.controller import (
    Compensator,
    ControllerConfig,
    ControllerState,
    ControlLevel,
    Measurement,
    compute_control,
    controller_step,
    flat_outputs,
)
from fmu_controller.errors import ConfigurationError
from fmu_controller.identifier_config import IdentifierConfig

UR5_LIMITS = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
DT = 1e-3


@pytest.mark.parametrize("n", [1, 3, 6, 7, 12])
@pytest.mark.parametrize("compensator", list(Compensator))
def test_the_velocity_preset_is_valid_and_per_joint_for_any_n(n, compensator):
    config = ControllerConfig.velocity_level(compensator, n=n)
    reference = ControllerConfig.velocity_level(compensator)  # n = 2, tuned on the paper's arm
    assert config.n == n
    assert config.level is ControlLevel.VELOCITY
    ident_n, ident_2 = config.identifier, reference.identifier
    # every default is the two-link arm's, joint by joint
    assert np.array_equal(ident_n.w2_0, ident_2.w2_0[0, 0] * np.eye(n))
    assert np.array_equal(ident_n.w1_0, np.zeros((n, n)))
    assert ident_n.r == ident_2.r
    assert np.array_equal(np.diag(ident_n.a_matrix), np.resize(np.diag(ident_2.a_matrix), n))
    assert np.array_equal(config.torque_limit, np.full(n, reference.torque_limit[0]))
    assert np.array_equal(config.lambda_outer, reference.lambda_outer[0, 0] * np.eye(n))


def test_a_ur5_user_writes_the_configuration_in_one_line():
    config = ControllerConfig.velocity_level("exact", n=6, torque_limit=UR5_LIMITS)
    assert config.compensator is Compensator.EXACT
    assert config.torque_limit.tolist() == UR5_LIMITS
    assert config.identifier.w2_0.shape == (6, 6)
    assert not config.torque_limit.flags.writeable  # the configuration is immutable


def test_a_scalar_limit_is_the_same_limit_for_every_joint_bit_for_bit():
    scalar = ControllerConfig.velocity_level("sliding", torque_limit=3.0)
    vector = ControllerConfig.velocity_level("sliding", torque_limit=[3.0, 3.0])
    assert scalar.torque_limit.tolist() == [3.0, 3.0]
    measurement = Measurement(
        x=np.array([0.4, -2.0]), dx=np.zeros(2), q=np.array([0.3, 1.0]), q_ref=np.zeros(2)
    )
    outputs = []
    for config in (scalar, vector):
        state = ControllerState.initial(config, measurement.x)
        state, out = controller_step(config, state, measurement, DT)
        outputs.append(flat_outputs(out))
    assert outputs[0] == outputs[1]
    assert max(abs(u) for u in outputs[0][:2]) == 3.0  # the limit was active


@pytest.mark.parametrize(
    ("field", "value", "reason"),
    [
        ("torque_limit", [150.0, 28.0], "6 entries"),
        ("torque_limit", [*UR5_LIMITS[:4], -1.0, 28.0], "(0 or inf = none), got -1 at entry 5"),
        ("torque_limit", math.nan, "got nan at entry 1"),
        ("torque_limit", True, "bool"),
    ],
)
def test_a_bad_limit_names_the_field_and_the_entry(field, value, reason):
    with pytest.raises(ConfigurationError) as info:
        ControllerConfig.velocity_level("exact", n=6, **{field: value})
    assert info.value.field == field
    assert reason in str(info.value)


def test_a_bad_input_bound_names_the_identifier_field():
    with pytest.raises(ConfigurationError) as info:
        IdentifierConfig.paper(3, w1_0=np.zeros((3, 3)), w2_0=np.eye(3), r=0.5, input_bound=[1, 2])
    assert info.value.field == "input_bound"
    assert "3 entries" in str(info.value)


@pytest.mark.parametrize("n", [1, 3, 6])
def test_the_papers_printed_weights_are_refused_for_n_other_than_2_saying_what_to_set(n):
    with pytest.raises(ConfigurationError) as info:
        ControllerConfig.paper("sliding", n=n)
    message = str(info.value)
    assert info.value.field == "w1_0"
    assert "\n" not in message
    assert f"for n = {n} give w1_0, w2_0 and r" in message
    given = IdentifierConfig.paper(n, w1_0=np.zeros((n, n)), w2_0=3.0 * np.eye(n), r=1.0)
    assert ControllerConfig.paper("sliding", identifier=given).n == n


# ------------------------------------------------------ the exactly matching plant at n = 6

N = 6
RNG = np.random.default_rng(6)
W1 = 0.3 * RNG.standard_normal((N, N))
W2 = 2.0 * np.eye(N) + 0.2 * RNG.standard_normal((N, N))
A = -np.diag(np.linspace(1.0, 3.0, N))
LIMITS = np.array([1.5, 1.5, 1.5, 0.5, 0.5, 0.5])


def matching_identifier(learning: bool = True) -> IdentifierConfig:
    """The plant's own weights, parallel form (2): with x̂(0) = x(0) and the input that really
    drives the plant, x̂ integrates the plant's own equation with the plant's own RK4 step."""
    return IdentifierConfig.paper(
        N, a_matrix=A, w1_0=W1, w2_0=W2, r=0.5, eta=0.01, series_parallel=False, learning=learning
    )


def plant_rhs(config: IdentifierConfig, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    p = config.activation
    return A @ x + W1 @ sigma(x, p) + W2 @ (phi(x, p) * u)


def rk4(config: IdentifierConfig, x: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
    k1 = plant_rhs(config, x, u)
    k2 = plant_rhs(config, x + 0.5 * h * k1, u)
    k3 = plant_rhs(config, x + 0.5 * h * k2, u)
    k4 = plant_rhs(config, x + h * k3, u)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def saturating_run(steps: int = 1500) -> dict[str, np.ndarray]:
    """(43) tracks x* = 2 sin(3t + i) on joint i: it asks for more than the limits allow.

    Beside the controller's own identifier (fed the applied u, as the code does) a shadow
    identifier with the same start is fed the commanded γ(u) instead.
    """
    idc = matching_identifier()
    config = ControllerConfig(identifier=idc, compensator="exact", torque_limit=LIMITS)
    x = np.linspace(-1.0, 1.0, N)
    state = ControllerState.initial(config, x)
    shadow = state.identifier
    u_prev = np.zeros(N)
    rows: dict[str, list] = {"u": [], "command": [], "applied_error": [], "commanded_error": []}
    for k in range(steps):
        phase = 3.0 * k * DT + np.arange(N)
        measurement = Measurement(
            x=x.copy(),
            dx=plant_rhs(idc, x, u_prev),
            x_ref=2.0 * np.sin(phase),
            dx_ref=6.0 * np.cos(phase),
        )
        control = compute_control(config, state, measurement)
        state, out = controller_step(config, state, measurement, DT)
        shadow, _ = ident.advance(idc, shadow, measurement.x, control.command, DT)
        x = rk4(idc, x, out.u, DT)  # the plant is driven by the applied torque
        u_prev = out.u
        rows["u"].append(out.u)
        rows["command"].append(control.command)
        rows["applied_error"].append(np.linalg.norm(state.identifier.x_hat - x))
        rows["commanded_error"].append(np.linalg.norm(shadow.x_hat - x))
    return {key: np.array(value) for key, value in rows.items()}


@pytest.fixture(scope="module")
def run() -> dict[str, np.ndarray]:
    return saturating_run()


def test_no_joint_is_ever_commanded_above_its_own_limit(run):
    u, command = run["u"], run["command"]
    assert np.all(np.abs(u) <= LIMITS)
    assert np.array_equal(u, np.clip(command, -LIMITS, LIMITS))
    at_limit = np.abs(u) == LIMITS
    assert np.all(at_limit.any(axis=0)), "every joint's limit was active at least once"
    assert np.any(at_limit[:, 3:] & (np.abs(u[:, :3]) < LIMITS[:3])), "per joint, not one bound"


def test_the_identifier_learns_from_the_applied_torque_and_that_is_the_consistent_choice(run):
    """Remark 6: with no modelling error Δ stays 0 — but only for the input the plant really
    received. During saturation the applied torque keeps the prediction error at rounding
    level, while the commanded one drives it far off."""
    saturated = np.any(run["u"] != run["command"], axis=1)
    assert saturated.mean() > 0.5  # a run where the limit is active most of the time
    applied = run["applied_error"][saturated]
    commanded = run["commanded_error"][saturated]
    assert np.max(applied) < 1e-12
    assert np.mean(commanded) > 1e-2
