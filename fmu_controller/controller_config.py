"""Configuration of the neurocontroller: compensator, control level, gains, constraints.

:class:`ControllerConfig` validates every parameter once (raising
:class:`~fmu_controller.errors.ConfigurationError` naming the field) and precomputes the design
matrices the compensators need: P3 of the Lyapunov equation (59) for the sliding mode (61),
P4 of the Riccati equation (70) with Λ4 of (76) and the gain ``K = R4⁻¹P4`` for the local
optimal law (77)–(78).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from fmu_controller.activations import bound_vector
from fmu_controller.compensators import local_optimal_design, sliding_lyapunov_matrix
from fmu_controller.control_law import InverseMethod
from fmu_controller.errors import ConfigurationError
from fmu_controller.identifier_config import IdentifierConfig

__all__ = [
    "Compensator",
    "ControlLevel",
    "ControllerConfig",
    "Mode",
]


class Compensator(IntEnum):
    """The compensator U2 of (39); the values are the FMU's ``compensator`` parameter."""

    PD = 0  #: PD baseline (87) instead of the neurocontrol
    EXACT = 1  #: (A) exact compensation (43), needs the measured ẋ
    APPROXIMATE = 2  #: (B) finite-difference compensation (46)–(47)
    SLIDING = 3  #: (C) sliding mode (61), optional boundary layer (Remark 7)
    LOCAL_OPTIMAL = 4  #: (D) local optimal (77)–(78)
    NONE = 5  #: U2 = 0: feedback linearization (39)–(40) alone


class ControlLevel(IntEnum):
    """Which signal is the neural state x (see :class:`~fmu_controller.controller.Measurement`)."""

    POSITION = 0  #: the paper's Section 4: x = θ
    VELOCITY = 1  #: x = θ̇ with the kinematic outer loop v* = θ̇* − Λ(θ − θ*)


class Mode(IntEnum):
    """``IDENTIFY``: apply ``u_excitation`` and learn; ``CONTROL``: apply the neurocontrol."""

    IDENTIFY = 0
    CONTROL = 1


def _enum(name: str, cls: type[IntEnum], value: object) -> IntEnum:
    if isinstance(value, str):
        try:
            return cls[value.strip().upper()]
        except KeyError:
            pass
    elif isinstance(value, int | np.integer) and not isinstance(value, bool):
        try:
            return cls(int(value))
        except ValueError:
            pass
    choices = ", ".join(f"{m.name.lower()} = {m.value}" for m in cls)
    raise ConfigurationError(name, f"unknown value {value!r} (choose one of: {choices})")


