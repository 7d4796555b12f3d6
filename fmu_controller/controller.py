"""The neurocontroller: identifier + feedback linearization (39)–(40) + compensator, sampled.

One call of :func:`controller_step` is one communication step of the controller FMU:

1. :func:`compute_control` computes u from the measurement at time t — the control law (39)
   with U1 of (40) and the U2 of the configured compensator (43), (47), (61) or (77)/(78), or
   the PD baseline (87) — and the applied input is held over ``[t, t + dt]`` (zero-order hold);
2. the identifier (2)/(84), (15)–(17) is advanced over ``[t, t + dt]`` with that u
   (:func:`fmu_controller.identifier.advance`).

**Algebraic loop.** (43) and (47) contain ``dx̂/dt`` and ``dx̂/dt`` contains ``γ(u)`` of the same
instant, while u depends on U2. Substituting (39)–(40) shows that the loop is degenerate: U2
cancels from its own equation, so it has no unique solution. It is resolved with the control
applied in the previous sample, ``dx̂/dt = A x̂ + W1 σ + W2 φ γ(u_{k−1})`` (``u_prev`` in
:class:`ControllerState`). Then (39), (40), (43) give
``W2φ γ(u_k) = W2φ γ(u_{k−1}) + ϕ + AΔ* − ẋ``: an incremental (INDI-like) law in which x̂ and W1
cancel and only W2φ — the input gain — matters.

Levels (:class:`~fmu_controller.controller_config.ControlLevel`): at ``POSITION`` the neural
state is x = θ (the paper's Section 4), at ``VELOCITY`` it is x = θ̇ and the inner reference is
the outer-loop ``v* = θ̇* − Λ(θ − θ*)`` with ``ϕ = dv*/dt`` (see :class:`Measurement`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from fmu_controller import identifier as ident
from fmu_controller.activations import phi, sigma
from fmu_controller.compensators import (
    delayed_sample,
    exact_compensation,
    local_optimal_constrained,
    local_optimal_unconstrained,
    sliding_mode_compensation,
)
from fmu_controller.control_law import (
    apply_input_limits,
    feedback_linearization,
    outer_loop_reference,
    pd_control,
)
from fmu_controller.controller_config import (
    VELOCITY_DEFAULTS,
    Compensator,
    ControllerConfig,
    ControlLevel,
    Mode,
)
from fmu_controller.identifier import IdentifierState
from fmu_controller.identifier_config import IdentifierConfig

__all__ = [
    "FLAT_INPUTS",
    "FLAT_OUTPUTS",
    "VELOCITY_DEFAULTS",
    "Compensator",
    "ControlLevel",
    "ControlResult",
    "ControllerConfig",
    "ControllerOutput",
    "ControllerState",
    "Measurement",
    "Mode",
    "compute_control",
    "controller_step",
    "flat_outputs",
    "initial_output",
]


# --------------------------------------------------------------------------------------------
# data
# --------------------------------------------------------------------------------------------


@dataclass
class Measurement:
    """Signals available to the controller at one sample instant (all NumPy ``(n,)``).

    Position level: ``x = θ``, ``dx = θ̇``, ``x_ref = θ*``, ``dx_ref = θ̇*``; q, q_ref unused.
    Velocity level: ``x = θ̇`` (neural state), ``dx = θ̈``, ``q = θ``, ``q_ref = θ*``,
    ``x_ref = θ̇*``, ``dx_ref = θ̈*``. ``dx`` is used by (A) only. ``u_excitation`` is applied in
    identify mode (and ignored in control mode). Unset optional vectors are zeros.
    """

    x: np.ndarray
    dx: np.ndarray | None = None
    x_ref: np.ndarray | None = None
    dx_ref: np.ndarray | None = None
    u_excitation: np.ndarray | None = None
    q: np.ndarray | None = None
    q_ref: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.x = np.asarray(self.x, dtype=float)
        zeros = np.zeros(self.x.shape[0])
        for name in ("dx", "x_ref", "dx_ref", "u_excitation", "q", "q_ref"):
            value = getattr(self, name)
            setattr(self, name, zeros if value is None else np.asarray(value, dtype=float))


def _parse_floats(name: str, value: object, length: int | None) -> list[float]:
    if not isinstance(value, list | tuple) or (length is not None and len(value) != length):
        raise ValueError(f"{name}: expected a list" + (f" of length {length}" if length else ""))
    out = []
    for item in value:
        if isinstance(item, bool) or not isinstance(item, int | float):
            raise ValueError(f"{name}: entries must be real numbers")
        number = float(item)
        if not math.isfinite(number):
            raise ValueError(f"{name}: entries must be finite")
        out.append(number)
    return out


@dataclass
class ControllerState:
    """Everything the controller remembers between samples.

    Attributes
    ----------
    identifier : IdentifierState
        x̂, W1, W2 of the identifier.
    u_prev : numpy.ndarray
        The input applied over the previous sample (resolves the algebraic loop of (43)/(47)).
    time : float
        Internal clock: the sum of the ``dt`` of all steps (s).
    history_t, history_x : list
        Samples ``(t_i, x_i)`` for ``x_{t−τ}`` of (46) (compensator B only; else empty).
    """

    identifier: IdentifierState
    u_prev: np.ndarray
    time: float = 0.0
    history_t: list[float] = field(default_factory=list)
    history_x: list[np.ndarray] = field(default_factory=list)

    @classmethod
    def initial(cls, config: ControllerConfig, x0: np.ndarray) -> ControllerState:
        """x̂ = x0, W1 = W1⁰, W2 = W2⁰, u_prev = 0, empty history."""
        return cls(ident.IdentifierState.initial(config.identifier, x0), np.zeros(config.n))

    def copy(self) -> ControllerState:
        """Deep copy."""
        return ControllerState(
            self.identifier.copy(),
            self.u_prev.copy(),
            self.time,
            list(self.history_t),
            [x.copy() for x in self.history_x],
        )

    def to_dict(self) -> dict[str, object]:
        """JSON-safe dict (lists of Python floats: exact round trip with :meth:`from_dict`)."""
        return {
            "identifier": self.identifier.to_dict(),
            "u_prev": self.u_prev.tolist(),
            "time": float(self.time),
            "history_t": [float(t) for t in self.history_t],
            "history_x": [x.tolist() for x in self.history_x],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, object], n: int) -> ControllerState:
        """Restore a state written by :meth:`to_dict`.

        Raises
        ------
        ValueError
            For missing/extra keys, wrong lengths, non-finite or non-numeric entries.
        """
        keys = {"identifier", "u_prev", "time", "history_t", "history_x"}
        if not isinstance(data, Mapping) or set(data) != keys:
            raise ValueError(f"controller state must be a mapping with keys {sorted(keys)}")
        identifier = ident.IdentifierState.from_dict(data["identifier"], n)  # type: ignore[arg-type]
        u_prev = np.array(_parse_floats("u_prev", data["u_prev"], n))
        (time,) = _parse_floats("time", [data["time"]], 1)
        history_t = _parse_floats("history_t", data["history_t"], None)
        raw_x = data["history_x"]
        if not isinstance(raw_x, list | tuple) or len(raw_x) != len(history_t):
            raise ValueError("history_x: expected a list as long as history_t")
        history_x = [np.array(_parse_floats("history_x", row, n)) for row in raw_x]
        if any(b <= a for a, b in itertools.pairwise(history_t)):
            raise ValueError("history_t: must be strictly increasing")
        return cls(identifier, u_prev, time, history_t, history_x)


@dataclass(slots=True)
class ControlResult:
    """The control part of one sample (:func:`compute_control`).

    Attributes
    ----------
    u : numpy.ndarray
        Applied input (after saturation (3) and the actuator limit): what drives the plant,
        and what the identifier learns from.
    command : numpy.ndarray
        The input asked for before the limits: γ(u) of (39), the PD law (87) or
        ``u_excitation``.
    u1, u2 : numpy.ndarray
        U1 of (40) and U2 of the compensator (zeros for PD and in identify mode).
    delta_star : numpy.ndarray
        Tracking error of the neural state, ``Δ* = x − x*`` (37) (velocity level: x* = v*).
    position_error : numpy.ndarray
        ``θ − θ*`` (both levels).
    w2phi_condition : float
        Condition number of W2φ (inf when singular).
    qp_exitflag : int
        daqp's exit flag for the constrained (77) (1 = optimal), 0 when no QP was solved.
    """

    u: np.ndarray
    command: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    delta_star: np.ndarray
    position_error: np.ndarray
    w2phi_condition: float
    qp_exitflag: int = 0


@dataclass(slots=True)
class ControllerOutput:
    """Outputs of one controller step (the FMU's outputs).

    ``u, u1, u2`` are the values held over ``[t, t + dt]``; ``x_hat, w1, w2`` are after the step
    (time t + dt); ``identification_error`` is ‖x̂(t) − x(t)‖ as the learning law saw it;
    ``tracking_error`` is ‖Δ*‖ and ``position_error`` ‖θ − θ*‖ at time t;
    ``w2_distance`` is ‖W2 − W2⁰‖_F after the step.
    """

    u: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    x_hat: np.ndarray
    identification_error: float
    tracking_error: float
    position_error: float
    dead_zone_active: bool
    w2_distance: float
    w2phi_condition: float
    w1: np.ndarray
    w2: np.ndarray
    delta_star: np.ndarray
    qp_exitflag: int = 0


# --------------------------------------------------------------------------------------------
# control
# --------------------------------------------------------------------------------------------


def _references(
    config: ControllerConfig, m: Measurement
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(x*, ϕ, θ − θ*, θ̇ − θ̇*)`` of the configured level."""
    if config.level is ControlLevel.VELOCITY:
        x_star, phi_ref = outer_loop_reference(
            m.q, m.q_ref, m.x, m.x_ref, m.dx_ref, config.lambda_outer
        )
        return x_star, phi_ref, m.q - m.q_ref, m.x - m.x_ref
    return m.x_ref, m.dx_ref, m.x - m.x_ref, m.dx - m.dx_ref


def _delayed_difference(
    config: ControllerConfig, state: ControllerState
) -> tuple[np.ndarray, float] | None:
    """``(x_{t−τ}, τ_used)`` for (46) from the history, or None before the first sample."""
    if not state.history_t:
        return None
    tau = config.difference_interval
    if tau == 0.0:  # one sample back: delayed_sample at the last sample time is that sample
        x_past, t_used = state.history_x[-1], state.history_t[-1]
    else:
        x_past, t_used = delayed_sample(state.history_t, state.history_x, state.time - tau)
    tau_used = state.time - t_used
    if not tau_used > 0.0:
        return None
    return x_past, tau_used


def _estimated_derivative(
    config: ControllerConfig, state: ControllerState, x: np.ndarray
) -> np.ndarray | None:
    """``(x_t − x_{t−τ})/τ`` of (46) from the history, or None before the first sample."""
    past = _delayed_difference(config, state)
    if past is None:
        return None
    x_past, tau_used = past
    return (x - x_past) / tau_used


def _compensation(
    config: ControllerConfig,
    state: ControllerState,
    m: Measurement,
    delta_star: np.ndarray,
    u1: np.ndarray,
    w2phi_inverse: np.ndarray,
) -> tuple[np.ndarray, int]:
    """U2 of the configured compensator and the QP exit flag (0 = no QP)."""
    comp = config.compensator
    if comp is Compensator.SLIDING:
        return sliding_mode_compensation(
            delta_star, config.sliding_gain_matrix, config.boundary_layer
        ), 0
    if comp is Compensator.LOCAL_OPTIMAL:
        if config.n_constraints == 0:
            return local_optimal_unconstrained(delta_star, config.local_optimal_gain), 0
        qp = local_optimal_constrained(
            delta_star,
            config.local_optimal_weight,
            config.r4,
            u1,
            config.a0,
            config.b0,
            w2phi_inverse if config.qp_on_input else None,
        )
        return qp.u2, qp.exitflag
    if comp is Compensator.EXACT or comp is Compensator.APPROXIMATE:
        idc = config.identifier
        x_hat = state.identifier.x_hat
        dx_hat = ident.neural_model_rhs(idc, state.identifier, m.x, state.u_prev)
        if comp is Compensator.EXACT:
            dx = m.dx
        else:
            estimate = _estimated_derivative(config, state, m.x)
            dx = dx_hat if estimate is None else estimate
        return exact_compensation(idc.a_matrix, m.x, x_hat, dx, dx_hat), 0
    return np.zeros(config.n), 0


def compute_control(
    config: ControllerConfig,
    state: ControllerState,
    measurement: Measurement,
) -> ControlResult:
    """The input for the sample at time t (pure: ``state`` is not modified).

    Control mode: ``γ(u) = U1 + [W2φ]⁻¹U2`` (39) with U1 of (40) and U2 of the compensator, or
    the PD law (87); then saturation (3) and the actuator limit
    (:func:`~fmu_controller.control_law.apply_input_limits`). Identify mode: ``u_excitation``
    (through the same limits). σ and φ are evaluated where the identifier evaluates them
    (measured x in series-parallel form, x̂ otherwise).

    Parameters
    ----------
    config : ControllerConfig
    state : ControllerState
        State at time t.
    measurement : Measurement
        Signals at time t.

    Returns
    -------
    ControlResult
    """
    m = measurement
    idc = config.identifier
    ist = state.identifier
    x_star, phi_ref, position_error, velocity_error = _references(config, m)
    delta_star = m.x - x_star
    z = m.x if idc.series_parallel else ist.x_hat
    lin = feedback_linearization(
        idc.a_matrix,
        ist.w1,
        ist.w2,
        sigma(z, idc.activation),
        phi(z, idc.activation),
        x_star,
        phi_ref,
        config.inverse_threshold,
        config.inverse_method,
    )
    zeros = np.zeros(config.n)
    exitflag = 0
    if config.mode is Mode.IDENTIFY:
        u1 = u2 = zeros
        command = m.u_excitation
    elif config.compensator is Compensator.PD:
        u1 = u2 = zeros
        command = pd_control(position_error, velocity_error, config.kp, config.kd)
    else:
        u1 = lin.u1
        u2, exitflag = _compensation(config, state, m, delta_star, u1, lin.w2phi_inverse)
        command = u1 + lin.w2phi_inverse @ u2
    u = apply_input_limits(command, idc.input_bound, config.torque_limit)
    return ControlResult(
        u=u,
        command=command,
        u1=u1,
        u2=u2,
        delta_star=delta_star,
        position_error=position_error,
        w2phi_condition=lin.condition,
        qp_exitflag=exitflag,
    )


def _next_history(
    config: ControllerConfig,
    state: ControllerState,
    x: np.ndarray,
    dt: float,
) -> tuple[list[float], list[np.ndarray]]:
    """History after appending ``(t, x)`` (a copy), pruned to what the next sample needs for
    (46)."""
    if config.compensator is not Compensator.APPROXIMATE:
        return [], []
    x = np.array(x, dtype=float)
    if config.difference_interval == 0.0:  # (46) over one sample: only (t, x) is needed
        return [state.time], [x]
    times = [*state.history_t, state.time]
    samples = [*state.history_x, x]
    next_query = state.time + dt - config.difference_interval
    keep = len(times) - 1
    if config.difference_interval > 0.0:
        while keep > 0 and times[keep] > next_query:
            keep -= 1
    return times[keep:], samples[keep:]


@lru_cache(maxsize=32)
def _w2_0_list(config: IdentifierConfig) -> list[float]:
    return config.w2_0.ravel().tolist()


def _norm(v: np.ndarray) -> float:
    return math.hypot(*v.ravel().tolist())


def _output(
    config: ControllerConfig,
    control: ControlResult,
    ident_state: IdentifierState,
    info: ident.StepInfo,
) -> ControllerOutput:
    return ControllerOutput(
        u=control.u,
        u1=control.u1,
        u2=control.u2,
        x_hat=ident_state.x_hat,
        identification_error=info.identification_error,
        tracking_error=_norm(control.delta_star),
        position_error=_norm(control.position_error),
        dead_zone_active=info.dead_zone_active,
        w2_distance=math.hypot(
            *[
                a - b
                for a, b in zip(
                    ident_state.w2.ravel().tolist(), _w2_0_list(config.identifier), strict=True
                )
            ]
        ),
        w2phi_condition=control.w2phi_condition,
        w1=ident_state.w1,
        w2=ident_state.w2,
        delta_star=control.delta_star,
        qp_exitflag=control.qp_exitflag,
    )


def controller_step(
    config: ControllerConfig,
    state: ControllerState,
    measurement: Measurement,
    dt: float,
) -> tuple[ControllerState, ControllerOutput]:
    """One sample: u from the measurement at t (held over ``[t, t + dt]``), then the identifier.

    Parameters
    ----------
    config : ControllerConfig
    state : ControllerState
        State at t (not modified).
    measurement : Measurement
        Signals at t.
    dt : float
        Sample length (> 0).
    Returns
    -------
    (ControllerState, ControllerOutput)
        The state at t + dt and the outputs of the step.

    Raises
    ------
    ValueError
        For non-finite measurements or a bad ``dt`` (from the identifier).
    """
    control = compute_control(config, state, measurement)
    new_ident, info = ident.advance(
        config.identifier,
        state.identifier,
        measurement.x,
        control.u,
        dt,
        dx=measurement.dx if config.identifier_uses_dx else None,
    )
    history_t, history_x = _next_history(config, state, measurement.x, dt)
    new_state = ControllerState(new_ident, control.u, state.time + dt, history_t, history_x)
    return new_state, _output(config, control, new_ident, info)


#: Field order of the flat inputs (the :class:`Measurement` fields; the FMUs' input order).
FLAT_INPUTS = ("x", "dx", "x_ref", "dx_ref", "u_excitation", "q", "q_ref")
#: Order of :func:`flat_outputs` (vectors of n, matrices row-major, ``dead_zone_active`` a bool).
FLAT_OUTPUTS = (
    "u",
    "x_hat",
    "u1",
    "u2",
    "identification_error",
    "tracking_error",
    "dead_zone_active",
    "w2_distance",
    "w2phi_condition",
    "w1",
    "w2",
)


def flat_outputs(output: ControllerOutput) -> list:
    """The values of ``output`` as one flat list in :data:`FLAT_OUTPUTS` order."""
    return [
        *output.u.tolist(),
        *output.x_hat.tolist(),
        *output.u1.tolist(),
        *output.u2.tolist(),
        float(output.identification_error),
        float(output.tracking_error),
        bool(output.dead_zone_active),
        float(output.w2_distance),
        float(output.w2phi_condition),
        *output.w1.ravel().tolist(),
        *output.w2.ravel().tolist(),
    ]


def initial_output(
    config: ControllerConfig, state: ControllerState, measurement: Measurement
) -> ControllerOutput:
    """Outputs valid before the first step (after FMU initialization): u from
    :func:`compute_control`, the identifier's current x̂ and weights."""
    control = compute_control(config, state, measurement)
    delta = state.identifier.x_hat - measurement.x
    info = ident.StepInfo(
        ident.dead_zone_active(config.identifier, delta), float(np.linalg.norm(delta))
    )
    return _output(config, control, state.identifier, info)
