"""The variable table of a serial-arm plant FMU, from the :class:`~plant_models.urdf.SerialChain`.

The same names as ``TwoLinkRobot.fmu`` where the meaning is the same (``theta[i]``,
``dtheta[i]``, ``ddtheta[i]``, ``tau[i]``, ``theta0[i]``, ``dtheta0[i]``, ``t_change``, ``D``,
``h_internal``, ``torque_limit[i]``, ``energy``), so every scenario's wiring serves any arm; the
chain's kinematic and inertial data are parameters with the URDF's numbers as start values, so
a user can change the payload, the friction or a link in any FMI tool. Value references are 0,
1, … in table order.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from plant_models.urdf import SerialChain
from plant_models.variables import Variable

__all__ = ["DEFAULTS", "arm_variables", "baseline_variables"]

#: Plant settings that the URDF does not give (all FMU parameters).
DEFAULTS = {
    "friction_smoothing": 0.05,  # ε of tanh(q̇/ε), as TwoLinkRobot
    "g": 9.81,
    "t_change": math.inf,  # no change unless a scenario sets one
    "D": 0.0,
    "h_internal": 1e-3,
    "payload_mass": 0.0,
    "payload_mass_after": 0.0,
}

_XYZ = ("x", "y", "z")
#: Base names of the parameters each output's initial value depends on (ModelStructure).
_CHAIN = ("joint_xyz", "joint_rpy", "axis", "mass", "com", "inertia", "g", "t_change",
          "payload_mass", "payload_com", "payload_mass_after", "payload_com_after")  # fmt: skip
_ENERGY = ("theta0", "dtheta0", *_CHAIN)
_ACCELERATION = ("tau", *_ENERGY, "torque_limit", "damping", "friction", "friction_smoothing",
                 "D")  # fmt: skip
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def arm_variables(chain: SerialChain) -> tuple[Variable, ...]:
    """Every variable of the arm's FMU, in value-reference order."""
    n = chain.n
    table: list[Variable] = []
    joint = [f"{i + 1} ({name})" for i, name in enumerate(chain.joint_names)]

    def real(name: str, causality: str, unit: str | None, text: str, **kw: object) -> None:
        table.append(Variable(name, len(table), "Real", causality, unit, text, **kw))  # type: ignore[arg-type]

    joint_outputs = (  # (name, unit, description, initial-unknown dependencies)
        ("theta", "rad", "angle of joint {i}", ("theta0",)),
        ("dtheta", "rad/s", "rate of joint {i}", ("dtheta0",)),
        ("ddtheta", "rad/s2", "acceleration of joint {i} under the current torque", _ACCELERATION),
    )
    for name, unit, text, depends in joint_outputs:
        for i in range(n):
            real(f"{name}[{i + 1}]", "output", unit, text.format(i=joint[i]),
                 start=None, field=f"y_{name}[{i}]", depends=depends)  # fmt: skip
    real("energy", "output", "J", "kinetic + potential energy (zero potential at the base's z = 0)",
         start=None, field="y_energy", depends=_ENERGY)  # fmt: skip
    for i in range(n):
        real(f"tau[{i + 1}]", "input", "N.m", f"torque applied at joint {joint[i]}",
             start=0.0, field=f"tau[{i}]")  # fmt: skip

    def parameter(name: str, unit: str | None, text: str, start: float, field: str, rule: str):
        real(name, "parameter", unit, text, start=float(start), field=field, rule=rule)

    effort = np.where(np.isfinite(chain.effort), chain.effort, 0.0)
    _chain_parameters(chain, parameter, _per_joint_scalars(chain, effort, np.zeros(n)))
    for name, unit, text, rule in _SCALARS:
        parameter(name, unit, text, DEFAULTS[name], name, rule)
    for suffix, when in (("", "before t_change"), ("_after", "from t_change on")):
        mass = f"payload_mass{suffix}"
        parameter(mass, "kg", f"point mass held by the last link {when}", DEFAULTS[mass], mass,
                  "nonnegative")  # fmt: skip
        for k, axis in enumerate(_XYZ):
            parameter(f"payload_com{suffix}[{k + 1}]", "m",
                      f"position {axis} of the payload in the last link's frame {when}", 0.0,
                      f"payload_com{suffix}[{k}]", "finite")  # fmt: skip
    return tuple(table)


def _chain_parameters(chain: SerialChain, parameter: Callable[..., None], per_joint) -> None:
    """The one-per-joint parameters ``per_joint`` (rows of :func:`_per_joint_scalars`), then
    the chain's vectors (:func:`_per_joint_vectors`), through ``parameter``."""
    n = chain.n
    joint = [f"{i + 1} ({name})" for i, name in enumerate(chain.joint_names)]
    for name, unit, text, values, rule in per_joint:
        for i in range(n):
            parameter(f"{name}[{i + 1}]", unit, text.format(i=joint[i]), values[i],
                      f"{name}[{i}]", rule)  # fmt: skip
    for name, entries, unit, text, values, rule in _per_joint_vectors(chain):
        values = np.asarray(values, dtype=float).reshape(n, len(entries))
        for i in range(n):
            for k, entry in enumerate(entries):
                parameter(f"{name}[{i + 1},{k + 1}]", unit, text.format(i=joint[i], k=entry),
                          values[i, k], f"{name}[{len(entries) * i + k}]", rule)  # fmt: skip


