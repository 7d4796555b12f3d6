"""Monolithic closed-loop experiments of the neurocontroller on the robot's Python twin.

Not part of the test suite. Re-run with (each run prints one line):

    .venv/bin/python docs/scripts/explore_velocity_level.py position          # paper, x = θ
    .venv/bin/python docs/scripts/explore_velocity_level.py velocity          # chosen defaults
    .venv/bin/python docs/scripts/explore_velocity_level.py explore [--t-end 600]

The loop is the sampled-data loop of the co-simulation, without FMI: at t_k the controller
(:func:`fmu_controller.controller.controller_step`) gets θ, θ̇, θ̈ of the plant twin
(:mod:`plant_models.dynamics`, θ̈ computed with the torque held over the previous interval, as
the plant FMU reports it), and its torque is held over [t_k, t_k + dt] while the twin integrates
with its internal RK4 (h_internal = 1 ms). The robot changes at t = 480 s (paper's values,
disturbance D sin(πt/3), D = 1).

Reference: θ1* = 3 rad, θ2* a smoothed square wave ``θ2* = tanh(5 sin(2πt/20))`` rad (period
20 s, amplitude 1 rad — the paper gives neither), with analytic θ̇*, θ̈*.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from fmu_controller.controller import (
    Compensator,
    ControllerConfig,
    ControllerState,
    ControlLevel,
    Measurement,
    controller_step,
)
from plant_models import dynamics
from plant_models.parameters import RobotParameters

SQUARE_PERIOD = 20.0
SQUARE_SHARPNESS = 5.0


def reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ*, θ̇*, θ̈* at time t."""
    w = 2.0 * math.pi / SQUARE_PERIOD
    k = SQUARE_SHARPNESS
    s, c = math.sin(w * t), math.cos(w * t)
    th = math.tanh(k * s)
    sech2 = 1.0 - th * th
    d = sech2 * k * w * c
    # d/dt [sech²(ks)·k w c] = −2 th sech² (k w c)² − sech² k w² s
    dd = -2.0 * th * sech2 * (k * w * c) ** 2 - sech2 * k * w * w * s
    return np.array([3.0, th]), np.array([0.0, d]), np.array([0.0, dd])


@dataclasses.dataclass
class RunResult:
    """Summary of one closed-loop run."""

    label: str
    diverged_at: float | None
    rms_before: float  # RMS ‖θ − θ*‖ over [t_settle, t_change)
    rms_after: float  # RMS ‖θ − θ*‖ over [t_change, t_end]
    max_abs_tau: float
    wall_seconds: float
    t_end: float

    def line(self) -> str:
        div = "bounded" if self.diverged_at is None else f"DIVERGED at t = {self.diverged_at:.3f} s"
        return (
            f"{self.label:<44} {div:<28} rms_before={self.rms_before:9.4g} "
            f"rms_after={self.rms_after:9.4g} max|tau|={self.max_abs_tau:9.4g} "
            f"({self.wall_seconds:.0f} s wall, t_end={self.t_end:g})"
        )


def run(
    label: str,
    config: ControllerConfig,
    dt: float,
    t_end: float,
    params: RobotParameters | None = None,
    t_settle: float = 100.0,
    angle_limit: float = 10.0,
    speed_limit: float = 100.0,
) -> RunResult:
    """Closed loop over [0, t_end] with control period dt; stops at divergence.

    Divergence: a non-finite state, an error of the integrator, ``max|θ − θ*| > angle_limit``
    (rad) or ``max|θ̇| > speed_limit`` (rad/s).
    """
    params = params or RobotParameters()
    start = time.perf_counter()
    x4 = np.array([*params.theta0, *params.dtheta0])
    level = config.level
    state = ControllerState.initial(config, x4[:2] if level is ControlLevel.POSITION else x4[2:])
    tau_prev = np.zeros(2)
    steps = round(t_end / dt)
    err2_before = err2_after = 0.0
    n_before = n_after = 0
    max_tau = 0.0
    diverged_at = None
    for k in range(steps):
        t = k * dt
        theta, dtheta = x4[:2], x4[2:]
        ddtheta = dynamics.forward_dynamics(theta, dtheta, tau_prev, t, params)
        th_ref, dth_ref, ddth_ref = reference(t)
        if level is ControlLevel.POSITION:
            m = Measurement(x=theta, dx=dtheta, x_ref=th_ref, dx_ref=dth_ref)
        else:
            m = Measurement(
                x=dtheta, dx=ddtheta, x_ref=dth_ref, dx_ref=ddth_ref, q=theta, q_ref=th_ref
            )
        try:
            state, out = controller_step(config, state, m, dt)
            tau = out.u
            x4 = dynamics.advance(x4, tau, t, dt, params)
        except (FloatingPointError, ValueError, np.linalg.LinAlgError):
            diverged_at = t
            break
        e = theta - th_ref
        if (
            not np.all(np.isfinite(x4))
            or np.max(np.abs(e)) > angle_limit
            or np.max(np.abs(x4[2:])) > speed_limit
        ):
            diverged_at = t
            break
        e2 = float(e @ e)
        if t >= params.t_change:
            err2_after += e2
            n_after += 1
        elif t >= t_settle:
            err2_before += e2
            n_before += 1
        max_tau = max(max_tau, float(np.max(np.abs(tau))))
        tau_prev = tau
    return RunResult(
        label,
        diverged_at,
        math.sqrt(err2_before / n_before) if n_before else math.nan,
        math.sqrt(err2_after / n_after) if n_after else math.nan,
        max_tau,
        time.perf_counter() - start,
        t_end,
    )


