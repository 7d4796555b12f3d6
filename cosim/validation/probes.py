"""Probes of the calling sequence: calls a careless host makes out of sequence (FMI 2.0 state
machine, section 4.2.4) or with invalid arguments.

The standard forbids the *master* these calls; it does not say what the FMU must answer. A
robust FMU refuses them (``fmi2Error`` or ``fmi2Discard``, with a logged message) and is not
harmed. A probe's finding (the call was accepted) is a warning unless ``--policy strict``; a
crash or a hang during the probe, or a later run in a new instance of the same process that
differs from a run made before the probe, always fails.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable

from fmpy.fmi1 import FMICallException

from .behaviour_checks import _short_run, _started, _steps
from .checks import CheckContext, Outcome, register
from .harness import CheckFailure, FmuUnderTest, Instance, first_difference, status_name
from .values import other_value

_REFUSED = {2, 3}  # fmi2Discard, fmi2Error
_PROBE_STEPS = 5


def _answer(fut: FmuUnderTest, status: int) -> str:
    """'fmi2Error ("<logged message>")' or just the status name."""
    message = fut.log.last_problem() if status != 0 else ""
    return status_name(status) + (f' ("{message}")' if message else "")


def _free(instance: Instance) -> None:
    """Free a probed instance without terminating it (its state may not allow fmi2Terminate)."""
    instance.live = True
    with contextlib.suppress(FMICallException):
        instance.slave.freeInstance()
    instance.live = False


def _probe(
    ctx: CheckContext, what: str, probe: Callable[[FmuUnderTest], tuple[bool, str]]
) -> Outcome:
    """Run before → probe → after; compare the runs before and after bit for bit.

    ``probe`` returns (acceptable, answer): whether the FMU's answer is one a robust FMU gives,
    and the answer as text.
    """
    fut = ctx.fmu_under_test()
    n = _steps(fut, _PROBE_STEPS)
    before = _short_run(fut, n)
    acceptable, answer = probe(fut)
    try:
        after = _short_run(fut, n)
    except FMICallException as error:
        raise CheckFailure(
            f"{what}: {answer}; afterwards a new instance fails: {error}", policy=False
        ) from error
    difference = first_difference(before, after)
    if difference:
        raise CheckFailure(
            f"{what}: {answer}; afterwards a new instance's run differs from the run before "
            f"the probe: {difference}",
            policy=False,
        )
    if not acceptable:
        raise CheckFailure(f"{what}: {answer} (a robust FMU refuses it with fmi2Error)")
    return Outcome.ok(f"{what}: {answer}; a later run is unaffected")


def _step_then_free(
    fut: FmuUnderTest, instance: Instance, t: float, h: float, label: str = ""
) -> tuple[int, str]:
    """``fmi2DoStep(t, h)`` on a probed instance, then free it: (status, answer)."""
    status = instance.slave.status_of_call("fmi2DoStep", t, h, 1, label=label)
    answer = _answer(fut, status)
    _free(instance)
    return status, answer


@register(
    "probe-step-before-init",
    "probes",
    "fmi2DoStep before initialization is refused",
    kind="probe",
    clause="FMI 2.0 §4.2.4 (state machine: fmi2DoStep is allowed only after "
    "fmi2ExitInitializationMode)",
)
def step_before_init(ctx: CheckContext) -> Outcome:
    """Instantiate, then call ``fmi2DoStep`` at once (no set-up, no initialization)."""

    def probe(fut: FmuUnderTest) -> tuple[bool, str]:
        instance = fut.new_instance()
        instance.instantiate()
        status, answer = _step_then_free(fut, instance, fut.start_time, fut.step_size)
        return status in _REFUSED, answer

    return _probe(ctx, "fmi2DoStep right after fmi2Instantiate", probe)


@register(
    "probe-step-after-terminate",
    "probes",
    "fmi2DoStep after fmi2Terminate is refused",
    kind="probe",
    clause="FMI 2.0 §4.2.4 (state machine: after fmi2Terminate only fmi2FreeInstance, "
    "fmi2Reset and the get functions are allowed)",
)
def step_after_terminate(ctx: CheckContext) -> Outcome:
    """Run, terminate, then call ``fmi2DoStep`` once more."""

    def probe(fut: FmuUnderTest) -> tuple[bool, str]:
        instance, _ = _started(fut)
        instance.run(1)
        instance.slave.terminate()
        status, answer = _step_then_free(fut, instance, instance.time, fut.step_size)
        return status in _REFUSED, answer

    return _probe(ctx, "fmi2DoStep after fmi2Terminate", probe)


@register(
    "probe-step-size",
    "probes",
    "a communication step size of 0, negative or NaN is refused",
    kind="probe",
    clause="FMI 2.0 §4.2.2 (fmi2DoStep: communicationStepSize must be > 0.0)",
)
def step_size(ctx: CheckContext) -> Outcome:
    """In a running instance, ``fmi2DoStep`` with h = 0, −h and NaN (a new instance each)."""

    def probe(fut: FmuUnderTest) -> tuple[bool, str]:
        answers, accepted = [], []
        for label, size in (("0", 0.0), ("-h", -fut.step_size), ("NaN", math.nan)):
            instance, _ = _started(fut)
            instance.run(1)
            status, _ = _step_then_free(
                fut, instance, instance.time, size, f"fmi2DoStep(h={label})"
            )
            answers.append(f"h={label}: {status_name(status)}")
            if status not in _REFUSED:
                accepted.append(label)
        text = ", ".join(answers)
        if accepted:
            text = f"accepted h = {', '.join(accepted)} ({text})"
        return not accepted, text

    return _probe(ctx, "fmi2DoStep with an invalid step size", probe)


def _fixed_real_parameter(fut: FmuUnderTest):
    for v in fut.md.modelVariables:
        if v.causality == "parameter" and v.variability == "fixed" and v.type == "Real":
            return v
    return None


@register(
    "probe-set-fixed-parameter",
    "probes",
    "fmi2SetReal on a fixed parameter after initialization is refused or ignored with a warning",
    kind="probe",
    clause="FMI 2.0 §2.2.7 (variability = fixed: the value cannot change after initialization) "
    "and §4.2.4 (after initialization fmi2SetReal only on inputs and tunable parameters)",
)
def set_fixed_parameter(ctx: CheckContext) -> Outcome:
    """After initialization set the first fixed Real parameter to another value; read it back."""
    fut = ctx.fmu_under_test()
    parameter = _fixed_real_parameter(fut)
    if parameter is None:
        return Outcome.skip("the FMU has no fixed Real parameter")
    value = other_value(parameter)
    what = f"fmi2SetReal({parameter.name} = {value:.6g}) after initialization"

    def probe(fut: FmuUnderTest) -> tuple[bool, str]:
        instance, _ = _started(fut)
        instance.run(1)
        before = fut.log.messages[:]
        vr = (parameter.valueReference,)
        status = instance.slave.status_of_call(
            "fmi2SetReal", _vr_array(vr), 1, _real_array((value,))
        )
        logged = len(fut.log.messages) > len(before)
        if status in _REFUSED or status == 4:
            answer = _answer(fut, status)
            _free(instance)
            return status != 4, answer
        read = instance.slave.getReal([parameter.valueReference])[0]
        _free(instance)
        applied = read == value
        answer = f"{status_name(status)}, then {parameter.name} reads {read:.6g}"
        if applied:
            return False, answer + " (silently applied)"
        if status == 1 or logged:
            return True, answer + " (ignored with a logged warning)"
        return False, answer + " (ignored without a word)"

    return _probe(ctx, what, probe)


def _vr_array(vrs: tuple[int, ...]):
    from fmpy.fmi2 import fmi2ValueReference

    return (fmi2ValueReference * len(vrs))(*vrs)


def _real_array(values: tuple[float, ...]):
    from fmpy.fmi2 import fmi2Real

    return (fmi2Real * len(values))(*values)
