"""The controller FMUs' variable table: one definition for both packagings (issue 11).

``NeuroController.fmu`` (pythonfmu) registers its variables from :func:`variable_table`, and
the build of ``NeuroControllerNative.fmu`` writes its ``modelDescription.xml`` and its C
value-reference table from the same table, so names, value references, units, descriptions,
start values and defaults cannot drift apart between the two FMUs (the plant's
:mod:`plant_models.variables` follows the same pattern).

The table is data computed from the Python core: parameter defaults are read from a core
:class:`~fmu_controller.controller.ControllerConfig` (the build's *preset*), and the start
values of the outputs are the core's outputs after initialization with those defaults and all
inputs at 0. Value references are 0, 1, … in table order across all types (inputs, outputs,
parameters, then the structural constants ``n`` and ``n_constraints``).
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from fmu_controller import activations as _activations
from fmu_controller import control_law as _control_law
from fmu_controller import controller as _controller
from fmu_controller import errors as _errors
from fmu_controller import identifier_config as _identifier_config

__all__ = [
    "COARSE_STEP_WARNING",
    "DESIGN_STEP",
    "FACADE_PARAMETERS",
    "NO_LIMIT_PARAMETERS",
    "PARAMETER_RULES",
    "PRESETS",
    "PRINTED_CONFIGURATION_WARNING",
    "UNITS",
    "Group",
    "ParameterError",
    "Rule",
    "Variable",
    "VariableTable",
    "configuration",
    "default_configuration",
    "interface",
    "rule_violation",
    "variable_table",
]

#: Build presets of the parameter defaults (``build_fmu.py --preset``).
PRESETS = ("paper", "velocity")

#: The communication step each preset's defaults were designed for (s): the model
#: descriptions' ``DefaultExperiment`` step. The paper's position-level loop needs at most 5 ms
#: (docs/cosim.md); the velocity-level defaults were tuned at 1 ms (docs/controller.md).
DESIGN_STEP = {"paper": 0.005, "velocity": 0.001}

#: Per-joint bounds whose "no limit" the FMUs write as a finite 0 (hosts such as OMSimulator
#: warn about every INF value they read); 0 and inf both mean none.
NO_LIMIT_PARAMETERS = frozenset({"input_bound", "torque_limit"})

#: Parameters of the FMU facade, not of the core's configuration: ``design_step_size`` (the
#: step the design assumes, filled in from :data:`DESIGN_STEP` by the presets).
FACADE_PARAMETERS = frozenset({"design_step_size"})

#: Logged once, at the first communication step coarser than ``design_step_size`` (by both
#: controller FMUs; ``{h}`` and ``{design}`` in s, as Python's ``repr`` writes them).
COARSE_STEP_WARNING = (
    "the communication step h = {h} s is coarser than design_step_size = {design} s, the step "
    "this configuration was designed for: expect worse tracking or divergence (the velocity "
    "preset's tracking error grows from 0.014 rad at 1 ms to 2.15 rad at 4 ms); refine the "
    "host's step, or redesign the controller for it"
)

#: Logged once at initialization by both controller FMUs when the paper preset runs its printed
#: position-level configuration (level 0, mode 1, a compensator, the preset's A, W1⁰, W2⁰).
PRINTED_CONFIGURATION_WARNING = (
    "this is the paper's printed position-level configuration (x = θ, its A, W1⁰, W2⁰ with a "
    "compensator), which is known to diverge on a robot: the torque acts on θ̈, so a "
    "first-order neural model of θ cannot represent the plant (docs/controller.md, 'Position "
    "level, exactly as printed'); for a robot use level = 1 (build with --preset velocity, "
    "docs/fmu.md 'Presets')"
)


#: Unit definitions: name → exponents of the SI base units (FMI 2.0 ``BaseUnit``).
UNITS: dict[str, dict[str, str]] = {
    "rad": {"rad": "1"},
    "N.m": {"kg": "1", "m": "2", "s": "-2"},
    "s": {"s": "1"},
    "1/s": {"s": "-1"},
}


@dataclass(frozen=True)
class Group:
    """One FMU variable group: a scalar, a vector ``name[i]`` or a matrix ``name[i,j]``."""

    name: str
    kind: str  # "real" | "integer" | "boolean"
    causality: str  # "parameter" | "input" | "output" | "constant"
    shape: tuple[int, ...]
    description: str
    unit: str | None = None

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def element_names(self) -> list[str]:
        """FMI structured names, 1-based: ``eta``, ``x[1]``, ``w1[1,2]``."""
        if not self.shape:
            return [self.name]
        if len(self.shape) == 1:
            return [f"{self.name}[{i + 1}]" for i in range(self.shape[0])]
        rows, cols = self.shape
        return [f"{self.name}[{i + 1},{j + 1}]" for i in range(rows) for j in range(cols)]


_COMPENSATOR_DOC = (
    "0 = PD (87), 1 = exact (43), 2 = approximate (47), 3 = sliding mode (61), "
    "4 = local optimal (77)-(78), 5 = none (U2 = 0)"
)


def interface(n: int, m: int) -> list[Group]:
    """Every variable of the FMU, in value-reference order (inputs, outputs, parameters)."""
    v, mat = (n,), (n, n)
    # Units that depend on the control level are documented as "unit: ..." in the description
    # (FMI units are static; `neurofmu validate` accepts a documented unit, docs/validate.md).
    x_unit = "unit: that of x, rad (position level) or rad/s (velocity level)"
    x_doc = f"(position level: joint angle θ; velocity level: joint rate θ̇); {x_unit}"
    dx_unit = "unit: that of dx/dt, rad/s (position level) or rad/s² (velocity level)"
    w2_unit = "unit: (unit of dx/dt)/(N·m)"
    return [
        # inputs
        Group("x", "real", "input", v, f"measured plant state x {x_doc}"),
        Group(
            "dx",
            "real",
            "input",
            v,
            f"measured derivative dx/dt (exact compensator (43)); {dx_unit}",
        ),
        Group("x_ref", "real", "input", v, f"reference x* of (36) {x_doc}"),
        Group(
            "dx_ref",
            "real",
            "input",
            v,
            f"reference derivative ϕ(x*, t) = dx*/dt of (36); {dx_unit}",
        ),
        Group("u_excitation", "real", "input", v, "control applied in identify mode", "N.m"),
        Group("q", "real", "input", v, "measured joint angle θ (velocity level only)", "rad"),
        Group("q_ref", "real", "input", v, "joint angle reference θ* (velocity level)", "rad"),
        # outputs
        Group("u", "real", "output", v, "control u(t), held over [t, t+h] (39)", "N.m"),
        Group(
            "x_hat",
            "real",
            "output",
            v,
            f"neural state x̂ at the end of the step (2)/(84); {x_unit}",
        ),
        Group("u1", "real", "output", v, "direct part U1 of the control (40)", "N.m"),
        Group("u2", "real", "output", v, f"compensation U2 in (39); {dx_unit}"),
        Group(
            "identification_error", "real", "output", (), f"‖Δ‖ = ‖x̂ − x‖ after the step; {x_unit}"
        ),
        Group("tracking_error", "real", "output", (), f"‖Δ*‖ = ‖x − x*‖ at t (41); {x_unit}"),
        Group("dead_zone_active", "boolean", "output", (), "learning stopped by dead zone (17)"),
        Group(
            "w2_distance", "real", "output", (), f"‖W2 − W2⁰‖_F, ≤ r by projection (16); {w2_unit}"
        ),
        Group(
            "w2phi_condition",
            "real",
            "output",
            (),
            "condition number of W2φ (inf = singular), dimensionless",
        ),
        Group("w1", "real", "output", mat, f"weight W1 at the end of the step (15); {dx_unit}"),
        Group(
            "w2", "real", "output", mat, f"weight W2 at the end of the step (15)-(16); {w2_unit}"
        ),
        # identifier parameters (2), (15)-(17)
        Group("A", "real", "parameter", mat, "Hurwitz matrix A of (2)", "1/s"),
        Group("act_a", "real", "parameter", v, "activation gain a_i > 0 of (4)-(5), dimensionless"),
        Group(
            "act_b",
            "real",
            "parameter",
            v,
            "activation slope b_i > 0 of (4)-(5); unit: 1/(unit of x)",
        ),
        Group(
            "act_c", "real", "parameter", v, "activation offset c_i > 0 of (4)-(5), dimensionless"
        ),
        Group(
            "K1P",
            "real",
            "parameter",
            mat,
            "learning rate K1·P of (15) (Remark 5); unit: (unit of dx/dt)/(s·unit of x)",
        ),
        Group(
            "K2P",
            "real",
            "parameter",
            mat,
            "learning rate K2·P of (15) (Remark 5); unit: (unit of dx/dt)/(s·unit of x·(N·m)²)",
        ),
        Group(
            "eta",
            "real",
            "parameter",
            (),
            "η ≥ 0: dead zone ‖Δ‖² ≤ η/λmin(Q0) (17); unit: (unit of x)²",
        ),
        Group("Q0", "real", "parameter", mat, "weight Q0 = Q0ᵀ > 0 of (12), (17), dimensionless"),
        Group("r", "real", "parameter", (), f"projection radius ‖W2 − W2⁰‖_F ≤ r (16); {w2_unit}"),
        Group("W1_0", "real", "parameter", mat, f"initial weight W1⁰ (Remark 4); {dx_unit}"),
        Group(
            "W2_0", "real", "parameter", mat, f"initial weight and projection centre W2⁰; {w2_unit}"
        ),
        Group(
            "input_bound",
            "real",
            "parameter",
            v,
            "saturation bound b_i of γ (3) per joint, 0 (or inf) = none",
            "N.m",
        ),
        Group(
            "series_parallel",
            "boolean",
            "parameter",
            (),
            "true: σ(x), φ(x) (84); false: parallel form σ(x̂), φ(x̂) (2)",
        ),
        Group("substeps", "integer", "parameter", (), "RK4 sub-steps of the identifier per step"),
        Group("learning", "boolean", "parameter", (), "false freezes the weights"),
        # controller parameters (39)-(40), (43), (47), (61), (77)-(78), (87)
        Group("mode", "integer", "parameter", (), "0 = identify (u = u_excitation), 1 = control"),
        Group("compensator", "integer", "parameter", (), _COMPENSATOR_DOC),
        Group("level", "integer", "parameter", (), "0 = position level, 1 = velocity level"),
        Group("kp", "real", "parameter", mat, "PD proportional gain (87); unit: N·m/rad"),
        Group("kd", "real", "parameter", mat, "PD derivative gain (87); unit: N·m·s/rad"),
        Group(
            "pd_any_gains",
            "boolean",
            "parameter",
            (),
            "true: accept PD gains that are not positive semi-definite (a requested linear law)",
        ),
        Group("k_sliding", "real", "parameter", (), f"sliding-mode gain k of (61); {dx_unit}"),
        Group(
            "sliding_p3_inverse",
            "boolean",
            "parameter",
            (),
            "true: U2 = −k P3⁻¹ sgn(Δ*) (61); false: U2 = −k sgn(Δ*) as printed in (90)",
        ),
        Group(
            "disturbance_bound",
            "real",
            "parameter",
            (),
            f"d̄ of (35) for the gain check k > λmax(P3)·d̄ (64), 0 = not checked; {dx_unit}",
        ),
        Group(
            "boundary_layer",
            "real",
            "parameter",
            (),
            f"boundary layer ε of sat(Δ*/ε) (Remark 7), 0 = sgn; {x_unit}",
        ),
        Group("difference_interval", "real", "parameter", (), "τ of the difference (46)", "s"),
        Group("q4", "real", "parameter", mat, "weight Q4 of (70), dimensionless"),
        Group("r4", "real", "parameter", mat, "weight R4 of Ψ (72), dimensionless"),
        Group(
            "k_local_optimal",
            "real",
            "parameter",
            (),
            "direct gain of U2 = −k Δ* (78)/(92); negative or NaN = LQ gain R4⁻¹P4; unit: 1/s",
        ),
        Group(
            "a0",
            "real",
            "parameter",
            (m, n),
            "constraint matrix A0 of (77), dimensionless",
        ),
        Group(
            "b0",
            "real",
            "parameter",
            (m,),
            "constraint bound B0 of (77); unit: N·m (that of U1 + U)",
        ),
        Group(
            "torque_limit",
            "real",
            "parameter",
            v,
            "actuator limit |u_i| <= torque_limit_i per joint, 0 (or inf) = none",
            "N.m",
        ),
        Group(
            "lambda_outer", "real", "parameter", mat, "outer-loop gain Λ (velocity level)", "1/s"
        ),
        Group(
            "inverse_method",
            "integer",
            "parameter",
            (),
            "robust inverse of W2φ in (39)-(40): 0 = cutoff, 1 = damped, 2 = pseudo (88)",
        ),
        Group(
            "inverse_threshold",
            "real",
            "parameter",
            (),
            f"ε of the robust inverse of W2φ (39)-(40); {w2_unit}",
        ),
        Group(
            "qp_on_input",
            "boolean",
            "parameter",
            (),
            "false: constraints of (77) on U1 + U2 as printed; true: on the applied γ(u) of (39)",
        ),
        Group(
            "identifier_uses_dx",
            "boolean",
            "parameter",
            (),
            "true: the identifier's learning error uses x + τ·dx inside a step (first-order hold)",
        ),
        Group(
            "design_step_size",
            "real",
            "parameter",
            (),
            "the communication step the design assumes; a coarser step logs one warning "
            "(0 = no check)",
            "s",
        ),
        # structure (build options)
        Group("n", "integer", "constant", (), "dimension of x (structural, build option)"),
        Group(
            "n_constraints", "integer", "constant", (), "rows of A0, B0 (structural, build option)"
        ),
    ]


@dataclass(frozen=True)
class Rule:
    """An admissibility rule of a parameter group, checked by both controller FMUs before the
    configuration is built, in :data:`PARAMETER_RULES` order: the pythonfmu facade applies the
    table through :func:`rule_violation`, the C FMU's table is generated from it.

    Attributes
    ----------
    kind : str
        ``choice`` (an integer in 0 … ``count`` − 1), ``integer_range`` (1 … ``count``),
        ``finite_vector``, ``positive_vector``, ``nonnegative_scalar``, ``positive_scalar``
        or ``bound`` (≥ 0 per entry; 0 or inf = none).
    choices : str
        The allowed values of a choice, for the message.
    count : int
        The number of choices, or the upper end of the integer range.
    """

    kind: str
    choices: str = ""
    count: int = 0


#: The rules both controller FMUs check, by parameter group (the design equations come after).
PARAMETER_RULES: dict[str, Rule] = {
    "mode": Rule("choice", "identify = 0, control = 1", 2),
    "compensator": Rule(
        "choice",
        "pd = 0, exact = 1, approximate = 2, sliding = 3, local_optimal = 4, none = 5",
        6,
    ),
    "level": Rule("choice", "position = 0, velocity = 1", 2),
    "inverse_method": Rule("choice", "0 = cutoff, 1 = damped, 2 = pseudo", 3),
    "substeps": Rule("integer_range", count=10000),
    "act_a": Rule("positive_vector"),
    "act_b": Rule("positive_vector"),
    "act_c": Rule("positive_vector"),
    "W1_0": Rule("finite_vector"),
    "a0": Rule("finite_vector"),
    "b0": Rule("finite_vector"),
    "input_bound": Rule("bound"),
    "torque_limit": Rule("bound"),
    "boundary_layer": Rule("nonnegative_scalar"),
    "difference_interval": Rule("nonnegative_scalar"),
    "inverse_threshold": Rule("positive_scalar"),
}


def rule_violation(name: str, rule: Rule, values: Sequence[float]) -> str | None:
    """The message of the first entry of ``values`` that breaks ``rule``, or None.

    The texts are those of the C FMU's table-driven check (printf ``%g`` and ``%.0f`` are
    Python's ``g`` and ``.0f``), so both FMUs refuse a value with the same words.
    """
    head = f"invalid parameter {name}: "
    x = float(values[0]) if values else 0.0
    if rule.kind == "choice" and not (0.0 <= x < rule.count and x == math.floor(x)):
        return head + f"unknown value {x:.0f} (choose one of: {rule.choices})"
    if rule.kind == "integer_range" and not 1.0 <= x <= rule.count:
        return head + f"must be an integer in [1, {rule.count}], got {x:.0f}"
    if rule.kind in ("finite_vector", "positive_vector"):
        for entry in map(float, values):
            if not math.isfinite(entry):
                return head + "must be finite (no NaN or inf)"
            if rule.kind == "positive_vector" and not entry > 0.0:
                return head + "every entry must be > 0"
    if rule.kind in ("nonnegative_scalar", "positive_scalar"):
        if not math.isfinite(x):
            return head + f"must be finite, got {x:g}"
        if rule.kind == "positive_scalar" and not x > 0.0:
            return head + f"must be > 0, got {x:g}"
        if rule.kind == "nonnegative_scalar" and x < 0.0:
            return head + f"must be >= 0, got {x:g}"
    if rule.kind == "bound":
        for i, entry in enumerate(map(float, values), start=1):
            if not entry >= 0.0:
                return head + f"must be >= 0 (0 or inf = none), got {entry:g} at entry {i}"
    return None


# FMU parameter -> (configuration object, field); "activation" is IdentifierConfig.activation.
FIELDS: dict[str, tuple[str, str]] = {
    "A": ("identifier", "a_matrix"),
    "act_a": ("activation", "a"),
    "act_b": ("activation", "b"),
    "act_c": ("activation", "c"),
    "K1P": ("identifier", "k1p"),
    "K2P": ("identifier", "k2p"),
    "eta": ("identifier", "eta"),
    "Q0": ("identifier", "q0"),
    "r": ("identifier", "r"),
    "W1_0": ("identifier", "w1_0"),
    "W2_0": ("identifier", "w2_0"),
    "input_bound": ("identifier", "input_bound"),
    "series_parallel": ("identifier", "series_parallel"),
    "substeps": ("identifier", "substeps"),
    "learning": ("identifier", "learning"),
    "mode": ("controller", "mode"),
    "compensator": ("controller", "compensator"),
    "level": ("controller", "level"),
    "kp": ("controller", "kp"),
    "kd": ("controller", "kd"),
    "pd_any_gains": ("controller", "pd_any_gains"),
    "k_sliding": ("controller", "k_sliding"),
    "sliding_p3_inverse": ("controller", "sliding_p3_inverse"),
    "disturbance_bound": ("controller", "disturbance_bound"),
    "boundary_layer": ("controller", "boundary_layer"),
    "difference_interval": ("controller", "difference_interval"),
    "q4": ("controller", "q4"),
    "r4": ("controller", "r4"),
    "k_local_optimal": ("controller", "k_local_optimal"),
    "a0": ("controller", "a0"),
    "b0": ("controller", "b0"),
    "torque_limit": ("controller", "torque_limit"),
    "lambda_outer": ("controller", "lambda_outer"),
    "inverse_method": ("controller", "inverse_method"),
    "inverse_threshold": ("controller", "inverse_threshold"),
    "qp_on_input": ("controller", "qp_on_input"),
    "identifier_uses_dx": ("controller", "identifier_uses_dx"),
}
_PARAMETER_OF_FIELD = {(obj, f): p for p, (obj, f) in FIELDS.items()}
ENUMS = {"mode": "Mode", "compensator": "Compensator", "level": "ControlLevel"}


class ParameterError(ValueError):
    """An FMU parameter is invalid: ``parameter`` names the FMU variable (group)."""

    def __init__(self, parameter: str, reason: str) -> None:
        super().__init__(f"parameter {parameter}: {reason}")
        self.parameter = parameter
        self.reason = reason


def default_configuration(n: int, preset: str = "paper", compensator: str | None = None) -> Any:
    """The core configuration whose values are the FMU's parameter defaults.

    ``preset="paper"``, n = 2: the paper's Section 4 configuration ``ControllerConfig.paper()``
    (local optimal compensator with the printed gain (92), W1⁰, W2⁰ of Remark 4, ...). Other n:
    the same settings channel by channel (``IdentifierConfig.paper(n)``: A = −diag(1.5, 1,
    1.5, ...), K1P = K2P = diag(5, 2, 5, ...), a = b = 2, c = 1/2, η = 0.1, Q0 = I) with
    W1⁰ = 0, W2⁰ = 3·I and r = 1 (the paper's weights exist for n = 2 only).
    ``preset="velocity"``, any n: the velocity-level defaults
    ``ControllerConfig.velocity_level(compensator, n=n)`` (``level = 1``, every default per
    joint; compensator by name or number, default: local optimal).

    Raises
    ------
    ValueError
        For an unknown preset or a compensator given to the paper preset.
    """
    if preset not in PRESETS:
        raise ValueError(f"preset: must be one of {', '.join(PRESETS)}, got {preset!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if preset == "velocity":
            chosen = "local_optimal" if compensator is None else compensator
            return _controller.ControllerConfig.velocity_level(chosen, n=n)
        if compensator is not None:
            raise ValueError("compensator: only the velocity preset takes one")
        if n == 2:
            return _controller.ControllerConfig.paper()
        identifier = _identifier_config.IdentifierConfig.paper(
            n, w1_0=np.zeros((n, n)), w2_0=3.0 * np.eye(n), r=1.0
        )
        return _controller.ControllerConfig.paper(identifier=identifier)


def _inverse_methods() -> list[Any]:
    return list(_control_law.InverseMethod)


def parameter_defaults(config: Any, groups: list[Group]) -> dict[str, list]:
    """Flat start values of every parameter group, read from ``config``."""
    objects = {
        "controller": config,
        "identifier": config.identifier,
        "activation": config.identifier.activation,
    }
    out: dict[str, list] = {}
    for group in groups:
        if group.causality != "parameter":
            continue
        if group.name == "design_step_size":  # the preset's step for the configuration's level
            velocity = config.level == _controller.ControlLevel.VELOCITY
            out[group.name] = [DESIGN_STEP["velocity" if velocity else "paper"]]
            continue
        obj, field = FIELDS[group.name]
        value = getattr(objects[obj], field)
        if group.name in ENUMS:
            out[group.name] = [int(value)]
        elif group.name == "inverse_method":
            out[group.name] = [_inverse_methods().index(value)]
        elif group.name == "k_local_optimal":
            out[group.name] = [-1.0 if value is None else float(value)]
        elif group.name in ("a0", "b0"):
            array = np.asarray(value, dtype=float)
            if array.shape != group.shape:  # built for another number of constraint rows
                array = np.zeros(group.shape) if group.name == "a0" else np.ones(group.shape)
            out[group.name] = [float(a) for a in array.ravel()]
        elif group.name in NO_LIMIT_PARAMETERS:  # "no limit" as the finite 0, not INF
            array = np.broadcast_to(np.asarray(value, dtype=float), group.shape)
            out[group.name] = [0.0 if math.isinf(a) else float(a) for a in array.ravel()]
        elif group.kind == "boolean":
            out[group.name] = [bool(value)]
        elif group.kind == "integer":
            out[group.name] = [int(value)]
        else:
            array = np.broadcast_to(np.asarray(value, dtype=float), group.shape)
            out[group.name] = [float(a) for a in array.ravel()]
    return out


def _reraise_as_parameter(exc: Exception, obj: str) -> ParameterError:
    """Translate a core ConfigurationError of ``obj`` into the FMU parameter name."""
    field = getattr(exc, "field", "")
    reason = getattr(exc, "reason", str(exc))
    leaf = field.split(".")[-1]
    parameter = _PARAMETER_OF_FIELD.get((obj, leaf))
    if parameter is None and obj == "controller":
        parameter = _PARAMETER_OF_FIELD.get(("identifier", leaf))
    if parameter is None:
        return ParameterError(field or "configuration", reason)
    return ParameterError(parameter, f"{reason} (core field {field})")


def configuration(base: Any, values: dict[str, Any]) -> tuple[Any, list[str]]:
    """Build the core ``ControllerConfig`` from FMU parameter values (validated by the core).

    Parameters
    ----------
    base : ControllerConfig
        Configuration providing every field the FMU does not expose.
    values : dict
        Parameter group name -> scalar or ``numpy.ndarray`` of the group's shape.

    Returns
    -------
    config : ControllerConfig
    warnings : list of str
        Warnings issued by the core's validation (e.g. ``SingularWeightWarning``).

    Raises
    ------
    ParameterError
        Naming the FMU parameter and the rule it breaks.
    InfeasibleDesignError
        From the core, when a design equation has no admissible solution.
    """
    sections: dict[str, dict[str, Any]] = {"identifier": {}, "activation": {}, "controller": {}}
    for name, value in values.items():
        if name in FACADE_PARAMETERS:
            continue
        obj, field = FIELDS[name]
        if name in ENUMS:
            value = int(value)  # validated (and named) by the core
        elif name == "inverse_method":
            methods = _inverse_methods()
            if not 0 <= int(value) < len(methods):
                allowed = ", ".join(f"{i} = {v.value}" for i, v in enumerate(methods))
                raise ParameterError(name, f"must be one of {allowed}, got {value}")
            value = methods[int(value)]
        elif name == "k_local_optimal":
            value = None if (math.isnan(value) or value < 0.0) else float(value)
        sections[obj][field] = value
    caught: list[str] = []
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        try:
            activation = _activations.ActivationParameters(**sections["activation"])
        except _errors.ConfigurationError as exc:
            raise _reraise_as_parameter(exc, "activation") from None
        try:
            identifier = replace(base.identifier, activation=activation, **sections["identifier"])
        except _errors.ConfigurationError as exc:
            raise _reraise_as_parameter(exc, "identifier") from None
        try:
            config = replace(base, identifier=identifier, **sections["controller"])
        except _errors.ConfigurationError as exc:
            raise _reraise_as_parameter(exc, "controller") from None
    caught = [str(r.message) for r in records]
    return config, caught


# ------------------------------------------------------------------------------------------
# The table
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Variable:
    """One FMI 2.0 scalar variable of both controller FMUs.

    Attributes
    ----------
    name : str
        Structured FMI name (``x[1]``, ``w1[1,2]``, ``eta``).
    value_reference : int
        0, 1, … in table order, shared by all types.
    group : Group
        The variable group (scalar, vector or matrix) the variable belongs to.
    index : int
        Position of the variable inside its group (row-major for matrices).
    start : float or int or bool
        Start value: the parameter default, the initial output, 0 for inputs, the size for the
        structural constants.
    """

    name: str
    value_reference: int
    group: Group
    index: int
    start: float | int | bool

    @property
    def kind(self) -> str:
        """``"real"``, ``"integer"`` or ``"boolean"``."""
        return self.group.kind

    @property
    def causality(self) -> str:
        """``"input"``, ``"output"``, ``"parameter"`` or ``"constant"`` (a structural size)."""
        return self.group.causality


@dataclass(frozen=True, eq=False)
class VariableTable:
    """Every variable of a controller FMU built for ``n`` and ``n_constraints``.

    Attributes
    ----------
    n, n_constraints : int
        Structural sizes (``n_constraints`` resolved: the preset's row count when not given).
    preset : str
        The preset of the parameter defaults.
    groups : tuple of Group
        The variable groups in value-reference order.
    variables : tuple of Variable
        The scalar variables in value-reference order.
    config : ControllerConfig
        The core configuration of the preset; it provides every field the FMU does not expose.
    """

    n: int
    n_constraints: int
    preset: str
    groups: tuple[Group, ...]
    variables: tuple[Variable, ...]
    config: Any

    def model_structure(self) -> dict[int, list[int]]:
        """Output index -> the indices its initial value depends on (:func:`model_structure`)."""
        return model_structure(self.groups)

    def group_range(self, name: str) -> range:
        """The value references of group ``name``."""
        first = 0
        for group in self.groups:
            if group.name == name:
                return range(first, first + group.size)
            first += group.size
        raise KeyError(name)


#: The input groups each output group depends on after initialization (FMI 2.0 §2.2.8,
#: ``InitialUnknowns``). A group not listed depends on every input: u, u1 and u2, whose inputs
#: the configuration chooses (dx with the exact compensator (43), u_excitation in identify
#: mode, q and q_ref at the velocity level). Every output's initial value also depends on the
#: parameters. While stepping no output depends directly on an input: doStep computes them
#: all (``Outputs``: ``dependencies=""``).
INITIAL_INPUTS: dict[str, tuple[str, ...]] = {
    "x_hat": ("x",),  # x̂(0) = x(0)
    "identification_error": ("x",),
    "tracking_error": ("x", "x_ref", "q", "q_ref"),  # velocity level: Δ* = θ̇ − v*(q, q*)
    "dead_zone_active": ("x",),
    "w2_distance": (),
    "w2phi_condition": ("x",),
    "w1": (),
    "w2": (),
}


def model_structure(groups: Sequence[Group]) -> dict[int, list[int]]:
    """Output index -> indices of the knowns its initial value depends on (1-based indices
    into ``ModelVariables``, which lists the groups' variables in order).

    Both controller FMUs declare these outputs with ``dependencies=""`` under ``Outputs`` and
    with these dependencies under ``InitialUnknowns`` (see :data:`INITIAL_INPUTS`).
    """
    flat = [group for group in groups for _ in range(group.size)]

    def knowns(output: Group) -> list[int]:
        inputs = INITIAL_INPUTS.get(output.name)
        return [
            k
            for k, group in enumerate(flat, 1)
            if group.causality == "parameter"
            or (group.causality == "input" and (inputs is None or group.name in inputs))
        ]

    return {k: knowns(group) for k, group in enumerate(flat, 1) if group.causality == "output"}


def _initial_outputs(config: Any, groups: list[Group], defaults: dict[str, list]) -> dict:
    """The core's outputs after initialization with the defaults and all inputs at 0.

    Defaults that cannot initialise (e.g. the velocity preset's constraint rows resized to
    zeros) leave every output at 0.
    """
    try:
        values = {
            g.name: _group_value(g.shape, defaults[g.name])
            for g in groups
            if g.causality == "parameter"
        }
        start_config, _ = configuration(config, values)
        zeros = np.zeros(config.n)
        measurement = _controller.Measurement(**dict.fromkeys(_controller.FLAT_INPUTS, zeros))
        state = _controller.ControllerState.initial(start_config, measurement.x)
        flat = _controller.flat_outputs(
            _controller.initial_output(start_config, state, measurement)
        )
    except Exception:
        return {}
    outputs: dict[str, list] = {}
    position = 0
    for group in groups:
        if group.causality == "output":
            outputs[group.name] = list(flat[position : position + group.size])
            position += group.size
    return outputs


def _group_value(shape: tuple[int, ...], flat: list) -> Any:
    if not shape:
        return flat[0]
    return np.array(flat, dtype=float).reshape(shape)


@functools.cache
def variable_table(
    n: int, n_constraints: int | None = None, preset: str = "paper", compensator: str | None = None
) -> VariableTable:
    """The variable table of a controller FMU (cached per ``n, n_constraints, preset, ...``).

    Parameters
    ----------
    n : int
        Dimension of x (structural).
    n_constraints : int, optional
        Rows of A0, B0 of (77) (structural); default: the preset configuration's rows.
    preset : {"paper", "velocity"}
        Which parameter defaults (:func:`default_configuration`).
    compensator : str, optional
        The velocity preset's compensator (:func:`default_configuration`).

    Returns
    -------
    VariableTable
    """
    config = default_configuration(n, preset, compensator)
    m = config.n_constraints if n_constraints is None else n_constraints
    groups = interface(n, m)
    defaults = parameter_defaults(config, groups)
    outputs = _initial_outputs(config, groups, defaults)
    variables: list[Variable] = []
    for group in groups:
        if group.causality == "parameter":
            starts = defaults[group.name]
        elif group.causality == "output":
            zero = False if group.kind == "boolean" else 0.0
            starts = outputs.get(group.name, [zero] * group.size)
        elif group.causality == "constant":
            starts = [n if group.name == "n" else m]
        else:
            starts = [0.0] * group.size
        for index, (name, start) in enumerate(zip(group.element_names(), starts, strict=True)):
            if group.kind == "boolean":
                start = bool(start)
            elif group.kind == "integer":
                start = int(start)
            else:
                start = float(start)
            variables.append(Variable(name, len(variables), group, index, start))
    if tuple(g.name for g in groups if g.causality == "output") != _controller.FLAT_OUTPUTS:
        raise RuntimeError("the output order differs from the core's flat order")
    if tuple(g.name for g in groups if g.causality == "input") != _controller.FLAT_INPUTS:
        raise RuntimeError("the input order differs from the core's flat order")
    return VariableTable(n, m, preset, tuple(groups), tuple(variables), config)
