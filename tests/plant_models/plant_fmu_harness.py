"""Thin driver of TwoLinkRobot.fmu through fmpy's FMU2Slave that records the FMU's log."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
from fmpy import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from plant_models.parameters import RobotParameters
from plant_models.variables import VR

OUTPUTS = ("theta[1]", "theta[2]", "dtheta[1]", "dtheta[2]", "ddtheta[1]", "ddtheta[2]", "energy")
OUTPUT_VRS = [VR[name] for name in OUTPUTS]
TAU_VRS = [VR["tau[1]"], VR["tau[2]"]]
STATUS_ERROR = 3


class Plant:
    """One instance of the plant FMU; ``messages`` collects ``(status, text)`` log entries."""

    def __init__(
        self,
        unzip_dir: Path,
        guid: str,
        name: str = "plant",
        messages: list[tuple[int, str]] | None = None,
    ) -> None:
        self.messages: list[tuple[int, str]] = [] if messages is None else messages
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.slave = FMU2Slave(
            guid=guid, unzipDirectory=str(unzip_dir), modelIdentifier="TwoLinkRobot",
            instanceName=name,
        )  # fmt: skip
        self.slave.instantiate(callbacks=self._callbacks)

    def _log(self, env: object, instance: bytes, status: int, category: bytes, text: bytes) -> None:
        self.messages.append((status, text.decode()))

    def errors(self) -> list[str]:
        """Texts of the error messages logged so far."""
        return [text for status, text in self.messages if status >= STATUS_ERROR]

    def initialize(
        self,
        params: RobotParameters | Mapping[str, float] | None = None,
        start_time: float = 0.0,
        tau: Sequence[float] = (0.0, 0.0),
    ) -> np.ndarray:
        """Reset, set the parameters and τ, initialize; returns the outputs at ``start_time``."""
        self.slave.reset()
        self.slave.setupExperiment(startTime=start_time)
        if params is not None:
            items = params.scalar_items() if isinstance(params, RobotParameters) else params.items()
            reals = [(VR[name], value) for name, value in items if name != "noise_seed"]
            self.slave.setReal([vr for vr, _ in reals], [float(value) for _, value in reals])
            seed = dict(items).get("noise_seed")
            if seed is not None:
                self.slave.setInteger([VR["noise_seed"]], [int(seed)])
        self.slave.setReal(TAU_VRS, [float(tau[0]), float(tau[1])])
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        return self.outputs()

    def outputs(self) -> np.ndarray:
        """``[θ1, θ2, θ̇1, θ̇2, θ̈1, θ̈2, energy]``."""
        return np.array(self.slave.getReal(OUTPUT_VRS))

    def set_tau(self, tau: Sequence[float]) -> None:
        self.slave.setReal(TAU_VRS, [float(tau[0]), float(tau[1])])

    def run(
        self,
        torque: Callable[[float, np.ndarray], Sequence[float]],
        t_end: float,
        h_comm: float,
        start_time: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Step from ``start_time`` to ``t_end`` on the grid ``start_time + k·h_comm``.

        At each point τ = ``torque(t, outputs)`` is set and the outputs (θ̈ with that τ) are
        recorded. Returns ``(times, outputs)``.
        """
        steps = round((t_end - start_time) / h_comm)
        times, rows = [], []
        for k in range(steps + 1):
            t = start_time + k * h_comm
            self.set_tau(torque(t, self.outputs()))
            times.append(t)
            rows.append(self.outputs())
            if k < steps:
                self.slave.doStep(t, h_comm)
        return np.array(times), np.array(rows)

    def free(self) -> None:
        """Free the instance (FMI 2.0 allows fmi2FreeInstance in every state; fmi2Terminate
        only after initialization, which a test may not have reached)."""
        self.slave.freeInstance()