def position_level(t_end: float = 5.0, dt: float = 0.01, torque_limit: float = math.inf) -> None:
    """The paper's configuration as printed (x = θ), 10 ms communication step by default."""
    for comp in Compensator:
        cfg = ControllerConfig.paper(comp, torque_limit=torque_limit)
        label = f"position/paper {comp.name} dt={dt * 1e3:g}ms limit={torque_limit:g}"
        print(run(label, cfg, dt, t_end, t_settle=0.0).line(), flush=True)


def velocity_defaults(t_end: float = 600.0, dt: float = 1e-3) -> None:
    """The chosen ``ControllerConfig.velocity_level`` defaults, each compensator and PD."""
    for comp in Compensator:
        cfg = ControllerConfig.velocity_level(comp, control_period=dt)
        print(
            run(f"velocity/default {comp.name} dt={dt * 1e3:g}ms", cfg, dt, t_end).line(),
            flush=True,
        )


def velocity_explore(t_end: float, dt: float, t_change: float, t_settle: float) -> None:
    """Coarse exploration around the issue's starting point (see docs/controller.md)."""
    base = ControllerConfig.velocity_level
    idc = ControllerConfig.velocity_level(Compensator.NONE).identifier
    candidates: list[tuple[str, ControllerConfig]] = []
    for w2 in (1.0, 5.0, 25.0):
        ident = dataclasses.replace(idc, w2_0=w2 * np.eye(2), r=min(5.0, 0.5 * w2))
        for comp in (
            Compensator.EXACT,
            Compensator.APPROXIMATE,
            Compensator.SLIDING,
            Compensator.LOCAL_OPTIMAL,
        ):
            candidates.append(
                (f"{comp.name} W2⁰={w2:g}I r={ident.r:g}", base(comp, identifier=ident))
            )
    for k in (2.0, 5.0, 20.0):
        candidates.append((f"SLIDING k={k:g} eps=0.05", base(Compensator.SLIDING, k_sliding=k)))
    for k in (5.0, 20.0, 50.0):
        candidates.append(
            (f"LOCAL_OPTIMAL k={k:g}", base(Compensator.LOCAL_OPTIMAL, k_local_optimal=k))
        )
    candidates.append(("PD 10/5", base(Compensator.PD)))
    params = RobotParameters(t_change=t_change)
    for label, cfg in candidates:
        line = run(f"explore {label} dt={dt * 1e3:g}ms", cfg, dt, t_end, params, t_settle).line()
        print(line, flush=True)


def inertia_prior() -> np.ndarray:
    """W2⁰ = M(θ2 = 1 rad)⁻¹ / φ(0): the nominal robot's inverse inertia (φ(0) = a/2 + c = 1.5)."""
    p = RobotParameters()
    return np.linalg.inv(dynamics.mass_matrix([0.0, 1.0], p.m, p.l, p.r)) / 1.5


