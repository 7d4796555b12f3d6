"""The plant FMU's variable table: one definition for modelDescription.xml and the C code.

:func:`plant_models.build.build_plant_fmu` writes ``modelDescription.xml`` and the generated C
header ``twolinkrobot_variables.h`` (value reference → field of ``ModelData`` and admissibility
rule) from :data:`VARIABLES`, so names, value references, start values and input checks cannot
drift apart between the XML, the C code and :class:`~plant_models.parameters.RobotParameters`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from plant_models.parameters import PAIR_FIELDS, RobotParameters, rule_of


@dataclass(frozen=True)
class Variable:
    """One FMI 2.0 scalar variable of ``TwoLinkRobot.fmu``.

    Attributes
    ----------
    name : str
        Structured FMI name, e.g. ``"m[1]"``.
    value_reference : int
        Value reference (Reals are numbered 0, 1, … in table order; the Integer seed is 100).
    type : {"Real", "Integer"}
    causality : {"output", "input", "parameter"}
    unit : str or None
        Unit name from :data:`UNITS`.
    description : str
    start : float or int or None
        Start value (None for calculated outputs).
    field : str
        C member of ``ModelData`` holding the value, e.g. ``"m[0]"``.
    rule : str
        Admissibility rule (``plant_models.parameters.RULES``), ``"any"`` for outputs and inputs.
    depends : tuple of str
        Base names of the knowns an initial unknown depends on (outputs only).
    """

    name: str
    value_reference: int
    type: str
    causality: str
    unit: str | None
    description: str
    start: float | int | None
    field: str
    rule: str = "any"
    depends: tuple[str, ...] = ()


#: Unit definitions: name → SI base-unit exponents (FMI 2.0 ``<BaseUnit>`` attributes).
UNITS: dict[str, dict[str, int]] = {
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "J": {"kg": 1, "m": 2, "s": -2},
    "kg": {"kg": 1},
    "m": {"m": 1},
    "m/s2": {"m": 1, "s": -2},
    "s": {"s": 1},
}

_PARAMETER_INFO: dict[str, tuple[str | None, str]] = {
    "m": ("kg", "mass of link {i} (solid cylinder)"),
    "l": ("m", "length of link {i}; centre of mass at l/2"),
    "r": ("m", "radius of link {i}; inertia m(3r^2 + l^2)/12 about the centre of mass"),
    "v": ("N.m.s/rad", "viscous friction coefficient of joint {i}: v*dtheta"),
    "k": ("N.m", "Coulomb friction of joint {i}: k*tanh(dtheta/eps)"),
    "eps": ("rad/s", "smoothing velocity of the Coulomb friction tanh(dtheta/eps)"),
    "g": ("m/s2", "gravitational acceleration along -y"),
    "theta0": ("rad", "initial angle of joint {i} (theta1 from horizontal, theta2 relative)"),
    "dtheta0": ("rad/s", "initial rate of joint {i}"),
    "t_change": ("s", "time of the robot change (masses, lengths, friction -> disturbance)"),
    "m_after": ("kg", "mass of link {i} for t >= t_change"),
    "l_after": ("m", "length of link {i} for t >= t_change"),
    "D": ("N.m", "amplitude of the disturbance D*sin(pi*t/3) on each joint for t >= t_change"),
    "h_internal": ("s", "internal fixed RK4 step; the last sub-step is shortened"),
    "torque_limit": ("N.m", "actuator limit |tau_i| <= torque_limit; 0 or inf = no limit"),
    "noise_std": (
        None,
        "std of Gaussian noise added to theta, dtheta, ddtheta; unit: that of each output "
        "(rad, rad/s, rad/s2)",
    ),
    "noise_seed": (None, "seed of the sensor-noise generator (SplitMix64)"),
}

_DYNAMICS = ("m", "l", "r", "v", "k", "eps", "g", "t_change", "m_after", "l_after", "D")
_NOISE = ("noise_std", "noise_seed")


def _build_table() -> tuple[Variable, ...]:
    table: list[Variable] = []

    def real(name: str, causality: str, unit: str | None, description: str, **kw: object) -> None:
        table.append(Variable(name, len(table), "Real", causality, unit, description, **kw))  # type: ignore[arg-type]

    joint_outputs = (  # (name, unit, description of joint i, initial-unknown dependencies)
        ("theta", "rad", "angle of joint {i}", ("theta0", *_NOISE)),
        ("dtheta", "rad/s", "rate of joint {i}", ("dtheta0", *_NOISE)),
        (
            "ddtheta",
            "rad/s2",
            "acceleration of joint {i} under the current torque (direct feedthrough of tau)",
            ("tau", "theta0", "dtheta0", *_DYNAMICS, "torque_limit", *_NOISE),
        ),
    )
    for name, unit, description, depends in joint_outputs:
        for i in (1, 2):
            real(
                f"{name}[{i}]",
                "output",
                unit,
                description.format(i=i),
                start=None,
                field=f"y_{name}[{i - 1}]",
                depends=depends,
            )
    real(
        "energy",
        "output",
        "J",
        "kinetic + potential energy (zero potential: links horizontal)",
        start=None,
        field="y_energy",
        depends=("theta0", "dtheta0", "m", "l", "r", "g", "t_change", "m_after", "l_after"),
    )
    for i in (1, 2):
        real(
            f"tau[{i}]",
            "input",
            "N.m",
            f"torque applied at joint {i} (accelerates the joint)",
            start=0.0,
            field=f"tau[{i - 1}]",
        )
    defaults = RobotParameters()
    for f in fields(RobotParameters):
        if f.name == "noise_seed":
            continue
        unit, text = _PARAMETER_INFO[f.name]
        value = getattr(defaults, f.name)
        if f.name in PAIR_FIELDS:
            for i in (1, 2):
                name = f"{f.name}[{i}]"
                real(
                    name,
                    "parameter",
                    unit,
                    text.format(i=i),
                    start=value[i - 1],
                    field=f"{f.name}[{i - 1}]",
                    rule=rule_of(name),
                )
        else:
            real(f.name, "parameter", unit, text, start=value, field=f.name, rule=rule_of(f.name))
    table.append(
        Variable(
            "noise_seed",
            100,
            "Integer",
            "parameter",
            None,
            _PARAMETER_INFO["noise_seed"][1],
            start=defaults.noise_seed,
            field="noise_seed",
        )
    )
    return tuple(table)


#: Every variable of the FMU, in modelDescription order.
VARIABLES: tuple[Variable, ...] = _build_table()

#: Value references by name (convenient in tests and masters).
VR: dict[str, int] = {v.name: v.value_reference for v in VARIABLES}


def base_name(name: str) -> str:
    """``"m[1]"`` → ``"m"``."""
    return name.split("[")[0]
