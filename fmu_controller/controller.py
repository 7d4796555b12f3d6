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
    robust_inverse_2x2,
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
    "PackedState",
    "compute_control",
    "controller_step",
    "controller_step_flat",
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
class PackedState:
    """A :class:`ControllerState` for n = 2 held as plain floats (no NumPy arrays).

    :func:`controller_step_flat` returns it on its fused n = 2 path (the FMU keeps its state
    this way between steps); every function taking a ``ControllerState`` accepts it, and
    :meth:`unpack` gives the equivalent ``ControllerState`` (same numbers exactly).

    Attributes
    ----------
    floats : tuple of float
        x̂ (2), W1 (4, row-major), W2 (4, row-major), u_prev (2).
    time, history_t, history_x
        As in :class:`ControllerState`.
    """

    floats: tuple
    time: float
    history_t: list[float]
    history_x: list[np.ndarray]

    def unpack(self) -> ControllerState:
        """The equivalent :class:`ControllerState` (independent arrays)."""
        f = self.floats
        return ControllerState(
            IdentifierState(
                np.array(f[0:2]), np.array(f[2:6]).reshape(2, 2), np.array(f[6:10]).reshape(2, 2)
            ),
            np.array(f[10:12]),
            self.time,
            list(self.history_t),
            [x.copy() for x in self.history_x],
        )

    def copy(self) -> PackedState:
        """Deep copy."""
        return PackedState(
            self.floats, self.time, list(self.history_t), [x.copy() for x in self.history_x]
        )

    def to_dict(self) -> dict[str, object]:
        """:meth:`ControllerState.to_dict` of :meth:`unpack` (restored as a ControllerState)."""
        return self.unpack().to_dict()


def _unpacked(state: ControllerState | PackedState) -> ControllerState:
    return state.unpack() if type(state) is PackedState else state  # type: ignore[return-value]


@dataclass(slots=True)
class ControlResult:
    """The control part of one sample (:func:`compute_control`).

    Attributes
    ----------
    u : numpy.ndarray
        Applied input (after saturation (3) and the actuator limit).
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
    *,
    fast_path: bool = True,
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
    fast_path : bool
        For n = 2, use the plain-float kernel :func:`_two_channel` (the same mathematics; a test
        holds it equal to this NumPy path to rounding).

    Returns
    -------
    ControlResult
    """
    if fast_path and config.two_channel is not None:
        r = _two_channel(config, state, _flat_measurement(measurement), 0.0, False)
        return ControlResult(
            u=np.array(r[0:2]),
            u1=np.array(r[2:4]),
            u2=np.array(r[4:6]),
            delta_star=np.array(r[6:8]),
            position_error=np.array(r[8:10]),
            w2phi_condition=r[10],
            qp_exitflag=r[11],
        )
    state = _unpacked(state)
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
        u1=u1,
        u2=u2,
        delta_star=delta_star,
        position_error=position_error,
        w2phi_condition=lin.condition,
        qp_exitflag=exitflag,
    )


# --------------------------------------------------------------------------------------------
# n = 2 fast path (plain floats; NumPy costs about 1 µs per operation on 2-vectors)
# --------------------------------------------------------------------------------------------


def _logistic(z: float) -> float:
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    e = math.exp(z)
    return e / (1.0 + e)


def _flat_measurement(m: Measurement) -> list[float]:
    """The measurement as 14 floats in :data:`FLAT_INPUTS` order (n = 2)."""
    return [
        *m.x.tolist(),
        *m.dx.tolist(),
        *m.x_ref.tolist(),
        *m.dx_ref.tolist(),
        *m.u_excitation.tolist(),
        *m.q.tolist(),
        *m.q_ref.tolist(),
    ]


# Enum members as module constants: an attribute look-up on an Enum class costs ~70 ns.
_PD, _EXACT, _APPROXIMATE = Compensator.PD, Compensator.EXACT, Compensator.APPROXIMATE
_SLIDING, _LOCAL_OPTIMAL = Compensator.SLIDING, Compensator.LOCAL_OPTIMAL


_FLAT = "flat"  # ``advance`` value of _two_channel: step, and return flat_outputs