def _matrix(name: str, value: object, rows: int | None, cols: int) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(name, "must be a real matrix") from exc
    if array.ndim == 0 and rows is not None and rows == cols:
        array = array * np.eye(cols)  # a scalar means scalar·I
    if array.ndim == 1 and rows == 0 and array.size == 0:
        array = array.reshape(0, cols)
    if array.ndim != 2 or array.shape[1] != cols or (rows is not None and array.shape[0] != rows):
        shape = f"({rows}, {cols})" if rows is not None else f"(m, {cols})"
        raise ConfigurationError(name, f"must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ConfigurationError(name, "must be finite (no NaN or inf)")
    array.setflags(write=False)
    return array


def _vector(name: str, value: object, size: int) -> np.ndarray:
    try:
        array = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(name, "must be a real vector") from exc
    if array.size != size:
        raise ConfigurationError(name, f"must have {size} entries, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise ConfigurationError(name, "must be finite (no NaN or inf)")
    array.setflags(write=False)
    return array


def _scalar(name: str, value: object, *, positive: bool) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(name, f"must be a real number, got {value!r}") from exc
    if not math.isfinite(number):
        raise ConfigurationError(name, f"must be finite, got {number!r}")
    if positive and not number > 0.0:
        raise ConfigurationError(name, f"must be > 0, got {number!r}")
    if not positive and number < 0.0:
        raise ConfigurationError(name, f"must be >= 0, got {number!r}")
    return number


def _symmetric_part_min_eig(matrix: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(0.5 * (matrix + matrix.T))[0])


def _require_spd(name: str, matrix: np.ndarray) -> None:
    if np.max(np.abs(matrix - matrix.T)) > 1e-12 * max(1.0, float(np.max(np.abs(matrix)))):
        raise ConfigurationError(name, "must be symmetric")
    if not _symmetric_part_min_eig(matrix) > 0.0:
        raise ConfigurationError(name, "must be positive definite")


def _require_psd(name: str, matrix: np.ndarray) -> None:
    if not _symmetric_part_min_eig(matrix) >= 0.0:
        raise ConfigurationError(name, "must be positive semi-definite (symmetric part)")


@dataclass(frozen=True, eq=False)
class ControllerConfig:
    """Every parameter of the neurocontroller (39)–(40) with its compensator.

    Parameters
    ----------
    identifier : IdentifierConfig
        The neural identifier (2)/(84), (15)–(17); its ``a_matrix`` is the A of (40), (41).
    compensator : Compensator
        Which U2 (or the PD baseline). Integers and names (``"sliding"``) are accepted.
    level : ControlLevel
        ``POSITION`` (x = θ, the paper) or ``VELOCITY`` (x = θ̇ with the outer loop).
    mode : Mode
        ``IDENTIFY`` (u = u_excitation) or ``CONTROL``; ``"identify"``/``"control"`` accepted.
    kp, kd : numpy.ndarray
        PD gains of (87) (default 10·I, 5·I); a scalar means scalar·I. Their symmetric parts
        must be positive semi-definite unless ``pd_any_gains``.
    pd_any_gains : bool
        Accept PD gains that are not positive semi-definite: an explicitly requested linear law
        ``u = −Kp e − Kd ė`` (e.g. the linearised gains of a neurocontroller, which may be
        indefinite). Off by default, so a sign slip in a PD design is still caught.
    k_sliding : float
        k of (61) (> 0).
    sliding_p3_inverse : bool
        True: ``U2 = −k P3⁻¹ sgn(Δ*)`` (61); False: ``U2 = −k sgn(Δ*)``, the paper's (90).
    boundary_layer : float
        ε of Remark 7 (0 = pure sgn).
    disturbance_bound : float
        d̄ of (35) for the gain check (64) ``k > λmax(P3)·d̄`` (0 = not checked). Checked for the
        form (61) only.
    difference_interval : float
        τ of (46), s; 0 = one sample (the interval since the previous call).
    q4, r4 : numpy.ndarray
        Q4, R4 of (69)–(72) (symmetric positive definite; default I/2 and I/20, Section 4).
    lambda4 : numpy.ndarray or None
        Λ4 of (70); None = the minimal one of (76) (the consistent default).
    k_local_optimal : float or None
        A directly given scalar gain: ``U2 = −k Δ*`` (the paper's (92) uses 20). None (or NaN,
        or a negative value, as the FMU passes it) = the LQ gain ``K = R4⁻¹P4``.
    a0, b0 : numpy.ndarray
        Constraints ``A0 (U1 + U2) ≤ B0`` of (77), shapes (m, n), (m,); m = 0 = unconstrained.
    qp_on_input : bool
        False (default): (77) as printed, on ``U1 + U2``. True: on the applied
        ``γ(u) = U1 + [W2φ]⁻¹U2`` of (39), ``A0 (U1 + [W2φ]⁻¹U2) ≤ B0`` (e.g. torque bounds).
    torque_limit : float or numpy.ndarray
        Actuator limit per joint, |u_i| ≤ torque_limit_i, applied last (0 or inf = none); a scalar
        means the same limit for every joint. Stored as a read-only vector of n. The identifier
        learns from the limited u, the torque that drives the plant.
    lambda_outer : numpy.ndarray
        Λ of the velocity-level outer loop (eigenvalues with positive real part).
    inverse_method, inverse_threshold
        Robust inverse of W2φ, see :func:`fmu_controller.control_law.robust_inverse`.
    identifier_uses_dx : bool
        Pass the measured ``dx`` to :func:`fmu_controller.identifier.advance` (first-order hold
        of x in the learning error). Off by default: ``dx`` need not be connected.

    Raises
    ------
    ConfigurationError
        Naming the field, for any invalid value.
    InfeasibleDesignError
        When (59) or (70) has no admissible solution for the chosen compensator.
    """

    identifier: IdentifierConfig
    compensator: Compensator = Compensator.LOCAL_OPTIMAL
    level: ControlLevel = ControlLevel.POSITION
    mode: Mode = Mode.CONTROL
    kp: np.ndarray | None = None
    kd: np.ndarray | None = None
    pd_any_gains: bool = False
    k_sliding: float = 10.0
    sliding_p3_inverse: bool = True
    boundary_layer: float = 0.0
    disturbance_bound: float = 0.0
    difference_interval: float = 0.0
    q4: np.ndarray | None = None
    r4: np.ndarray | None = None
    lambda4: np.ndarray | None = None
    k_local_optimal: float | None = None
    a0: np.ndarray | None = None
    b0: np.ndarray | None = None
    torque_limit: np.ndarray | float = math.inf
    lambda_outer: np.ndarray | None = None
    inverse_method: InverseMethod = InverseMethod.CUTOFF
    inverse_threshold: float = 1e-3
    identifier_uses_dx: bool = False
    qp_on_input: bool = False

    # Derived design quantities (not parameters).
    p3: np.ndarray = field(init=False, repr=False)
    sliding_gain_matrix: np.ndarray = field(init=False, repr=False)
    p4: np.ndarray | None = field(init=False, repr=False)
    lambda4_used: np.ndarray | None = field(init=False, repr=False)
    local_optimal_gain: np.ndarray = field(init=False, repr=False)
    local_optimal_weight: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.identifier, IdentifierConfig):
            raise ConfigurationError("identifier", "must be an IdentifierConfig")
        n = self.identifier.n
        set_ = object.__setattr__  # frozen dataclass: normalise once here
        set_(self, "compensator", _enum("compensator", Compensator, self.compensator))
        set_(self, "level", _enum("level", ControlLevel, self.level))
        set_(self, "mode", _enum("mode", Mode, self.mode))
        eye = np.eye(n)
        defaults = {
            "kp": 10.0 * eye,
            "kd": 5.0 * eye,
            "q4": 0.5 * eye,
            "r4": eye / 20.0,
            "lambda_outer": 2.0 * eye,
        }
        for name, default in defaults.items():
            value = getattr(self, name)
            set_(self, name, _matrix(name, default if value is None else value, n, n))
        if not isinstance(self.pd_any_gains, bool | np.bool_):
            raise ConfigurationError("pd_any_gains", "must be a bool")
        set_(self, "pd_any_gains", bool(self.pd_any_gains))
        if not self.pd_any_gains:
            _require_psd("kp", self.kp)
            _require_psd("kd", self.kd)
        _require_spd("q4", self.q4)
        _require_spd("r4", self.r4)
        if self.lambda4 is not None:
            set_(self, "lambda4", _matrix("lambda4", self.lambda4, n, n))
            _require_spd("lambda4", self.lambda4)
        if not np.all(np.linalg.eigvals(self.lambda_outer).real > 0.0):
            raise ConfigurationError("lambda_outer", "eigenvalues must have positive real part")
        set_(self, "k_sliding", _scalar("k_sliding", self.k_sliding, positive=True))
        if not isinstance(self.sliding_p3_inverse, bool | np.bool_):
            raise ConfigurationError("sliding_p3_inverse", "must be a bool")
        set_(self, "sliding_p3_inverse", bool(self.sliding_p3_inverse))
        for flag in ("identifier_uses_dx", "qp_on_input"):
            if not isinstance(getattr(self, flag), bool | np.bool_):
                raise ConfigurationError(flag, "must be a bool")
            set_(self, flag, bool(getattr(self, flag)))
        for name in ("boundary_layer", "disturbance_bound", "difference_interval"):
            set_(self, name, _scalar(name, getattr(self, name), positive=False))
        set_(self, "torque_limit", bound_vector("torque_limit", self.torque_limit, n))
        set_(self, "k_local_optimal", self._normalised_k_local_optimal())
        a0 = np.zeros((0, n)) if self.a0 is None else self.a0
        set_(self, "a0", _matrix("a0", a0, None, n))
        m = self.a0.shape[0]
        set_(self, "b0", _vector("b0", np.zeros(0) if self.b0 is None else self.b0, m))
        try:
            set_(self, "inverse_method", InverseMethod(self.inverse_method))
        except ValueError as exc:
            choices = ", ".join(v.value for v in InverseMethod)
            raise ConfigurationError(
                "inverse_method", f"unknown value {self.inverse_method!r} (choose {choices})"
            ) from exc
        set_(
            self,
            "inverse_threshold",
            _scalar("inverse_threshold", self.inverse_threshold, positive=True),
        )
        self._derive_designs(n)

    def _normalised_k_local_optimal(self) -> float | None:
        k = self.k_local_optimal
        if k is None:
            return None
        try:
            k = float(k)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError("k_local_optimal", f"must be a number, got {k!r}") from exc
        if math.isnan(k) or k < 0.0:
            return None
        if k == 0.0 or math.isinf(k):
            raise ConfigurationError(
                "k_local_optimal",
                f"must be > 0 and finite (or negative/NaN/None for the LQ gain), got {k!r}",
            )
        return k

    def _derive_designs(self, n: int) -> None:
        set_ = object.__setattr__
        a = np.asarray(self.identifier.a_matrix, dtype=float)
        p3 = sliding_lyapunov_matrix(a)  # A is Hurwitz (validated by IdentifierConfig)
        set_(self, "p3", p3)
        if self.sliding_p3_inverse:
            set_(self, "sliding_gain_matrix", self.k_sliding * np.linalg.inv(p3))
        else:
            set_(self, "sliding_gain_matrix", self.k_sliding * np.eye(n))
        if (
            self.compensator is Compensator.SLIDING
            and self.sliding_p3_inverse
            and self.disturbance_bound > 0.0
        ):
            bound = float(np.linalg.eigvalsh(p3)[-1]) * self.disturbance_bound
            if not self.k_sliding > bound:
                raise ConfigurationError(
                    "k_sliding",
                    f"k = {self.k_sliding:g} does not satisfy (64) k > λmax(P3)·d̄ = {bound:.6g}",
                )
        p4 = lam = None
        if self.k_local_optimal is not None:
            gain = self.k_local_optimal * np.eye(n)
        elif self.compensator is Compensator.LOCAL_OPTIMAL:
            design = local_optimal_design(a, self.q4, self.r4, self.lambda4)
            p4, lam, gain = design.p4, design.lambda4, design.gain
        else:
            gain = np.zeros((n, n))
        set_(self, "p4", p4)
        set_(self, "lambda4_used", lam)
        set_(self, "local_optimal_gain", gain)
        # Ψ (72) weight P with −R4⁻¹P = −K: P4 itself for the LQ gain, R4·K for a given gain.
        set_(self, "local_optimal_weight", self.r4 @ gain if p4 is None else p4)

    # ------------------------------------------------------------------ conveniences

    @property
    def n(self) -> int:
        """Dimension of the neural state."""
        return self.identifier.n

    @property
    def n_constraints(self) -> int:
        """Number m of rows of the QP constraints (77)."""
        return int(self.a0.shape[0])

    def replace(self, **changes: object) -> ControllerConfig:
        """:func:`dataclasses.replace` (re-validates)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def paper(
        cls,
        compensator: Compensator | int | str = Compensator.LOCAL_OPTIMAL,
        n: int = 2,
        **changes: object,
    ) -> ControllerConfig:
        """Section 4 of the paper, position level (x = θ).

        IdentifierConfig.paper(n) (A = diag(−1.5, −1), W1⁰, W2⁰ of Section 4, r = 5, ...), PD
        gains 10, 5 (87); (B) with τ = one sample (the paper's (89) actually uses the measured
        θ̇, i.e. (43)); (C) the printed (90) ``U2 = −10 sgn(θ − θ*)`` (k = 10, without P3⁻¹,
        no boundary layer); (D) Q4 = I/2, R4 = I/20 and the printed gain (92), k = 20.
        No torque limit. For n ≠ 2 the paper's weights do not exist: pass ``identifier``
        (or :meth:`IdentifierConfig.paper` refuses, naming what to set).
        """
        compensator = _enum("compensator", Compensator, compensator)
        params: dict[str, object] = {
            "compensator": compensator,
            "level": ControlLevel.POSITION,
            "mode": Mode.CONTROL,
            "k_sliding": 10.0,
            "sliding_p3_inverse": False,
            "boundary_layer": 0.0,
            "k_local_optimal": 20.0,
        }
        params.update(changes)
        if "identifier" not in params:
            params["identifier"] = IdentifierConfig.paper(n)
        return cls(**params)  # type: ignore[arg-type]

    @classmethod
    def velocity_level(
        cls,
        compensator: Compensator | int | str = Compensator.LOCAL_OPTIMAL,
        control_period: float = 1e-3,
        n: int = 2,
        **changes: object,
    ) -> ControllerConfig:
        """Good velocity-level defaults per compensator (x = θ̇), measured in docs/controller.md.

        The values (:data:`VELOCITY_DEFAULTS`) were tuned on the paper's two-link arm for a
        1 ms control period. For a coarser ``control_period`` T the sampled-data loop gain of
        (C), (D) and NONE, which is proportional to T/‖W2φ‖, is kept by scaling their W2⁰ (and
        r) by T/1 ms — an empirical rule that keeps them bounded up to 10 ms (with less
        accuracy, see the documentation).

        For any ``n`` every default is per joint: W1⁰ = 0, W2⁰ = s·I, r, A, Λ, K1P, K2P, Q4,
        R4 and the gains are scalar·I (the paper's two channels repeated where they differ),
        and ``torque_limit`` is the same for every joint. They are valid for any n but sized
        for the two-link arm: W2⁰ (an estimate of M(θ)⁻¹), r, the gains and the torque limits
        must be chosen for the arm. Keyword ``changes`` override any field, e.g.
        ``torque_limit=[150, 150, 150, 28, 28, 28]``.
        """
        compensator = _enum("compensator", Compensator, compensator)
        period = _scalar("control_period", control_period, positive=True)
        settings = dict(VELOCITY_DEFAULTS[compensator])
        identifier_changes = dict(settings.pop("identifier"))  # type: ignore[arg-type]
        scaled = (Compensator.SLIDING, Compensator.LOCAL_OPTIMAL, Compensator.NONE)
        if compensator in scaled and period > 1e-3:
            factor = period / 1e-3
            identifier_changes["w2_0"] = factor * identifier_changes["w2_0"]
            identifier_changes["r"] = factor * identifier_changes["r"]
        identifier = IdentifierConfig.paper(n, **_per_joint(n, identifier_changes))
        params: dict[str, object] = {
            "identifier": identifier,
            "compensator": compensator,
            "level": ControlLevel.VELOCITY,
            "mode": Mode.CONTROL,
            **settings,
        }
        params.update(changes)
        return cls(**params)  # type: ignore[arg-type]


def _per_joint(n: int, scalars: dict[str, float]) -> dict[str, object]:
    """Identifier fields given as scalars, as n×n matrices: ``w1_0``, ``w2_0``, ``a_matrix``
    are scalar·I, ``r`` stays a number."""
    return {name: value if name == "r" else value * np.eye(n) for name, value in scalars.items()}


#: Velocity-level defaults per compensator, chosen on the paper's two-link arm from the
#: closed-loop exploration of docs/scripts/explore_velocity_level.py (numbers in
#: docs/controller.md). Every entry is per joint: identifier scalars s mean s·I (``r`` is the
#: projection radius), ``torque_limit`` is each joint's limit. Common: W1⁰ = 0, Λ = 2·I, a
#: 50 N·m torque limit, the paper's activations, K1P = K2P = diag(5, 2, …), η = 0.1.
#: (A)/(B) are incremental laws (docs §3) and need W2φ larger than the largest eigenvalue of the
#: arm's M⁻¹ (≈ 65 for the two-link arm): W2⁰ = 60·I, with a fast A = −20·I.
VELOCITY_DEFAULTS: dict[Compensator, dict[str, object]] = {
    Compensator.PD: {
        "identifier": {"w1_0": 0.0, "w2_0": 1.0, "r": 0.5},
        "kp": 10.0,
        "kd": 5.0,
        "torque_limit": 50.0,
    },
    Compensator.EXACT: {
        "identifier": {"w1_0": 0.0, "w2_0": 60.0, "r": 5.0, "a_matrix": -20.0},
        "torque_limit": 50.0,
    },
    Compensator.APPROXIMATE: {
        "identifier": {"w1_0": 0.0, "w2_0": 60.0, "r": 5.0, "a_matrix": -20.0},
        "torque_limit": 50.0,
    },
    Compensator.SLIDING: {
        "identifier": {"w1_0": 0.0, "w2_0": 1.0, "r": 0.5},
        "k_sliding": 5.0,
        "boundary_layer": 0.3,
        "torque_limit": 50.0,
    },
    Compensator.LOCAL_OPTIMAL: {
        "identifier": {"w1_0": 0.0, "w2_0": 1.0, "r": 0.5},
        "r4": 1.0 / 40.0,
        "torque_limit": 50.0,
    },
    Compensator.NONE: {
        "identifier": {"w1_0": 0.0, "w2_0": 1.0, "r": 0.5},
        "torque_limit": 50.0,
    },
}
