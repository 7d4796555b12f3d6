"""Behaviour checks: instantiation, life cycle, reset, FMU state, unloading, exit, inputs, outputs.

Every check drives the Real inputs with the reference inputs when the FMU has reference results
(``{model}_in.csv``), otherwise with their start values, and observes every output. Runs that
must agree are compared *bit for bit*: an FMU that claims ``canGetAndSetFMUstate`` but restores
a state that then produces different numbers is reported as lying about the flag.

The FMU's library is held loaded for the whole check (as a simulator holds it for a session),
except in ``unload-reload``, which checks that it can be unloaded and loaded again. A step
answered with ``fmi2Discard`` ends the run as FMI 2.0 section 4.2.3 defines it (see
:meth:`~cosim.validation.harness.Instance.run`); the detail says where and why.
"""

from __future__ import annotations

import math

import numpy as np
from fmpy.fmi1 import FMICallException

from .checks import CheckContext, Outcome, register
from .harness import (
    CheckFailure,
    Clock,
    FmuUnderTest,
    Instance,
    NotRun,
    Trajectory,
    describe_call_error,
    first_difference,
    fmt_time,
    status_name,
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


def _short_run(fut: FmuUnderTest, steps: int, endings: list[str] | None = None) -> Trajectory:
    """A complete life cycle of ``steps`` steps; why it ended early goes to ``endings``."""
    instance, trajectory = _started(fut)
    instance.run(steps, record=trajectory)
    if endings is not None and instance.ended:
        endings.append(instance.ended)
    instance.close()
    return trajectory


def _ended(*reasons: str | None) -> str:
    """'; <why the run ended early>' for the detail ('' when every run went to its end)."""
    unique = list(dict.fromkeys(reason for reason in reasons if reason))
    return "".join(f"; {reason}" for reason in unique)


def _twice(fut: FmuUnderTest, n: int, what: str) -> str:
    """Two complete life cycles must be bit-identical; returns the note on early ends."""
    endings: list[str] = []
    first = _short_run(fut, n, endings)
    second = _short_run(fut, n, endings)
    difference = first_difference(first, second)
    if difference:
        raise CheckFailure(f"the second life cycle {what} differs: {difference}")
    return _ended(*endings)


@register(
    "instantiate",
    "behaviour",
    "fmi2Instantiate creates an instance for the model description's GUID",
    clause="FMI 2.0 §2.1.5 (fmi2Instantiate: fmuGUID identifies the model description the "
    "binary belongs to; NULL means failure, reported through the logger)",
)
def instantiate(ctx: CheckContext) -> Outcome:
    """Instantiate once and free; a NULL instance fails with the message the FMU logged."""
    fut = ctx.fmu_under_test()
    instance = fut.new_instance()
    try:
        instance.instantiate()  # the first instance of ``fut``: NULL raises NotRun
    except NotRun as error:
        message = fut.log.last_problem()
        raise CheckFailure(
            "fmi2Instantiate returned NULL" + (f": {message}" if message else " (nothing logged)")
        ) from error
    instance.close(terminate=False)
    return Outcome.ok(f"fmi2Instantiate(GUID {ctx.md.guid}) returned an instance, freed again")


@register(
    "lifecycle-twice",
    "behaviour",
    "instantiate → … → free twice in one process, library held loaded: same run",
    clause="FMI 2.0 §2.1.5 and §2.2.7 (a new instance starts from the start values, whatever "
    "an earlier instance in the same process did)",
)
def lifecycle_twice(ctx: CheckContext) -> Outcome:
    """Two complete life cycles with the library held loaded must give bit-identical outputs."""
    fut = ctx.fmu_under_test()
    n = _steps(fut, ctx.options.behaviour_steps)
    ended = _twice(fut, n, "with the library held loaded (state left in globals?)")
    return Outcome.ok(
        f"2 × (instantiate, initialize, {n} steps, terminate, free), library held loaded: "
        f"identical{ended}"
    )


@register(
    "unload-reload",
    "behaviour",
    "the library can be unloaded and loaded again: same run",
    clause="FMI 2.0 §2.1.5 (fmi2FreeInstance frees every resource of the instance, after which "
    "the importer may unload the library)",
)
def unload_reload(ctx: CheckContext) -> Outcome:
    """A life cycle, ``dlclose`` (fmpy's ``freeInstance``), a new ``dlopen``, a life cycle."""
    fut = ctx.fmu_under_test(hold_library=False)
    n = _steps(fut, ctx.options.behaviour_steps)
    ended = _twice(fut, n, "after unloading and reloading the library")
    mapped = fut.library_mapped()
    note = {
        True: " (the library stayed mapped: it cannot be unloaded, e.g. C++ unique symbols)",
        False: " (the library was unloaded in between)",
        None: "",
    }[mapped]
    return Outcome.ok(f"2 × ({n} steps, free, dlclose): identical{note}{ended}")


@register(
    "exit-clean",
    "behaviour",
    "after a complete life cycle the host process exits normally",
    clause="FMI 2.0 §2.1.5 (fmi2FreeInstance frees every resource; nothing of the FMU may harm "
    "the host afterwards, finalisers and static destructors included)",
    clean_exit=True,
)
def exit_clean(ctx: CheckContext) -> Outcome:
    """One life cycle; then the worker exits normally and the runner judges its exit status."""
    fut = ctx.fmu_under_test()
    n = _steps(fut, ctx.options.behaviour_steps)
    endings: list[str] = []
    _short_run(fut, n, endings)
    return Outcome.ok(
        f"{n} steps, terminate, free, then a normal exit: exit status 0{_ended(*endings)}"
    )


@register(
    "two-instances",
    "behaviour",
    "two live instances run independently",
    clause="FMI 2.0 §4.3.1 (canBeInstantiatedOnlyOncePerProcess = false: several instances in "
    "one process, each with its own state)",
)
def two_instances(ctx: CheckContext) -> Outcome:
    """Two interleaved live instances must each reproduce a run made alone."""
    fut = ctx.fmu_under_test()
    if fut.cosim.canBeInstantiatedOnlyOncePerProcess:
        return Outcome.skip("canBeInstantiatedOnlyOncePerProcess=true")
    n = _steps(fut, ctx.options.behaviour_steps)
    endings: list[str] = []
    alone = _short_run(fut, n, endings)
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
    return Outcome.ok(
        f"2 interleaved live instances, {n} steps each: identical to a run alone"
        + _ended(*endings, a.ended, b.ended)
    )


@register(
    "reset",
    "behaviour",
    "fmi2Reset then a new run reproduces the first run",
    clause="FMI 2.0 §2.1.6 (fmi2Reset: the instance is as after fmi2Instantiate)",
)
def reset(ctx: CheckContext) -> Outcome:
    """After ``fmi2Reset`` and re-initialization the run must repeat bit for bit."""
    fut = ctx.fmu_under_test()
    n = _steps(fut, ctx.options.behaviour_steps)
    instance, first = _started(fut)
    instance.run(n, record=first)
    ended = instance.ended
    instance.slave.reset()
    instance.restart()
    second = Trajectory(instance.names, [instance.time], [instance.observe()])
    instance.run(n, record=second)
    ended_again = instance.ended
    instance.close()
    difference = first_difference(first, second)
    if difference:
        ends = ""
        if ended or ended_again:
            ends = (
                f" (first run: {ended or f'all {n} steps'}; after fmi2Reset: "
                f"{ended_again or f'all {n} steps'})"
            )
        raise CheckFailure(
            f"the run after fmi2Reset differs from the first run: {difference}{ends}"
        )
    return Outcome.ok(
        f"{n} steps after fmi2Reset identical to the first {n}" + _ended(ended, ended_again)
    )


def _compare_restored(
    label: str, original: Trajectory, restored: Trajectory, what: str = "the run continued"
) -> None:
    difference = first_difference(original, restored)
    if difference:
        raise CheckFailure(
            f"{label}=true is a lie: {what} from the restored state differs: {difference}"
        )


def _run_to_midway(fut: FmuUnderTest, ctx: CheckContext) -> tuple[int, Instance, float, Clock]:
    """Start an instance and run half of the n behaviour steps: (n, instance, time, clock).

    Raises ``_EndedEarly`` when the slave ended the run before the middle.
    """
    n = _steps(fut, ctx.options.behaviour_steps)
    instance, _ = _started(fut)
    instance.run(max(1, n // 2))
    if instance.ended:
        reason = instance.ended
        instance.close()
        raise _EndedEarly(reason)
    return n, instance, instance.time, instance.clock


class _EndedEarly(Exception):
    """The run ended (a discarded step) before the time a state was to be taken."""


@register(
    "state-get-set",
    "behaviour",
    "fmi2GetFMUstate/fmi2SetFMUstate restore exactly",
    clause="FMI 2.0 §2.1.8 and §4.3.1 (canGetAndSetFMUstate: fmi2SetFMUstate restores the "
    "complete FMU state taken by fmi2GetFMUstate)",
)
def state_get_set(ctx: CheckContext) -> Outcome:
    """Snapshot mid-run, run on, restore, run again: the two continuations must be identical."""
    fut = ctx.fmu_under_test()
    if not fut.cosim.canGetAndSetFMUstate:
        return Outcome.skip("canGetAndSetFMUstate=false (not claimed)")
    try:
        n, instance, t_snap, clock = _run_to_midway(fut, ctx)
    except _EndedEarly as early:
        return Outcome.skip(f"no state to take: {early}")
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
    return Outcome.ok(
        f"state at t={fmt_time(t_snap)} restored: {n} further steps bit-identical"
        + _ended(instance.ended)
    )


@register(
    "state-serialize",
    "behaviour",
    "a serialized state restores exactly in a new instance",
    clause="FMI 2.0 §2.1.8 and §4.3.1 (canSerializeFMUstate: fmi2SerializeFMUstate and "
    "fmi2DeSerializeFMUstate are supported; a de-serialized state restores the FMU)",
)
def state_serialize(ctx: CheckContext) -> Outcome:
    """Serialize mid-run, run on; de-serialize into a fresh instance, run: identical."""
    fut = ctx.fmu_under_test()
    if not fut.cosim.canSerializeFMUstate:
        return Outcome.skip("canSerializeFMUstate=false (not claimed)")
    try:
        n, first, t_snap, clock = _run_to_midway(fut, ctx)
    except _EndedEarly as early:
        return Outcome.skip(f"no state to take: {early}")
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
        f"{len(blob)}-byte state from t={fmt_time(t_snap)} restored in a new instance: "
        f"{n} steps bit-identical" + _ended(second.ended),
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
            where = f"{call} ({status_name(status_of(error))})"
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


@register(
    "non-finite-inputs",
    "behaviour",
    "NaN/inf inputs are rejected with an error status",
    kind="policy",
)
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
    try:
        _short_run(fut, 2)
    except FMICallException as error:
        raise CheckFailure(
            "after the non-finite inputs a new instance fails: "
            f"{describe_call_error(error, fut.log)}",
            policy=False,
        ) from error
    if accepted:
        raise CheckFailure(
            f"{len(accepted)} of {tried} non-finite input values accepted with fmi2OK: "
            + "; ".join(accepted[:4])
            + (" …" if len(accepted) > 4 else "")
        )
    where_text = ", ".join(f"{n} at {call}" for call, n in sorted(rejected_at.items()))
    return Outcome.ok(f"all {tried} non-finite values rejected ({where_text}); process healthy")


@register(
    "smoke-run",
    "behaviour",
    "the default experiment runs (OK statuses, finite outputs from finite inputs)",
    clause="FMI 2.0 §4.2.2 (fmi2DoStep returns fmi2OK for a completed step) over the experiment "
    "of §2.2.5 (DefaultExperiment)",
)
def smoke_run(ctx: CheckContext) -> Outcome:
    """Run the default experiment (at most ``max_steps`` steps): OK statuses, finite outputs.

    A non-finite output from finite inputs, while every step returned fmi2OK, fails: the FMU
    called a step OK whose result is unusable. With a non-finite input value it may be that
    value passed through, which is legal: then it is a policy finding.
    """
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
            f"{trajectory.names[j]} is {float(values[k, j])!r} at "
            f"t={fmt_time(trajectory.times[k])} ({int(bad.sum())} non-finite samples in "
            f"{len(signals)} outputs: {', '.join(signals[:6])})"
            + ("" if fut.drive.finite else "; an input is non-finite (passed through?)"),
            policy=not fut.drive.finite,
        )
    return Outcome.ok(
        f"{len(trajectory.times) - 1} steps of {fmt_time(fut.step_size)} s to "
        f"t={fmt_time(instance.time)}: all {len(trajectory.names)} outputs finite"
        + _ended(instance.ended),
        steps=len(trajectory.times) - 1,
    )


@register(
    "variable-step",
    "behaviour",
    "varying communication step sizes work where claimed",
    clause="FMI 2.0 §4.3.1 (canHandleVariableCommunicationStepSize: the step size may change "
    "from one fmi2DoStep to the next)",
)
def variable_step(ctx: CheckContext) -> Outcome:
    """With ``canHandleVariableCommunicationStepSize``: steps of h, h/2, h/4, 2h succeed.

    A step completed only in part (``fmi2Discard`` without ``fmi2Terminated``) fails: the FMU
    claims the step sizes this check takes. A slave that ends the run ends the check there.
    """
    fut = ctx.fmu_under_test()
    if not fut.cosim.canHandleVariableCommunicationStepSize:
        return Outcome.skip("canHandleVariableCommunicationStepSize=false (not claimed)")
    h = fut.step_size
    pattern = (h, h / 2, h / 2, h / 4, 3 * h / 4, 2 * h)
    n = _steps(fut, ctx.options.behaviour_steps)
    instance, trajectory = _started(fut)
    claim = "canHandleVariableCommunicationStepSize=true but a step of"
    for k in range(n):
        size = pattern[k % len(pattern)]
        try:
            instance.run(1, h=size, record=trajectory)
        except FMICallException as error:
            raise CheckFailure(
                f"{claim} {fmt_time(size)} s at t={fmt_time(instance.time)} failed: "
                f"{describe_call_error(error, fut.log)}"
            ) from error
        if fut.partial_steps:
            raise CheckFailure(
                f"{claim} {fmt_time(size)} s at t={fmt_time(instance.time)} was completed only "
                f"in part (expected fmi2OK, or fmi2Discard with fmi2Terminated = true): "
                f"{fut.partial_steps[0]}"
            )
    instance.close()
    values = trajectory.array()
    if not np.isfinite(values).all():
        raise CheckFailure(
            "non-finite outputs with varying communication step sizes"
            + ("" if fut.drive.finite else "; an input is non-finite (passed through?)"),
            policy=not fut.drive.finite,  # as smoke-run: from finite inputs it is a defect
        )
    return Outcome.ok(
        f"{n} steps with sizes h/4 … 2h (h={fmt_time(h)} s): OK, outputs finite"
        + _ended(instance.ended)
    )
