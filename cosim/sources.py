"""Signal sources: inputs that no FMU drives (references and excitation signals).

A source is a small object with named scalar outputs (``names``) evaluated at a time ``t`` by
:meth:`Source.values`. The master evaluates every source once per communication step, at the
communication point ``t_k`` where the step starts, and routes the values to the FMU inputs like
any FMU output. The sources of the paper's Section 4 are:

- :class:`Reference` -- the tracking reference x* of (36): θ1* = 3 rad, θ2* a square wave
  (the paper gives neither amplitude nor period; defaults ±1 rad, period 100 s, starting at +1),
  with its first and second time derivatives (ϕ(x*, t) = ẋ* of (39) at position level; θ̇* and
  θ̈* at velocity level). ``transition > 0`` replaces each jump by a quintic smooth step of that
  duration, so that θ̇* and θ̈* exist (the velocity-level controller differentiates them).
- :class:`JointTrajectory` -- a smooth joint-space reference for an arm of any n (every joint
  moving about its centre, started from rest), with exact derivatives.
- :class:`Sine` -- the identification input τ1 = 7 sin t, τ2 = 0 of Section 4.
- :class:`Constant` -- constant values.

The reference-trajectory FMU (``ReferenceTrajectory.fmu``, built by ``build_fmu.py``) computes
every one of them with the same expressions, bit for bit (a constant as a sine of zero
amplitude): :meth:`Source.fmu_parameters` gives the
FMU parameters that reproduce a source, so a scenario can use either (the FMU makes the whole
experiment an FMI system that runs in any tool).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from .errors import ScenarioError


class Source:
    """Base class of the signal sources.

    Subclasses set ``kind`` (the ``type`` key of a scenario file), implement :attr:`names` and
    :meth:`values`, and list their settings as dataclass fields.
    """

    kind: ClassVar[str] = ""

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the scalar outputs, FMI structured style (``theta[1]``)."""
        raise NotImplementedError

    def values(self, t: float) -> tuple[float, ...]:
        """Output values at time ``t``, in the order of :attr:`names`."""
        raise NotImplementedError

    def fmu_parameters(self) -> dict[str, Any]:
        """The parameters of the reference-trajectory FMU that reproduce this source.

        Raises
        ------
        ScenarioError
            For a source the FMU does not provide.
        """
        raise ScenarioError("type", f"the reference-trajectory FMU has no {self.kind} source")

    def settings(self) -> dict[str, Any]:
        """JSON-safe settings (the scenario keys) for the result metadata."""
        out: dict[str, Any] = {"type": self.kind}
        for name in self.__dataclass_fields__:  # type: ignore[attr-defined]
            value = getattr(self, name)
            out[name] = list(value) if isinstance(value, tuple) else value
        return out


