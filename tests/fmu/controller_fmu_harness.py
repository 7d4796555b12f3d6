"""Test harness for ``NeuroController.fmu``: an fmpy instance with captured log messages and a
closed loop with the Python twin of the two-link robot (:mod:`plant_models.dynamics`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

STATUS_NAMES = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal"}


@dataclass
class LogRecord:
    status: str
    category: str
    message: str


@dataclass
class Unpacked:
    """An extracted FMU and its model description (extract once, instantiate many times)."""

    path: Path
    directory: str
    md: object
    vr: dict[str, int] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)

    @classmethod
    def of(cls, fmu: Path, directory: Path | None = None) -> Unpacked:
        md = read_model_description(str(fmu))
        unzipped = extract(str(fmu), unzipdir=None if directory is None else str(directory))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        types = {v.name: v.type for v in md.modelVariables}
        return cls(Path(fmu), unzipped, md, vr, types)

    def names(self, causality: str) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == causality]


class Controller:
    """One fmpy instance of the controller FMU with its own log."""

    def __init__(self, unpacked: Unpacked, name: str = "controller", logging: bool = True):
        self.u = unpacked
        self.log: list[LogRecord] = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.slave = FMU2Slave(
            guid=unpacked.md.guid,
            unzipDirectory=unpacked.directory,
            modelIdentifier=unpacked.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging)
        self.time = 0.0

    def _logger(self, env, instance, status, category, message) -> None:
        self.log.append(
            LogRecord(STATUS_NAMES.get(status, str(status)), category.decode(), message.decode())
        )

    def errors(self) -> list[str]:
        return [r.message for r in self.log if r.status == "error"]

    # -- values ---------------------------------------------------------------------------

    @staticmethod
    def status(function: Callable, *args) -> int:
        """Call an fmpy method; return the FMI status instead of raising for a non-OK one."""
        try:
            function(*args)
        except FMICallException as error:
            return error.status
        return 0

    def set(self, values: Mapping[str, float | int | bool]) -> int:
        """Set variables by name; a scalar for a vector group (``torque_limit``) sets every
        element, as in scenario files."""
        by_type: dict[str, tuple[list[int], list]] = {}
        for name, value in self._elements(values):
            refs, vals = by_type.setdefault(self.u.types[name], ([], []))
            refs.append(self.u.vr[name])
            vals.append(value)
        statuses = [
            self.status(getattr(self.slave, f"set{kind}"), refs, vals)
            for kind, (refs, vals) in by_type.items()
        ]
        return max(statuses, default=0)

    def _elements(self, values: Mapping[str, float | int | bool]) -> list[tuple[str, object]]:
        out = []
        for name, value in values.items():
            elements = (
                [name]
                if name in self.u.vr
                else [v for v in self.u.vr if v.startswith(f"{name}[") and "," not in v]
            )
            out += [(element, value) for element in elements or [name]]
        return out

    def set_vector(self, name: str, values) -> None:
        self.set({f"{name}[{i + 1}]": float(v) for i, v in enumerate(values)})

    def get(self, names: list[str]) -> list:
        out = []
        for name in names:
            kind = self.u.types[name]
            value = getattr(self.slave, f"get{kind}")([self.u.vr[name]])[0]
            out.append(bool(value) if kind == "Boolean" else value)
        return out

    def vector(self, name: str, n: int = 2) -> np.ndarray:
        return np.array(self.slave.getReal([self.u.vr[f"{name}[{i + 1}]"] for i in range(n)]))

    def outputs(self) -> list:
        return self.get(self.u.names("output"))

    # -- life cycle -----------------------------------------------------------------------

    def initialize(self, parameters: Mapping | None = None, inputs: Mapping | None = None) -> int:
        """Set up, set parameters and inputs, initialize; the status of exitInitializationMode."""
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        if parameters:
            self.set(parameters)
        if inputs:
            self.set(inputs)
        self.time = 0.0
        return self.status(self.slave.exitInitializationMode)

    def step(self, h: float) -> int:
        """doStep; returns the FMI status (0 = ok) instead of raising."""
        status = self.status(self.slave.doStep, self.time, h)
        if status == 0:
            self.time += h
        return status

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


@contextmanager
def controller(unpacked: Unpacked, **kwargs) -> Iterator[Controller]:
    c = Controller(unpacked, **kwargs)
    try:
        yield c
    finally:
        c.free()


# ----------------------------------------------------------------------------------------
# closed loop with the Python twin of the robot
# ----------------------------------------------------------------------------------------


def open_loop_inputs(t: float) -> dict[str, float]:
    """Prescribed smooth measurements (no plant): enough to exercise every output."""
    return {
        "x[1]": 0.5 + math.sin(t),
        "x[2]": 0.2 * math.cos(2.0 * t),
        "dx[1]": math.cos(t),
        "dx[2]": -0.4 * math.sin(2.0 * t),
        "x_ref[1]": 1.0,
        "x_ref[2]": 0.5,
        "u_excitation[1]": 7.0 * math.sin(t),
        "u_excitation[2]": 0.0,
    }


def square_wave(t: float, period: float = 20.0) -> float:
    return 1.0 if (t % period) < period / 2 else -1.0


def reference(t: float) -> tuple[list[float], list[float]]:
    """θ* = (3, square wave) of Section 4, θ̇* = 0."""
    return [3.0, square_wave(t)], [0.0, 0.0]


class RobotLoop:
    """Gauss–Seidel loop: controller.doStep(t) with θ(t), then the robot over [t, t + h]."""

    def __init__(self, ctrl: Controller, h: float = 0.01, identify: bool = False):
        from plant_models.dynamics import advance, forward_dynamics
        from plant_models.parameters import RobotParameters

        self.ctrl = ctrl
        self.h = h
        self.identify = identify
        self.params = RobotParameters()
        self._advance = advance
        self._accel = forward_dynamics
        self.state = np.zeros(4)
        self.t = 0.0

    def inputs(self) -> dict[str, float]:
        theta, dtheta = self.state[:2], self.state[2:]
        x_ref, dx_ref = reference(self.t)
        values = {}
        for i in range(2):
            values[f"x[{i + 1}]"] = float(theta[i])
            values[f"dx[{i + 1}]"] = float(dtheta[i])
            values[f"x_ref[{i + 1}]"] = x_ref[i]
            values[f"dx_ref[{i + 1}]"] = dx_ref[i]
            values[f"u_excitation[{i + 1}]"] = 7.0 * math.sin(self.t) if i == 0 else 0.0
        return values

    def run_until(self, t_end: float, record: Callable[[], list] | None = None) -> list[list]:
        rows = []
        while self.t < t_end - 1e-9:
            self.ctrl.set(self.inputs())
            status = self.ctrl.step(self.h)
            if status != 0:
                raise RuntimeError(f"doStep status {status} at t = {self.t}: {self.ctrl.errors()}")
            tau = self.ctrl.vector("u")
            self.state = self._advance(self.state, tau, self.t, self.h, self.params)
            self.t = self.ctrl.time
            if record is not None:
                rows.append(record())
        return rows