def _per_joint_scalars(chain: SerialChain, effort: np.ndarray, zeros: np.ndarray) -> tuple:
    """(FMU name = C member, unit, description, values, rule) of the one-per-joint parameters."""
    return (
        ("theta0", "rad", "initial angle of joint {i}", zeros, "finite"),
        ("dtheta0", "rad/s", "initial rate of joint {i}", zeros, "finite"),
        ("torque_limit", "N.m", "actuator limit of joint {i} (URDF effort); 0 or inf = none",
         effort, "nonnegative_or_inf"),
        ("mass", "kg", "mass of link {i} (fixed-attached links merged)", chain.mass,
         "nonnegative"),
        ("damping", "N.m.s/rad", "viscous friction of joint {i}: damping*dtheta", chain.damping,
         "nonnegative"),
        ("friction", "N.m", "Coulomb friction of joint {i}: friction*tanh(dtheta/eps)",
         chain.friction, "nonnegative"),
    )  # fmt: skip


def _per_joint_vectors(chain: SerialChain) -> tuple:
    """(FMU name = C member, entries, unit, description, values, rule) of the vector ones."""
    return (
        ("joint_xyz", _XYZ, "m", "origin {k} of joint {i} in the previous joint's frame",
         chain.origin_xyz, "finite"),
        ("joint_rpy", ("roll", "pitch", "yaw"), "rad", "origin {k} of joint {i} (URDF rpy)",
         chain.origin_rpy, "finite"),
        ("axis", _XYZ, None, "rotation axis {k} of joint {i} in its frame, dimensionless",
         chain.axis, "finite"),
        ("com", _XYZ, "m", "centre of mass {k} of link {i} in its joint's frame", chain.com,
         "finite"),
        ("inertia", _INERTIA, "kg.m2", "inertia {k} of link {i} about its centre of mass",
         chain.inertia, "finite"),
    )  # fmt: skip


_SCALARS = (  # (name, unit, description, rule)
    ("friction_smoothing", "rad/s", "smoothing velocity eps of the friction tanh(dtheta/eps)",
     "positive"),
    ("g", "m/s2", "gravitational acceleration along -z of the base", "nonnegative"),
    ("t_change", "s", "time of the payload change and the disturbance's start; inf = never",
     "not_nan"),
    ("D", "N.m", "amplitude of the disturbance D*sin(pi*t/3) on every joint for t >= t_change",
     "finite"),
    ("h_internal", "s", "internal fixed RK4 step; the last sub-step is shortened", "positive"),
)  # fmt: skip


def baseline_variables(chain: SerialChain) -> tuple[Variable, ...]:
    """Every variable of the arm's model-based reference controllers (``arm_baseline_fmu.c``).

    Inputs: the measured ``theta[i]``, ``dtheta[i]`` and the reference ``theta_ref[i]``,
    ``dtheta_ref[i]``, ``ddtheta_ref[i]``; output ``tau[i]``; parameters: the nominal chain (as
    the plant's, without payload), ``kp[i]``, ``kd[i]``, ``torque_limit[i]`` and ``law``.
    """
    n = chain.n
    table: list[Variable] = []
    joint = [f"{i + 1} ({name})" for i, name in enumerate(chain.joint_names)]
    inputs = ("theta", "dtheta", "theta_ref", "dtheta_ref", "ddtheta_ref")

    def real(name: str, causality: str, unit: str | None, text: str, **kw: object) -> None:
        table.append(Variable(name, len(table), "Real", causality, unit, text, **kw))  # type: ignore[arg-type]

    gains = ("kp", "kd", "torque_limit", "mass", "damping", "friction", "g", *_CHAIN)
    for i in range(n):
        real(f"tau[{i + 1}]", "output", "N.m", f"torque of joint {joint[i]} (clipped)",
             start=None, field=f"y_tau[{i}]", depends=(*inputs, *gains, "law"))  # fmt: skip
    texts = ("measured angle", "measured rate", "reference angle", "reference rate",
             "reference acceleration")  # fmt: skip
    units = ("rad", "rad/s", "rad", "rad/s", "rad/s2")
    for base, unit, text in zip(inputs, units, texts, strict=True):
        for i in range(n):
            real(f"{base}[{i + 1}]", "input", unit, f"{text} of joint {joint[i]}", start=0.0,
                 field=f"{base}[{i}]")  # fmt: skip
    effort = np.where(np.isfinite(chain.effort), chain.effort, 0.0)

    def parameter(name: str, unit: str | None, text: str, start: float, field: str, rule: str):
        real(name, "parameter", unit, text, start=float(start), field=field, rule=rule)

    kp_text = "proportional gain of joint {i} (computed torque: 1/s2)"
    kd_text = "derivative gain of joint {i} (computed torque: 1/s)"
    shared = _per_joint_scalars(chain, effort, np.zeros(n))
    per_joint = (
        ("kp", "N.m/rad", kp_text, np.full(n, 100.0), "finite"),
        ("kd", "N.m.s/rad", kd_text, np.full(n, 20.0), "finite"),
        *(row for row in shared if row[0] not in ("theta0", "dtheta0")),
    )
    _chain_parameters(chain, parameter, per_joint)
    for name, unit, text, rule in _SCALARS[:2]:  # friction_smoothing, g
        parameter(name, unit, text, DEFAULTS[name], name, rule)
    law_text = "0 = PD with gravity compensation, 1 = computed torque (nominal model)"
    table.append(Variable("law", 1000, "Integer", "parameter", None, law_text, 1, "law"))
    return tuple(table)
