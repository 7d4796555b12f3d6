"""The identification verdict: how well the neural model's input gain matches the robot's.

At velocity level (x = θ̇) the robot is ``θ̈ = M(θ)⁻¹[τ − C(θ, θ̇)θ̇ − G(θ) − F(θ̇)] (+ d)`` and the
series-parallel model (84) is ``dx̂/dt = A x̂ + W1 σ(x) + W2 φ(x) γ(u)``: its input gain W2φ(x)
plays the part of M(θ)⁻¹. :func:`input_gain_error` computes

    ε(t) = ‖W2(t) φ(θ̇(t)) − M(θ(t))⁻¹‖_F / ‖M(θ(t))⁻¹‖_F

from a recorded run (W2 recorded as ``controller.w2[i,j]``), with M of the robot in force at t
(the nominal links before ``t_change``, ``m_after``, ``l_after`` from then on).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from fmu_controller.activations import ActivationParameters, phi
from plant_models.dynamics import gravity_torque, mass_matrix
from plant_models.parameters import RobotParameters

from ..metrics import columns


def _pair(params: Mapping[str, Any], name: str, default: tuple[float, float]) -> np.ndarray:
    value = params.get(name, default)
    values = np.resize(np.asarray(value, dtype=float), 2)
    for i in (1, 2):  # element overrides such as m_after[2]
        if f"{name}[{i}]" in params:
            values[i - 1] = float(params[f"{name}[{i}]"])
    return values


def input_gain_error(
    result: np.ndarray, plant: Mapping[str, Any], controller: Mapping[str, Any]
) -> tuple[np.ndarray, np.ndarray]:
    """ε(t) of the module docstring for a velocity-level run.

    Parameters
    ----------
    result : np.ndarray
        Recorded run with ``plant.theta``, ``plant.dtheta`` and ``controller.w2``.
    plant, controller : mapping
        The components' parameters (defaults: the robot's and the paper's activations).

    Returns
    -------
    (t, ε) : arrays of the recorded times and the relative error.
    """
    w2 = columns(result, "controller.w2")
    theta, dtheta = columns(result, "plant.theta"), columns(result, "plant.dtheta")
    if len(w2) != 4 or len(theta) != 2 or len(dtheta) != 2:
        raise ValueError("input_gain_error needs plant.theta, plant.dtheta and controller.w2[i,j]")
    robot = RobotParameters()
    before = [_pair(plant, n, getattr(robot, n)) for n in ("m", "l", "r")]
    after = [_pair(plant, "m_after", robot.m_after), _pair(plant, "l_after", robot.l_after)]
    t_change = float(plant.get("t_change", robot.t_change))
    paper = ActivationParameters.paper(2)
    activation = ActivationParameters(
        a=_pair(controller, "act_a", tuple(paper.a)),
        b=_pair(controller, "act_b", tuple(paper.b)),
        c=_pair(controller, "act_c", tuple(paper.c)),
    )
    t = result["time"]
    out = np.empty(len(result))
    for k in range(len(result)):
        m, length = (after[0], after[1]) if t[k] >= t_change else (before[0], before[1])
        q = np.array([result[theta[0]][k], result[theta[1]][k]])
        x = np.array([result[dtheta[0]][k], result[dtheta[1]][k]])
        inverse = np.linalg.inv(mass_matrix(q, m, length, before[2]))
        gain = np.array([result[c][k] for c in w2]).reshape(2, 2) * phi(x, activation)
        out[k] = np.linalg.norm(gain - inverse) / np.linalg.norm(inverse)
    return t, out


def inverse_inertia_range(plant: Mapping[str, Any], after: bool) -> tuple[float, float]:
    """Smallest and largest eigenvalue of M(θ)⁻¹ over θ2 ∈ [−π, π] (nominal or changed links)."""
    robot = RobotParameters()
    radius = _pair(plant, "r", robot.r)
    if after:
        m, length = _pair(plant, "m_after", robot.m_after), _pair(plant, "l_after", robot.l_after)
    else:
        m, length = _pair(plant, "m", robot.m), _pair(plant, "l", robot.l)
    values = [
        np.linalg.eigvalsh(np.linalg.inv(mass_matrix((0.0, q2), m, length, radius)))
        for q2 in np.linspace(-np.pi, np.pi, 73)
    ]
    return float(np.min(values)), float(np.max(values))


def gravity_load(plant: Mapping[str, Any], theta: tuple[float, float]) -> float:
    """max_i |G_i(θ)| of the nominal robot (the links before the change) at ``theta``, N·m:
    the torque a controller must hold at θ to keep the arm there."""
    robot = RobotParameters()
    m, length = _pair(plant, "m", robot.m), _pair(plant, "l", robot.l)
    return float(np.max(np.abs(gravity_torque(theta, m, length, float(plant.get("g", robot.g))))))
