"""Behaviour checks: life cycle, reset, FMU state, non-finite inputs, finite outputs.

Every check drives the Real inputs with the reference inputs when the FMU has reference results
(``{model}_in.csv``), otherwise with their start values, and observes every output. Runs that
must agree are compared *bit for bit*: an FMU that claims ``canGetAndSetFMUstate`` but restores
a state that then produces different numbers is reported as lying about the flag.
"""

from __future__ import annotations

import math

import numpy as np
from fmpy.fmi1 import FMICallException

from .checks import CheckContext, Outcome, register
from .harness import (
    STATUS_NAMES,
    CheckFailure,
    Clock,
    FmuUnderTest,
    Instance,
    Trajectory,
    describe_call_error,
    first_difference,
    status_of,
)


def _steps(fut: FmuUnderTest, wanted: int) -> int:
    """``wanted`` steps, fewer if the default experiment is shorter."""
    available = round((fut.stop_time - fut.start_time) / fut.step_size)
    return max(1, min(wanted, available))


def _started(fut: FmuUnderTest) -> tuple[Instance, Trajectory]:
    """A started instance and a trajectory holding its initial outputs."""
    instance = fut.new_instance()
    instance.start()
    trajectory = Trajectory(instance.names, [instance.time], [instance.observe()])
    return instance, trajectory


def _short_run(fut: FmuUnderTest, steps: int) -> Trajectory:
    instance, trajectory = _started(fut)
    instance.run(steps, record=trajectory)
    instance.close()
    return trajectory


@register("lifecycle-twice", "behaviour", "instantiate → … → free twice in one process, same run")
def lifecycle_twice(ctx: CheckContext) -> Outcome:
    """Two complete life cycles in one process must give bit-identical outputs."""
    fut = ctx.fmu_under_test()
    n = _steps(fut, ctx.options.behaviour_steps)
    first = _short_run(fut, n)
    second = _short_run(fut, n)
    difference = first_difference(first, second)
    if difference:
        raise CheckFailure(f"the second life cycle in the same process differs: {difference}")
    return Outcome.ok(f"2 × (instantiate, initialize, {n} steps, terminate, free): identical")


@register("two-instances", "behaviour", "two live instances run independently")
def two_instances(ctx: CheckContext) -> Outcome:
    """Two interleaved live instances must each reproduce a run made alone."""
    fut = ctx.fmu_under_test()
    if fut.cosim.canBeInstantiatedOnlyOncePerProcess:
        return Outcome.skip("canBeInstantiatedOnlyOncePerProcess=true")
    n = _steps(fut, ctx.options.behaviour_steps)
    alone = _short_run(fut, n)
    a, ta = _started(fut)
    b, tb = _started(fut)
    for _ in range(n):
        a.run(1, record=ta)
        b.run(1, record=tb)
    a.close()
    b.close()
    for label, trajectory in (("first", ta), ("second", tb)):
        difference = first_difference(alone, trajectory)
        if difference:
            raise CheckFailure(
                f"the {label} of two live instances differs from a run alone "
                f"(shared global state?): {difference}"
            )
    return Outcome.ok(f"2 interleaved live instances, {n} steps each: identical to a run alone")


@register("reset", "behaviour", "fmi2Reset then a new run reproduces the first run")
def reset(ctx: CheckContext) -> Outcome:
    """After ``fmi2Reset`` and re-initialization the run must repeat bit for bit."""
    fut = ctx.fmu_under_test()
    n = _steps(fut, ctx.options.behaviour_steps)
    instance, first = _started(fut)
    instance.run(n, record=first)
    instance.slave.reset()
    instance.restart()
    second = Trajectory(instance.names, [instance.time], [instance.observe()])
    instance.run(n, record=second)
    instance.close()
    difference = first_difference(first, second)
    if difference:
        raise CheckFailure(f"the run after fmi2Reset differs from the first run: {difference}")
    return Outcome.ok(f"{n} steps after fmi2Reset identical to the first {n}")