def velocity_refine(t_end: float, dt: float, t_change: float, t_settle: float) -> None:
    """Second, focused exploration (after the coarse one; see docs/controller.md)."""
    base = ControllerConfig.velocity_level
    idc = ControllerConfig.velocity_level(Compensator.NONE).identifier
    w25 = dataclasses.replace(idc, w2_0=25.0 * np.eye(2), r=5.0)
    prior = dataclasses.replace(idc, w2_0=inertia_prior(), r=1.0)
    candidates: list[tuple[str, ControllerConfig]] = []
    for comp in (Compensator.EXACT, Compensator.APPROXIMATE):
        for a in (np.diag([-1.5, -1.0]), -5.0 * np.eye(2), -20.0 * np.eye(2)):
            ident = dataclasses.replace(w25, a_matrix=a)
            candidates.append(
                (f"{comp.name} W2⁰=25I A={np.diag(a).tolist()}", base(comp, identifier=ident))
            )
        ident = dataclasses.replace(prior, a_matrix=-5.0 * np.eye(2))
        candidates.append((f"{comp.name} W2⁰=prior A=-5I", base(comp, identifier=ident)))
    for k, eps in ((1.0, 0.05), (2.0, 0.2), (2.0, 0.5), (5.0, 0.5)):
        candidates.append(
            (
                f"SLIDING W2⁰=I k={k:g} eps={eps:g}",
                base(Compensator.SLIDING, k_sliding=k, boundary_layer=eps),
            )
        )
    candidates.append(
        (
            "SLIDING W2⁰=prior k=5 eps=0.05",
            base(Compensator.SLIDING, identifier=prior, k_sliding=5.0, boundary_layer=0.05),
        )
    )
    for k in (10.0, 30.0):
        candidates.append(
            (f"LOCAL_OPTIMAL W2⁰=I k={k:g}", base(Compensator.LOCAL_OPTIMAL, k_local_optimal=k))
        )
    candidates.append(
        ("LOCAL_OPTIMAL W2⁰=prior LQ", base(Compensator.LOCAL_OPTIMAL, identifier=prior))
    )
    candidates.append(
        (
            "LOCAL_OPTIMAL W2⁰=prior k=20",
            base(Compensator.LOCAL_OPTIMAL, identifier=prior, k_local_optimal=20.0),
        )
    )
    params = RobotParameters(t_change=t_change)
    for label, cfg in candidates:
        line = run(f"refine {label} dt={dt * 1e3:g}ms", cfg, dt, t_end, params, t_settle).line()
        print(line, flush=True)


def velocity_refine2(t_end: float, dt: float, t_change: float, t_settle: float) -> None:
    """Third round: larger W2⁰ for (A)/(B), wider boundary layers, LQ designs with smaller R4."""
    base = ControllerConfig.velocity_level
    idc = ControllerConfig.velocity_level(Compensator.NONE).identifier
    candidates: list[tuple[str, ControllerConfig]] = []
    for comp in (Compensator.EXACT, Compensator.APPROXIMATE):
        for w2, a in ((40.0, -20.0), (60.0, -20.0), (40.0, -10.0)):
            ident = dataclasses.replace(idc, w2_0=w2 * np.eye(2), r=5.0, a_matrix=a * np.eye(2))
            candidates.append((f"{comp.name} W2⁰={w2:g}I A={a:g}I", base(comp, identifier=ident)))
    for k, eps in ((5.0, 0.3), (10.0, 1.0), (10.0, 0.5)):
        candidates.append(
            (
                f"SLIDING W2⁰=I k={k:g} eps={eps:g}",
                base(Compensator.SLIDING, k_sliding=k, boundary_layer=eps),
            )
        )
    tight = dataclasses.replace(idc, r=0.1)
    for k in (20.0, 30.0):
        candidates.append(
            (
                f"LOCAL_OPTIMAL W2⁰=I r=0.1 k={k:g}",
                base(Compensator.LOCAL_OPTIMAL, identifier=tight, k_local_optimal=k),
            )
        )
    for r4 in (40.0, 60.0):
        candidates.append(
            (
                f"LOCAL_OPTIMAL W2⁰=I LQ R4=I/{r4:g}",
                base(Compensator.LOCAL_OPTIMAL, r4=np.eye(2) / r4),
            )
        )
    params = RobotParameters(t_change=t_change)
    for label, cfg in candidates:
        line = run(f"refine2 {label} dt={dt * 1e3:g}ms", cfg, dt, t_end, params, t_settle).line()
        print(line, flush=True)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["position", "velocity", "explore", "refine", "refine2"])
    parser.add_argument("--t-end", type=float, default=None)
    parser.add_argument("--dt", type=float, default=None, help="control period (s)")
    parser.add_argument("--t-change", type=float, default=480.0, help="robot change (explore)")
    parser.add_argument("--t-settle", type=float, default=100.0, help="start of the RMS window")
    parser.add_argument("--torque-limit", type=float, default=math.inf, help="position only")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    if args.what == "position":
        position_level(args.t_end or 5.0, args.dt or 0.01, args.torque_limit)
    elif args.what == "velocity":
        velocity_defaults(args.t_end or 600.0, args.dt or 1e-3)
    elif args.what == "explore":
        velocity_explore(args.t_end or 600.0, args.dt or 1e-3, args.t_change, args.t_settle)
    elif args.what == "refine":
        velocity_refine(args.t_end or 600.0, args.dt or 1e-3, args.t_change, args.t_settle)
    else:
        velocity_refine2(args.t_end or 600.0, args.dt or 1e-3, args.t_change, args.t_settle)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
