"""``neurofmu design PLANT.fmu``: initial weights, radius, gains and limits for a new arm.

The plant is a black box reached through FMI only. At poses q sampled around its ``theta0``,
an instance is initialised at rest (q̇ = 0, so the friction is 0) and, without a step, its
``ddtheta`` output is read at τ = 0 and at τ = δ·e_j: the acceleration is affine in τ,
``q̈ = M(q)⁻¹ (τ − G(q))``, so the differences give the columns of M(q)⁻¹ exactly and
``G(q) = −M(q) q̈(τ = 0)``.

The proposal for the velocity-level exact and finite-difference compensators (43), (47) —
the incremental laws whose only model is the input gain W2φ (docs/controller.md §3):

- **W2⁰ = s·I** with ``s = (60/65)·λmax`` and λmax the largest eigenvalue of M⁻¹ over the
  sampled poses: the two-link defaults (W2⁰ = 60·I, tuned on an arm with λmax ≈ 65) keep that
  ratio. With φ(0) = 1.5, W2φ then exceeds M⁻¹ in every direction, so the incremental
  correction of one sample never overshoots.
- **r = s/12**, the two-link ratio (5 for 60): below σmin(W2⁰) = s, so W2 stays invertible in
  the projection ball (16), and below ‖W2⁰‖_F as (16) requires.
- **A = −20·I, Λ = 2·I** (the preset's: the arm does not enter them).
- **torque_limit** = the plant's own ``torque_limit[i]`` (its URDF effort); a joint whose
  gravity load over the sampled poses exceeds it is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from .errors import InputError

__all__ = ["Design", "PlantProbe", "probe_plant", "propose", "write_design"]

#: The two-link tuning the proposal scales: W2⁰ = 60·I and r = 5 for λmax(M⁻¹) ≈ 65.
W2_PER_LAMBDA = 60.0 / 65.0
R_PER_W2 = 5.0 / 60.0


@dataclass(frozen=True)
class PlantProbe:
    """What probing found: per pose q, M(q)⁻¹ and G(q); the plant's effort limits."""

    poses: np.ndarray  # (k, n)
    inverse_inertia: np.ndarray  # (k, n, n)
    gravity: np.ndarray  # (k, n)
    torque_limit: np.ndarray  # (n,), inf where the plant has none


@dataclass(frozen=True)
class Design:
    """The proposed controller parameters and the numbers they come from."""

    w2_scale: float
    r: float
    a: float
    lambda_outer: float
    torque_limit: np.ndarray
    lambda_min: float  # smallest eigenvalue of M⁻¹ seen
    lambda_max: float  # largest eigenvalue of M⁻¹ seen
    gravity_max: np.ndarray  # max_q |G_i(q)|
    weak_joints: tuple[int, ...]  # 1-based joints whose gravity load exceeds their limit


def _names(md, base: str) -> list[str]:
    names = sorted(
        (v.name for v in md.modelVariables if v.name.startswith(f"{base}[")),
        key=lambda name: int(name[len(base) + 1 : -1]),
    )
    if not names:
        raise InputError(f"the plant has no variable {base}[1] (needs theta0, tau, ddtheta)")
    return names


def probe_plant(
    fmu: Path, poses: int = 50, spread: float = 1.0, delta: float = 1.0, seed: int = 0
) -> PlantProbe:
    """Probe a plant FMU at ``poses`` poses within ``theta0 ± spread`` (rad), through FMI."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    starts = {v.name: v.start for v in md.modelVariables}
    theta0, tau, ddtheta = (_names(md, base) for base in ("theta0", "tau", "ddtheta"))
    n = len(tau)
    if len(theta0) != n or len(ddtheta) != n:
        raise InputError(f"{fmu}: theta0, tau and ddtheta must have one entry per joint")
    limits = [starts.get(f"torque_limit[{i + 1}]") for i in range(n)]
    limit = np.array([float(v) if v not in (None, "0", "0.0") else math.inf for v in limits])
    centre = np.array([float(starts[name] or 0.0) for name in theta0])
    rng = np.random.default_rng(seed)
    samples = centre + rng.uniform(-spread, spread, (poses, n))
    slave = FMU2Slave(
        guid=md.guid, unzipDirectory=extract(str(fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="design",
    )  # fmt: skip
    slave.instantiate(loggingOn=False)
    tau_vrs, out_vrs = [vr[name] for name in tau], [vr[name] for name in ddtheta]
    inverses, gravities = [], []
    try:
        for q in samples:
            slave.reset()
            slave.setupExperiment(startTime=0.0)
            slave.setReal([vr[name] for name in theta0], list(q))
            slave.setReal(tau_vrs, [0.0] * n)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            rest = np.array(slave.getReal(out_vrs))
            columns = []
            for j in range(n):
                push = [delta if i == j else 0.0 for i in range(n)]
                slave.setReal(tau_vrs, push)
                columns.append((np.array(slave.getReal(out_vrs)) - rest) / delta)
            slave.setReal(tau_vrs, [0.0] * n)
            inverse = np.column_stack(columns)
            inverses.append(inverse)
            gravities.append(-np.linalg.solve(inverse, rest))
    finally:
        slave.terminate()
        slave.freeInstance()
    return PlantProbe(samples, np.array(inverses), np.array(gravities), limit)


def propose(probe: PlantProbe) -> Design:
    """The parameters of the module docstring's rules, from a probe."""
    eigenvalues = np.array(
        [np.linalg.eigvalsh(0.5 * (m + m.T)) for m in probe.inverse_inertia]
    )  # (k, n)
    lambda_max, lambda_min = float(eigenvalues.max()), float(eigenvalues.min())
    scale = float(f"{W2_PER_LAMBDA * lambda_max:.2g}")
    gravity_max = np.max(np.abs(probe.gravity), axis=0)
    weak = tuple(int(i) + 1 for i in np.flatnonzero(gravity_max >= probe.torque_limit))
    return Design(
        w2_scale=scale,
        r=float(f"{R_PER_W2 * scale:.2g}"),
        a=-20.0,
        lambda_outer=2.0,
        torque_limit=probe.torque_limit,
        lambda_min=lambda_min,
        lambda_max=lambda_max,
        gravity_max=gravity_max,
        weak_joints=weak,
    )


def write_design(design: Design, path: Path, plant: str) -> Path:
    """A scenario base holding the proposal (``extends`` it from a scenario of the arm)."""
    limits = ", ".join("inf" if math.isinf(v) else repr(float(v)) for v in design.torque_limit)
    text = f"""# Proposed by `neurofmu design {plant}` for the velocity-level exact (43) or
# finite-difference (47) compensator: M(q)^-1 eigenvalues seen {design.lambda_min:.3g} ..
# {design.lambda_max:.3g}, so W2_0 = (60/65) * {design.lambda_max:.3g} * I and r = W2_0 / 12.
# Extend it from a scenario of this arm: extends = "{path.name}".
[components.controller.parameters]
level = 1
compensator = 1
A = {design.a!r}
W1_0 = 0.0
W2_0 = {design.w2_scale!r}
r = {design.r!r}
lambda_outer = {design.lambda_outer!r}
torque_limit = [{limits}]
"""
    path.write_text(text)
    return path