def _two_channel(
    config: ControllerConfig,
    state: ControllerState,
    v: list[float],
    dt: float,
    advance: bool | str,
) -> tuple:
    """One sample for n = 2 on plain floats: :func:`compute_control`, then (``advance``) the
    identifier step of :func:`controller_step` — the same equations in the same order.

    The identifier part is the identifier's own float kernel
    (:func:`fmu_controller.identifier._advance_floats`), given the σ(x), φ(x) evaluated here
    for (39)–(40) (series-parallel form only: the caller checks it).

    Parameters
    ----------
    v : list of float
        The measurement in :data:`FLAT_INPUTS` order.

    Returns
    -------
    tuple
        ``advance`` False: ``(u (2), U1 (2), U2 (2), Δ* (2), θ − θ* (2), cond(W2φ), QP flag)``.
        ``advance`` True: ``(new ControllerState, values, scalars)``: ``values`` one array
        ``(x̂ (2), W1 (4), W2 (4), u (2), U1 (2), U2 (2), Δ* (2))`` whose first twelve entries
        the new state's arrays are views of, ``scalars`` the floats
        ``(identification error, tracking error, position error, dead zone, w2 distance,
        cond(W2φ), QP flag)`` of :class:`ControllerOutput`.
        ``advance`` ``_FLAT``: ``(new ControllerState, flat_outputs list)``.
    """
    (
        (a11, a12, a21, a22),
        (act_a1, act_a2, act_b1, act_b2, act_c1, act_c2),
        kp, kd, lam, gs, gk, bound, input_bound, identifier_constants,
        velocity, series_parallel, identify, comp, threshold, method, eps, constrained, uses_dx,
    ) = config.two_channel  # fmt: skip
    x1, x2, d1, d2, r1, r2, dr1, dr2 = v[0:8]
    if velocity:
        e1 = v[10] - v[12]  # θ − θ*
        e2 = v[11] - v[13]
        de1 = x1 - r1
        de2 = x2 - r2
        xs1 = r1 - (lam[0] * e1 + lam[1] * e2)  # v* = θ̇* − Λ(θ − θ*)
        xs2 = r2 - (lam[2] * e1 + lam[3] * e2)
        ph1 = dr1 - (lam[0] * de1 + lam[1] * de2)  # ϕ = θ̈* − Λ(θ̇ − θ̇*)
        ph2 = dr2 - (lam[2] * de1 + lam[3] * de2)
    else:
        e1 = x1 - r1
        e2 = x2 - r2
        de1 = d1 - dr1
        de2 = d2 - dr2
        xs1, xs2, ph1, ph2 = r1, r2, dr1, dr2
    ds1 = x1 - xs1  # Δ* (37)
    ds2 = x2 - xs2
    packed = state.floats if type(state) is PackedState else None
    if packed is None:
        ist = state.identifier
        xh1, xh2 = ist.x_hat.tolist()
        (w11, w12), (w21, w22) = ist.w1.tolist()
        (v11, v12), (v21, v22) = ist.w2.tolist()
    else:
        xh1, xh2, w11, w12, w21, w22, v11, v12, v21, v22 = packed[0:10]
    if series_parallel:
        lg1 = act_a1 * _logistic(act_b1 * x1)
        lg2 = act_a2 * _logistic(act_b2 * x2)
    else:
        lg1 = act_a1 * _logistic(act_b1 * xh1)
        lg2 = act_a2 * _logistic(act_b2 * xh2)
    s1 = lg1 - act_c1  # σ (4)
    s2 = lg2 - act_c2
    f1 = lg1 + act_c1  # φ (5)
    f2 = lg2 + act_c2
    i11, i12, i21, i22, cond = robust_inverse_2x2(
        v11 * f1, v12 * f2, v21 * f1, v22 * f2, threshold, method
    )
    exitflag = 0
    u1a = u1b = u2a = u2b = 0.0
    if identify:
        c1 = v[8]
        c2 = v[9]
    elif comp is _PD:
        c1 = -(kp[0] * e1 + kp[1] * e2) - (kd[0] * de1 + kd[1] * de2)  # (87)
        c2 = -(kp[2] * e1 + kp[3] * e2) - (kd[2] * de1 + kd[3] * de2)
    else:
        b1 = ph1 - (a11 * xs1 + a12 * xs2) - (w11 * s1 + w12 * s2)  # (40)
        b2 = ph2 - (a21 * xs1 + a22 * xs2) - (w21 * s1 + w22 * s2)
        u1a = i11 * b1 + i12 * b2
        u1b = i21 * b1 + i22 * b2
        if comp is _LOCAL_OPTIMAL:
            if not constrained:  # (78) with K
                u2a = -(gk[0] * ds1 + gk[1] * ds2)
                u2b = -(gk[2] * ds1 + gk[3] * ds2)
            else:  # (77)
                with np.errstate(all="ignore"):  # a non-finite QP falls back, see (77)
                    qp = local_optimal_constrained(
                        np.array([ds1, ds2]),
                        config.local_optimal_weight,
                        config.r4,
                        np.array([u1a, u1b]),
                        config.a0,
                        config.b0,
                        np.array([[i11, i12], [i21, i22]]) if config.qp_on_input else None,
                    )
                u2a, u2b = qp.u2.tolist()
                exitflag = qp.exitflag
        elif comp is _SLIDING:  # (61), Remark 7
            if eps > 0.0:
                t1 = ds1 / eps  # sat(Δ*/ε), = min(max(t, −1), 1)
                t2 = ds2 / eps
                t1 = -1.0 if t1 < -1.0 else 1.0 if t1 > 1.0 else t1
                t2 = -1.0 if t2 < -1.0 else 1.0 if t2 > 1.0 else t2
            else:
                t1 = (ds1 > 0.0) - (ds1 < 0.0)
                t2 = (ds2 > 0.0) - (ds2 < 0.0)
            u2a = -(gs[0] * t1 + gs[1] * t2)
            u2b = -(gs[2] * t1 + gs[3] * t2)
        elif comp is _EXACT or comp is _APPROXIMATE:  # (43), (47)
            p1, p2 = state.u_prev.tolist() if packed is None else packed[10:12]
            b = input_bound  # γ(u_prev) (3), = min(max(p, −b), b) (see the identifier kernel)
            p1 = -b if p1 < -b else b if p1 > b else p1
            p2 = -b if p2 < -b else b if p2 > b else p2
            g1 = f1 * p1
            g2 = f2 * p2
            dh1 = a11 * xh1 + a12 * xh2 + w11 * s1 + w12 * s2 + v11 * g1 + v12 * g2
            dh2 = a21 * xh1 + a22 * xh2 + w21 * s1 + w22 * s2 + v21 * g1 + v22 * g2
            if comp is _EXACT:
                dx1, dx2 = d1, d2
            else:
                past = _delayed_difference(config, state)
                if past is None:
                    dx1, dx2 = dh1, dh2
                else:
                    (px1, px2), tau_used = past[0].tolist(), past[1]
                    dx1 = (x1 - px1) / tau_used  # (46)
                    dx2 = (x2 - px2) / tau_used
            o1 = x1 - xh1
            o2 = x2 - xh2
            u2a = a11 * o1 + a12 * o2 - (dx1 - dh1)
            u2b = a21 * o1 + a22 * o2 - (dx2 - dh2)
        c1 = u1a + (i11 * u2a + i12 * u2b)  # (39)
        c2 = u1b + (i21 * u2a + i22 * u2b)
    if bound < math.inf:
        c1 = -bound if c1 < -bound else bound if c1 > bound else c1  # = min(max(c, −b), b)
        c2 = -bound if c2 < -bound else bound if c2 > bound else c2
    if not advance:
        return c1, c2, u1a, u1b, u2a, u2b, ds1, ds2, e1, e2, cond, exitflag
    # the identifier over [t, t + dt] with u held (series-parallel: σ(x), φ(x) as above)
    xh1, xh2, w11, w12, w21, w22, v11, v12, v21, v22, dead_zone, error = ident._advance_floats(
        identifier_constants,
        xh1, xh2, w11, w12, w21, w22, v11, v12, v21, v22,
        x1, x2, c1, c2, d1 if uses_dx else 0.0, d2 if uses_dx else 0.0,
        s1, s2, f1, f2,
        dt,
    )  # fmt: skip
    c11, c12, c21, c22 = identifier_constants[18:22]  # W2⁰
    if advance is _FLAT:  # state as PackedState, outputs in flat_outputs order
        if comp is _APPROXIMATE:
            sample = np.array((x1, x2))
            history_t, history_x = _next_history(config, state, sample, dt, owned=True)
        else:
            history_t, history_x = [], []
        floats = (xh1, xh2, w11, w12, w21, w22, v11, v12, v21, v22, c1, c2)
        return PackedState(floats, state.time + dt, history_t, history_x), [
            c1, c2, xh1, xh2, u1a, u1b, u2a, u2b,
            error,
            math.hypot(ds1, ds2),
            dead_zone,
            math.hypot(v11 - c11, v12 - c12, v21 - c21, v22 - c22),
            cond,
            w11, w12, w21, w22, v11, v12, v21, v22,
        ]  # fmt: skip
    floats = (
        xh1, xh2, w11, w12, w21, w22, v11, v12, v21, v22, c1, c2, u1a, u1b, u2a, u2b, ds1, ds2
    )  # fmt: skip
    if comp is _APPROXIMATE:
        floats += (x1, x2)
    values = np.fromiter(floats, float, len(floats))  # (np.array of a tuple costs ≈ 15 % more)
    if comp is _APPROXIMATE:  # the new sample of (46) is a view of the same buffer
        if config.difference_interval == 0.0:  # _next_history's one-sample case, inlined
            history_t, history_x = [state.time], [values[18:20]]
        else:
            history_t, history_x = _next_history(config, state, values[18:20], dt, owned=True)
    else:
        history_t, history_x = [], []
    w1 = values[2:6]
    w2 = values[6:10]
    w1.shape = w2.shape = (2, 2)
    new_state = ControllerState(
        IdentifierState(values[0:2], w1, w2), values[10:12], state.time + dt, history_t, history_x
    )
    return (
        new_state,
        values,
        (
            error,  # ‖x̂(t) − x(t)‖
            math.hypot(ds1, ds2),
            math.hypot(e1, e2),
            dead_zone,  # (17) at t
            math.hypot(v11 - c11, v12 - c12, v21 - c21, v22 - c22),
            cond,
            exitflag,
        ),
    )