def _smooth_step(s: float) -> tuple[float, float, float]:
    """Quintic smooth step ``10s³ − 15s⁴ + 6s⁵`` on [0, 1] and its first two derivatives."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    s2 = s * s
    return (
        s2 * s * (10.0 - 15.0 * s + 6.0 * s2),
        30.0 * s2 * (1.0 - 2.0 * s + s2),
        60.0 * s * (1.0 - 3.0 * s + 2.0 * s2),
    )


def square_wave(
    t: float, amplitude: float, period: float, transition: float = 0.0, offset: float = 0.0
) -> tuple[float, float, float]:
    """Square wave starting at ``offset + amplitude`` and its first two derivatives.

    The wave is ``offset + amplitude`` on ``[0, period/2)`` and ``offset − amplitude`` on
    ``[period/2, period)``, repeated. With ``transition > 0`` every switch starts at the switching
    instant and follows a quintic smooth step lasting ``transition`` seconds (continuous first
    and second derivatives); with ``transition = 0`` the derivatives are taken as zero.

    Parameters
    ----------
    t : float
        Time in s.
    amplitude, period, transition, offset : float
        Amplitude (rad), period (s), duration of a smoothed switch (s, < period/2), mean value.

    Returns
    -------
    tuple of float
        Value, first and second time derivative.
    """
    half = 0.5 * period
    k = math.floor(t / half)
    local = t - k * half
    sign = 1.0 if k % 2 == 0 else -1.0
    if transition <= 0.0 or k == 0 or local >= transition:
        return offset + sign * amplitude, 0.0, 0.0
    # smoothing from -sign to +sign over [k*half, k*half + transition]
    s, ds, dds = _smooth_step(local / transition)
    jump = 2.0 * amplitude * sign
    return (
        offset - sign * amplitude + jump * s,
        jump * ds / transition,
        jump * dds / (transition * transition),
    )


def _vector(name: str, value: Any, n: int) -> tuple[float, ...]:
    """A tuple of ``n`` floats from a scalar or a sequence of length ``n``."""
    if isinstance(value, bool):
        raise ScenarioError(name, f"must be a number or a list of {n} numbers, got {value!r}")
    if isinstance(value, int | float):
        return (float(value),) * n
    if (
        isinstance(value, Sequence)
        and not isinstance(value, str)
        and len(value) == n
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        return tuple(float(v) for v in value)
    raise ScenarioError(name, f"must be a number or a list of {n} numbers, got {value!r}")


@dataclass(frozen=True)
class Reference(Source):
    """The paper's reference: θ1* constant, θ2* a square wave, with derivatives (Section 4).

    Outputs ``theta[1]``, ``theta[2]`` (rad), ``dtheta[1]``, ``dtheta[2]`` (rad/s),
    ``ddtheta[1]``, ``ddtheta[2]`` (rad/s²).

    Parameters
    ----------
    theta1 : float
        Constant θ1* (paper: 3 rad).
    amplitude, period : float
        Square wave θ2* (not given in the paper; defaults ±1 rad, 100 s), starting at +amplitude.
    transition : float
        Duration in s of a smoothed switch (0 = ideal square wave with zero derivatives).
    offset : float
        Mean value of θ2*.
    """

    kind: ClassVar[str] = "reference"
    theta1: float = 3.0
    amplitude: float = 1.0
    period: float = 100.0
    transition: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("theta1", "amplitude", "period", "transition", "offset"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ScenarioError(name, f"must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ScenarioError(name, f"must be finite, got {value!r}")
        if self.period <= 0.0:
            raise ScenarioError("period", f"must be > 0, got {self.period!r}")
        if not 0.0 <= self.transition < 0.5 * self.period:
            raise ScenarioError("transition", "must be in [0, period/2)")

    @property
    def names(self) -> tuple[str, ...]:
        return ("theta[1]", "theta[2]", "dtheta[1]", "dtheta[2]", "ddtheta[1]", "ddtheta[2]")

    def values(self, t: float) -> tuple[float, ...]:
        v, dv, ddv = square_wave(t, self.amplitude, self.period, self.transition, self.offset)
        return (self.theta1, v, 0.0, dv, 0.0, ddv)

    def fmu_parameters(self) -> dict[str, Any]:
        names = ("theta1", "amplitude", "period", "transition", "offset")
        return {"shape": 0} | {name: float(getattr(self, name)) for name in names}


@dataclass(frozen=True)
class JointTrajectory(Source):
    """Joint i follows ``θ*_i = centre_i + s(t/ramp)·amplitude_i·sin(omega_i t + phase_i)``.

    ``s`` is the quintic smooth step (0 → 1 over ``ramp`` seconds; ``ramp = 0``: 1 from the
    start), so the reference starts at the centre at rest when ``ramp > 0``. Outputs, as
    :class:`Reference` (so the same wiring serves any arm): ``theta[1..n]``, ``dtheta[1..n]``,
    ``ddtheta[1..n]``, with the exact first and second derivatives.
    """

    kind: ClassVar[str] = "joint_trajectory"
    centre: tuple[float, ...] = (0.0, 0.0)
    amplitude: tuple[float, ...] | float = 0.5
    omega: tuple[float, ...] | float = 0.5
    phase: tuple[float, ...] | float = 0.0
    ramp: float = 2.0

    def __post_init__(self) -> None:
        centre = self.centre
        n = 1 if isinstance(centre, int | float) else len(centre)
        if n == 0:
            raise ScenarioError("centre", "must not be empty")
        for name in ("centre", "amplitude", "omega", "phase"):
            values = _vector(name, getattr(self, name), n)
            if not all(math.isfinite(v) for v in values):
                raise ScenarioError(name, f"must be finite, got {list(values)!r}")
            object.__setattr__(self, name, values)
        if isinstance(self.ramp, bool) or not isinstance(self.ramp, int | float):
            raise ScenarioError("ramp", f"must be a number, got {self.ramp!r}")
        if not (math.isfinite(self.ramp) and self.ramp >= 0.0):
            raise ScenarioError("ramp", f"must be finite and >= 0, got {self.ramp!r}")

    @property
    def names(self) -> tuple[str, ...]:
        n = len(self.centre)
        return tuple(
            f"{base}[{i + 1}]" for base in ("theta", "dtheta", "ddtheta") for i in range(n)
        )

    def values(self, t: float) -> tuple[float, ...]:
        if self.ramp > 0.0:
            s, ds, dds = _smooth_step(t / self.ramp)
            ds, dds = ds / self.ramp, dds / (self.ramp * self.ramp)
        else:
            s, ds, dds = 1.0, 0.0, 0.0
        theta, dtheta, ddtheta = [], [], []
        for c, a, w, p in zip(self.centre, self.amplitude, self.omega, self.phase, strict=True):  # type: ignore[arg-type]
            wave, dwave = a * math.sin(w * t + p), a * w * math.cos(w * t + p)
            theta.append(c + s * wave)
            dtheta.append(ds * wave + s * dwave)
            ddtheta.append(dds * wave + 2.0 * ds * dwave - s * w * w * wave)
        return (*theta, *dtheta, *ddtheta)

    def fmu_parameters(self) -> dict[str, Any]:
        names = ("centre", "amplitude", "omega", "phase")
        return {"shape": 1, "joint_ramp": float(self.ramp)} | {
            f"joint_{name}": list(getattr(self, name)) for name in names
        }


@dataclass(frozen=True)
class Sine(Source):
    """Sinusoids ``value[i] = amplitude[i]·sin(omega[i]·t + phase[i]) + offset[i]``.

    The paper's identification input is ``amplitude = [7, 0]``, ``omega = 1`` (τ1 = 7 sin t,
    τ2 = 0). Outputs ``value[1..n]``.
    """

    kind: ClassVar[str] = "sine"
    amplitude: tuple[float, ...] = (7.0, 0.0)
    omega: tuple[float, ...] | float = 1.0
    phase: tuple[float, ...] | float = 0.0
    offset: tuple[float, ...] | float = 0.0

    def __post_init__(self) -> None:
        amplitude = self.amplitude
        n = 1 if isinstance(amplitude, int | float) else len(amplitude)
        if n == 0:
            raise ScenarioError("amplitude", "must not be empty")
        for name in ("amplitude", "omega", "phase", "offset"):
            object.__setattr__(self, name, _vector(name, getattr(self, name), n))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"value[{i + 1}]" for i in range(len(self.amplitude)))

    def values(self, t: float) -> tuple[float, ...]:
        sin = math.sin
        return tuple(
            a * sin(w * t + p) + c
            for a, w, p, c in zip(self.amplitude, self.omega, self.phase, self.offset, strict=True)  # type: ignore[arg-type]
        )

    def fmu_parameters(self) -> dict[str, Any]:
        names = ("amplitude", "omega", "phase", "offset")
        return {f"sine_{name}": list(getattr(self, name)) for name in names}


@dataclass(frozen=True)
class Constant(Source):
    """Constant values; outputs ``value[1..n]``."""

    kind: ClassVar[str] = "constant"
    value: tuple[float, ...] = field(default=(0.0,))

    def __post_init__(self) -> None:
        value = self.value
        n = 1 if isinstance(value, int | float) else len(value)
        object.__setattr__(self, "value", _vector("value", value, n))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"value[{i + 1}]" for i in range(len(self.value)))

    def values(self, t: float) -> tuple[float, ...]:
        return self.value

    def fmu_parameters(self) -> dict[str, Any]:
        # the excitation with zero amplitude: 0 · sin(0) + value = value exactly
        zeros = [0.0] * len(self.value)
        return {
            "sine_amplitude": zeros,
            "sine_omega": zeros,
            "sine_phase": zeros,
            "sine_offset": list(self.value),
        }


SOURCE_TYPES: dict[str, type[Source]] = {
    cls.kind: cls for cls in (Reference, JointTrajectory, Sine, Constant)
}


def make_source(settings: Mapping[str, Any], where: str = "source") -> Source:
    """Build a source from a scenario table such as ``{type = "sine", amplitude = [7, 0]}``.

    Parameters
    ----------
    settings : mapping
        The ``type`` key names the source class; the other keys are its fields.
    where : str
        Dotted location used in error messages (e.g. ``sources.reference``).

    Raises
    ------
    ScenarioError
        Unknown type or key, or a bad value; the message names ``where.key``.
    """
    kind = settings.get("type")
    if kind not in SOURCE_TYPES:
        raise ScenarioError(f"{where}.type", f"must be one of {sorted(SOURCE_TYPES)}, got {kind!r}")
    cls = SOURCE_TYPES[kind]
    known = set(cls.__dataclass_fields__)  # type: ignore[attr-defined]
    kwargs = {}
    for key, value in settings.items():
        if key == "type":
            continue
        if key not in known:
            raise ScenarioError(f"{where}.{key}", f"unknown key for a {kind} source")
        kwargs[key] = tuple(value) if isinstance(value, list) else value
    try:
        return cls(**kwargs)
    except ScenarioError as error:
        raise ScenarioError(f"{where}.{error.field}", error.reason) from None