def _compare_restored(
    label: str, original: Trajectory, restored: Trajectory, what: str = "the run continued"
) -> None:
    difference = first_difference(original, restored)
    if difference:
        raise CheckFailure(
            f"{label}=true is a lie: {what} from the restored state differs: {difference}"
        )


def _run_to_midway(fut: FmuUnderTest, ctx: CheckContext) -> tuple[int, Instance, float, Clock]:
    """Start an instance and run half of the n behaviour steps: (n, instance, time, clock)."""
    n = _steps(fut, ctx.options.behaviour_steps)
    instance, _ = _started(fut)
    instance.run(max(1, n // 2))
    return n, instance, instance.time, instance.clock


@register("state-get-set", "behaviour", "fmi2GetFMUstate/fmi2SetFMUstate restore exactly")
def state_get_set(ctx: CheckContext) -> Outcome:
    """Snapshot mid-run, run on, restore, run again: the two continuations must be identical."""
    fut = ctx.fmu_under_test()
    if not fut.cosim.canGetAndSetFMUstate:
        return Outcome.skip("canGetAndSetFMUstate=false (not claimed)")
    n, instance, t_snap, clock = _run_to_midway(fut, ctx)
    at_snapshot = Trajectory(instance.names, [t_snap], [instance.observe()])
    state = instance.get_state()
    original = instance.run(n)
    instance.set_state(state, clock)
    restored_now = Trajectory(instance.names, [t_snap], [instance.observe()])
    _compare_restored("canGetAndSetFMUstate", at_snapshot, restored_now, "the output")
    restored = instance.run(n)
    _compare_restored("canGetAndSetFMUstate", original, restored)
    instance.slave.freeFMUstate(state)
    instance.close()
    return Outcome.ok(f"state at t={t_snap:g} restored: {n} further steps bit-identical")


@register("state-serialize", "behaviour", "a serialized state restores exactly in a new instance")
def state_serialize(ctx: CheckContext) -> Outcome:
    """Serialize mid-run, run on; de-serialize into a fresh instance, run: identical."""
    fut = ctx.fmu_under_test()
    if not fut.cosim.canSerializeFMUstate:
        return Outcome.skip("canSerializeFMUstate=false (not claimed)")
    n, first, t_snap, clock = _run_to_midway(fut, ctx)
    state = first.get_state()
    blob = first.slave.serializeFMUstate(state)
    first.slave.freeFMUstate(state)
    original = first.run(n)
    first.close()
    second, _ = _started(fut)
    restored_state = second.slave.deSerializeFMUstate(blob)
    second.set_state(restored_state, clock)
    restored = second.run(n)
    second.slave.freeFMUstate(restored_state)
    second.close()
    _compare_restored("canSerializeFMUstate", original, restored)
    return Outcome.ok(
        f"{len(blob)}-byte state from t={t_snap:g} restored in a new instance: "
        f"{n} steps bit-identical",
        serialized_bytes=len(blob),
    )


def _try_non_finite(fut: FmuUnderTest, index: int, value: float) -> tuple[str, str]:
    """Feed one non-finite input value; return ("call (status)" or "accepted", detail)."""
    instance, _ = _started(fut)
    instance.run(1)
    values = fut.drive.at(instance.time)
    values[index] = value
    where = "accepted"
    detail = ""
    for call in ("fmi2SetReal", "fmi2DoStep"):
        try:
            if call == "fmi2SetReal":
                instance.slave.setReal(fut.input_vrs(), values)
            else:
                instance.slave.doStep(instance.time, fut.step_size)
        except FMICallException as error:
            if status_of(error) == 4:  # fmi2Fatal: the instance (and maybe others) is unusable
                raise CheckFailure(
                    f"{fut.drive.names[index]}={value}: {describe_call_error(error, fut.log)} "
                    "(fatal: expected fmi2Error and a usable process)"
                ) from error
            where = f"{call} ({STATUS_NAMES[status_of(error)]})"
            detail = describe_call_error(error, fut.log)
            break
    if where == "accepted":
        outputs = instance.observe()
        bad = [n for n, v in zip(instance.names, outputs, strict=True) if not math.isfinite(v)]
        detail = f"outputs afterwards: {', '.join(bad[:4]) or 'all finite'}" + (
            " non-finite" if bad else ""
        )
        instance.close()
    else:
        instance.abandon()
    return where, detail


@register("non-finite-inputs", "behaviour", "NaN/inf inputs are rejected with an error status")
def non_finite_inputs(ctx: CheckContext) -> Outcome:
    """Each Real input set to NaN and to +inf must give fmi2Error/fmi2Discard, not fmi2OK."""
    fut = ctx.fmu_under_test()
    if not fut.drive.names:
        return Outcome.skip("the FMU has no Real inputs")
    accepted = []
    rejected_at: dict[str, int] = {}
    tried = 0
    for index, name in enumerate(fut.drive.names):
        for value in (math.nan, math.inf):
            tried += 1
            where, detail = _try_non_finite(fut, index, value)
            if where == "accepted":
                accepted.append(f"{name}={value} ({detail})")
            else:
                rejected_at[where] = rejected_at.get(where, 0) + 1
    # the process and the FMU must still be usable after all the rejected calls
    _short_run(fut, 2)
    if accepted:
        raise CheckFailure(
            f"{len(accepted)} of {tried} non-finite input values accepted with fmi2OK: "
            + "; ".join(accepted[:4])
            + (" …" if len(accepted) > 4 else "")
        )
    where_text = ", ".join(f"{n} at {call}" for call, n in sorted(rejected_at.items()))
    return Outcome.ok(f"all {tried} non-finite values rejected ({where_text}); process healthy")


@register("smoke-run", "behaviour", "the default experiment runs with finite outputs")
def smoke_run(ctx: CheckContext) -> Outcome:
    """Run the default experiment (at most ``max_steps`` steps): OK statuses, finite outputs."""
    fut = ctx.fmu_under_test()
    n = _steps(fut, ctx.options.max_steps)
    instance, trajectory = _started(fut)
    instance.run(n, record=trajectory)
    instance.close()
    values = trajectory.array()
    bad = ~np.isfinite(values)
    if bad.any():
        k, j = (int(v) for v in np.argwhere(bad)[0])
        signals = [trajectory.names[i] for i in np.flatnonzero(bad.any(axis=0))]
        raise CheckFailure(
            f"{trajectory.names[j]} is {float(values[k, j])!r} at t={trajectory.times[k]:g} "
            f"({int(bad.sum())} non-finite samples in {len(signals)} outputs: "
            f"{', '.join(signals[:6])})"
        )
    return Outcome.ok(
        f"{n} steps of {fut.step_size:g} s to t={instance.time:g}: "
        f"all {len(trajectory.names)} outputs finite",
        steps=n,
    )


@register("variable-step", "behaviour", "varying communication step sizes work where claimed")
def variable_step(ctx: CheckContext) -> Outcome:
    """With ``canHandleVariableCommunicationStepSize``: steps of h, h/2, h/4, 2h succeed."""
    fut = ctx.fmu_under_test()
    if not fut.cosim.canHandleVariableCommunicationStepSize:
        return Outcome.skip("canHandleVariableCommunicationStepSize=false (not claimed)")
    h = fut.step_size
    pattern = (h, h / 2, h / 2, h / 4, 3 * h / 4, 2 * h)
    n = _steps(fut, ctx.options.behaviour_steps)
    instance, trajectory = _started(fut)
    for k in range(n):
        size = pattern[k % len(pattern)]
        try:
            instance.run(1, h=size, record=trajectory)
        except FMICallException as error:
            raise CheckFailure(
                "canHandleVariableCommunicationStepSize=true but a step of "
                f"{size:g} s at t={instance.time:g} failed: {describe_call_error(error, fut.log)}"
            ) from error
    instance.close()
    values = trajectory.array()
    if not np.isfinite(values).all():
        raise CheckFailure("non-finite outputs with varying communication step sizes")
    return Outcome.ok(f"{n} steps with sizes h/4 … 2h (h={h:g} s): OK, outputs finite")