def _next_history(
    config: ControllerConfig,
    state: ControllerState,
    x: np.ndarray,
    dt: float,
    *,
    owned: bool = False,
) -> tuple[list[float], list[np.ndarray]]:
    """History after appending ``(t, x)``, pruned to what the next sample needs for (46).

    ``x`` is copied unless ``owned`` (an array nobody else holds).
    """
    if config.compensator is not _APPROXIMATE:
        return [], []
    if not owned:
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
    *,
    fast_path: bool = True,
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
    fast_path : bool
        Plain-float kernels for n = 2 (control and identifier), equal to the NumPy path.

    Returns
    -------
    (ControllerState, ControllerOutput)
        The state at t + dt and the outputs of the step.

    Raises
    ------
    ValueError
        For non-finite measurements or a bad ``dt`` (from the identifier).
    """
    if fast_path and config.two_channel is not None and config.identifier.series_parallel:
        new_state, values, r = _two_channel(config, state, _flat_measurement(measurement), dt, True)
        return (
            new_state,
            ControllerOutput(  # positional (cheaper), in field order:
                new_state.u_prev,  # u
                values[12:14],  # u1
                values[14:16],  # u2
                new_state.identifier.x_hat,
                r[0],  # identification_error
                r[1],  # tracking_error
                r[2],  # position_error
                r[3],  # dead_zone_active
                r[4],  # w2_distance
                r[5],  # w2phi_condition
                new_state.identifier.w1,
                new_state.identifier.w2,
                values[16:18],  # delta_star
                r[6],  # qp_exitflag
            ),
        )
    state = _unpacked(state)
    control = compute_control(config, state, measurement, fast_path=fast_path)
    new_ident, info = ident.advance(
        config.identifier,
        state.identifier,
        measurement.x,
        control.u,
        dt,
        dx=measurement.dx if config.identifier_uses_dx else None,
        fast_path=fast_path,
    )
    history_t, history_x = _next_history(config, state, measurement.x, dt)
    new_state = ControllerState(new_ident, control.u, state.time + dt, history_t, history_x)
    return new_state, _output(config, control, new_ident, info)


#: Field order of :func:`controller_step_flat`'s inputs (the :class:`Measurement` fields).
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


def controller_step_flat(
    config: ControllerConfig, state: ControllerState, inputs: list[float], dt: float
) -> tuple[ControllerState, list]:
    """:func:`controller_step` on flat lists (the FMU's values), without intermediate objects.

    Parameters
    ----------
    config : ControllerConfig
    state : ControllerState
        State at t (not modified).
    inputs : list of float
        The :class:`Measurement` fields in :data:`FLAT_INPUTS` order, n values each.
    dt : float
        Sample length (> 0).

    Returns
    -------
    (ControllerState or PackedState, list)
        The state at t + dt and :func:`flat_outputs` of the step's :class:`ControllerOutput`.
        For n = 2 in series-parallel form both come straight from the float kernel (the same
        numbers) and the state is a :class:`PackedState` (no arrays are built per step).

    Raises
    ------
    ValueError, NumericalDivergenceError
        As :func:`controller_step`.
    """
    if config.two_channel is not None and config.identifier.series_parallel:
        return _two_channel(config, state, inputs, dt, _FLAT)
    with np.errstate(all="ignore"):  # overflow shows up as a non-finite output
        measurement = Measurement(*np.array(inputs, dtype=float).reshape(len(FLAT_INPUTS), -1))
        new_state, output = controller_step(config, state, measurement, dt)
    return new_state, flat_outputs(output)


def initial_output(
    config: ControllerConfig, state: ControllerState, measurement: Measurement
) -> ControllerOutput:
    """Outputs valid before the first step (after FMU initialization): u from
    :func:`compute_control`, the identifier's current x̂ and weights."""
    state = _unpacked(state)
    control = compute_control(config, state, measurement)
    delta = state.identifier.x_hat - measurement.x
    info = ident.StepInfo(
        ident.dead_zone_active(config.identifier, delta), float(np.linalg.norm(delta))
    )
    return _output(config, control, state.identifier, info)
