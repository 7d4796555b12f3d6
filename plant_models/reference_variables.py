"""The variable table of ``ReferenceTrajectory.fmu``: the reference and excitation signals of
:mod:`cosim.sources` as an FMU (``csrc/reference_fmu.c``), for any number of joints n.

Outputs ``theta[i]``, ``dtheta[i]``, ``ddtheta[i]`` (the names of the ``reference`` and
``joint_trajectory`` sources, so a scenario's wiring serves either) and ``value[i]`` (the
``sine`` source's). Parameters: ``shape`` (0 = the paper's reference (36), 1 = a joint
trajectory), then each shape's settings under the sources' names (the joint trajectory's with a
``joint_`` prefix, the excitation's with ``sine_``). Value references are 0, 1, … in table
order; the Integer ``shape`` is 1000.
"""

from __future__ import annotations

from plant_models.variables import Variable

__all__ = ["reference_variables"]

#: (name, unit, description, start, rule) of the paper's reference (36): cosim.sources.Reference.
_PAPER = (
    ("theta1", "rad", "shape 0: the constant θ1* of joint 1 (paper: 3 rad)", 3.0, "finite"),
    ("amplitude", "rad", "shape 0: amplitude of the square wave θ*_i of joints 2..n", 1.0,
     "finite"),
    ("period", "s", "shape 0: period of the square wave (starts at offset + amplitude)", 100.0,
     "positive"),
    ("transition", "s", "shape 0: duration of a smoothed switch (quintic; 0 = ideal square "
     "wave with zero derivatives; < period/2)", 0.0, "nonnegative"),
    ("offset", "rad", "shape 0: mean value of the square wave", 0.0, "finite"),
)  # fmt: skip
#: Per-joint settings (name, unit, description, start): joint_trajectory, then sine.
_JOINT = (
    ("joint_centre", "rad", "shape 1: centre of θ*_{i}", 0.0),
    ("joint_amplitude", "rad", "shape 1: amplitude of θ*_{i} around its centre", 0.5),
    ("joint_omega", "1/s", "shape 1: angular frequency of θ*_{i}", 0.5),
    ("joint_phase", "rad", "shape 1: phase of θ*_{i}", 0.0),
)
_SINE = (
    ("sine_amplitude", "N.m", "excitation value[{i}]: amplitude (paper: τ1 = 7 sin t)", None),
    ("sine_omega", "1/s", "excitation value[{i}]: angular frequency", 1.0),
    ("sine_phase", "rad", "excitation value[{i}]: phase", 0.0),
    ("sine_offset", "N.m", "excitation value[{i}]: offset", 0.0),
)
_SETTINGS = ("shape", *(p[0] for p in _PAPER), *(j[0] for j in _JOINT), "joint_ramp",
             *(s[0] for s in _SINE))  # fmt: skip


def reference_variables(n: int) -> tuple[Variable, ...]:
    """Every variable of the reference FMU for ``n`` joints, in value-reference order."""
    table: list[Variable] = []

    def real(name: str, causality: str, unit: str | None, text: str, **kw: object) -> None:
        table.append(Variable(name, len(table), "Real", causality, unit, text, **kw))  # type: ignore[arg-type]

    outputs = (
        ("theta", "rad", "reference θ*_{i}"),
        ("dtheta", "rad/s", "reference rate dθ*_{i}/dt"),
        ("ddtheta", "rad/s2", "reference acceleration d²θ*_{i}/dt²"),
        ("value", "N.m", "excitation value[{i}]: a torque for the identification experiment"),
    )
    for name, unit, text in outputs:
        for i in range(1, n + 1):
            real(f"{name}[{i}]", "output", unit, text.format(i=i), start=None,
                 field=f"y_{name}[{i - 1}]", depends=_SETTINGS)  # fmt: skip
    for name, unit, text, start, rule in _PAPER:
        real(name, "parameter", unit, text, start=start, field=name, rule=rule)
    for name, unit, text, start in _JOINT:
        for i in range(1, n + 1):
            real(f"{name}[{i}]", "parameter", unit, text.format(i=i), start=start,
                 field=f"{name}[{i - 1}]", rule="finite")  # fmt: skip
    real("joint_ramp", "parameter", "s", "shape 1: duration of the quintic ramp-in of the "
         "amplitudes (0 = none)", start=2.0, field="joint_ramp", rule="nonnegative")  # fmt: skip
    for name, unit, text, start in _SINE:
        for i in range(1, n + 1):
            value = (7.0 if i == 1 else 0.0) if start is None else start
            real(f"{name}[{i}]", "parameter", unit, text.format(i=i), start=value,
                 field=f"{name}[{i - 1}]", rule="finite")  # fmt: skip
    shape_text = "0 = the paper's reference (36), 1 = a joint trajectory"
    table.append(Variable("shape", 1000, "Integer", "parameter", None, shape_text, 0, "shape"))
    return tuple(table)
