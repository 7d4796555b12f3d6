"""Checks that the FMU does what its model description declares: start values, ``initial``,
parameters, ``variability``.

FMI 2.0 allows ``fmi2Get*`` only from initialization mode on (§4.2.4, the table of the calling
sequence: not in the instantiated state), so the values an FMU starts from are read right after
``fmi2EnterInitializationMode``, before anything is set. Values are compared as values: a NaN
equals a NaN, 0.0 equals -0.0, and Integers and Booleans are read as numbers.
"""

from __future__ import annotations

from fmpy.fmi1 import FMICallException
from fmpy.model_description import ModelVariable

from .behaviour_checks import _ended, _steps
from .checks import CheckContext, Outcome, register
from .harness import CheckFailure, FmuUnderTest, Instance, describe_call_error, fmt_time
from .model_checks import _listing
from .values import NUMERIC, other_value, same, set_value, shown, start_of

_SETTABLE_TYPES = ("Real", "Float64", "Integer", "Boolean")


def _in_initialization_mode(fut: FmuUnderTest, observed: list[ModelVariable]) -> Instance:
    """A new instance, set up and in initialization mode, nothing set."""
    instance = fut.new_instance(observed)
    instance.instantiate()
    instance.slave.setupExperiment(startTime=fut.start_time)
    instance.slave.enterInitializationMode()
    return instance


def _mismatches(
    variables: list[ModelVariable], expected: list[float], seen: list[float]
) -> list[str]:
    """'name: expected X, read Y' for every variable whose value is not the expected one."""
    return [
        f"{v.name}: expected {shown(v, e)}, read {shown(v, s)}"
        for v, e, s in zip(variables, expected, seen, strict=True)
        if not same(e, s)
    ]


def _failed(what: str, total: int, wrong: list[str], hint: str = "") -> CheckFailure:
    """'k of N <what>: <the first six findings> …<hint>', with every finding as data."""
    shown_ = "; ".join(wrong[:6]) + (" …" if len(wrong) > 6 else "")
    return CheckFailure(f"{len(wrong)} of {total} {what}: {shown_}{hint}", wrong=wrong)


@register(
    "start-values-read-back",
    "behaviour",
    "every variable with a start value (initial exact, or an input) reads it back at first",
    clause="FMI 2.0 §2.2.7 (start: initial = exact means the variable is initialized with its "
    "start value) and §4.2.4 (fmi2Get* is allowed from initialization mode on)",
)
def start_values_read_back(ctx: CheckContext) -> Outcome:
    """In initialization mode, before anything is set, each exact start value reads back."""
    fut = ctx.fmu_under_test()
    declared = [
        v
        for v in ctx.md.modelVariables
        if v.type in NUMERIC and v.start is not None and v.initial != "approx"
    ]
    if not declared:
        return Outcome.skip("no variable with an exact start value")
    instance = _in_initialization_mode(fut, declared)
    seen = instance.observe()
    instance.abandon()  # fmi2FreeInstance is allowed in every state
    wrong = _mismatches(declared, [start_of(v) for v in declared], seen)
    if wrong:
        raise _failed(
            "variables with a start value read another value right after "
            "fmi2EnterInitializationMode (nothing set)",
            len(declared),
            wrong,
        )
    return Outcome.ok(
        f"all {len(declared)} variables with a start value read it back in initialization mode"
    )


@register(
    "initial-exact-outputs",
    "behaviour",
    'outputs declared initial="exact" still hold their start after initialization',
    clause="FMI 2.0 §2.2.7 (initial = exact: initialized with the start value; an output "
    "computed during initialization is calculated or approx and listed in InitialUnknowns, "
    "§2.2.8)",
)
def initial_exact_outputs(ctx: CheckContext) -> Outcome:
    """Read every ``initial="exact"`` output right after ``fmi2ExitInitializationMode``."""
    fut = ctx.fmu_under_test()
    exact = [
        v for v in fut.outputs if v.type in NUMERIC and v.initial == "exact" and v.start is not None
    ]
    if not exact:
        return Outcome.skip('no output declared initial="exact"')
    instance = fut.new_instance(exact)
    instance.start()
    seen = instance.observe()
    instance.close()
    wrong = _mismatches(exact, [start_of(v) for v in exact], seen)
    if wrong:
        raise _failed(
            'outputs declared initial="exact" changed during initialization (read after '
            "fmi2ExitInitializationMode)",
            len(exact),
            wrong,
            '; such an output is initial="calculated" (or "approx") and listed in '
            "<InitialUnknowns>",
        )
    return Outcome.ok(
        f'all {len(exact)} initial="exact" outputs hold their start after initialization'
    )


def _settable(md_variables: list[ModelVariable]) -> list[ModelVariable]:
    return [
        v
        for v in md_variables
        if v.causality == "parameter"
        and v.variability in ("fixed", "tunable")
        and v.type in _SETTABLE_TYPES
    ]


def _set_then_read(
    fut: FmuUnderTest, parameters: list[ModelVariable], values: dict[str, float]
) -> tuple[dict[str, float], dict[str, str]]:
    """Set each parameter before initialization, read all back in initialization mode.

    An instance that refuses a value (an error status: the instance cannot go on) is freed and
    the others are set again in a new one. Returns (name -> value read, name -> refusal).
    """
    pending = list(parameters)
    read: dict[str, float] = {}
    refused: dict[str, str] = {}
    while pending:
        instance = fut.new_instance(pending)
        instance.instantiate()
        for k, v in enumerate(pending):
            try:
                set_value(instance.slave, v, values[v.name])
            except FMICallException as error:
                refused[v.name] = describe_call_error(error, fut.log)
                instance.abandon()
                pending = pending[:k] + pending[k + 1 :]
                break
        else:
            instance.slave.setupExperiment(startTime=fut.start_time)
            instance.slave.enterInitializationMode()
            read.update(zip(instance.names, instance.observe(), strict=True))
            instance.abandon()
            pending = []
    return read, refused


@register(
    "parameters-take-effect",
    "behaviour",
    "a parameter set before initialization reads back the value set",
    clause="FMI 2.0 §2.1.7 (fmi2SetReal/Integer/Boolean set the values of variables, "
    "fmi2Get* return their actual values) and §2.2.7 (causality = parameter: a value the "
    "environment provides; before initialization it may be set when initial = exact)",
)
def parameters_take_effect(ctx: CheckContext) -> Outcome:
    """Each settable parameter gets a value within its min/max other than its start."""
    fut = ctx.fmu_under_test()
    parameters = _settable(ctx.md.modelVariables)
    if not parameters:
        return Outcome.skip("no settable Real, Integer or Boolean parameter")
    values = {v.name: other_value(v) for v in parameters}
    read, refused = _set_then_read(fut, parameters, values)
    checked = [v for v in parameters if v.name in read]
    wrong = [
        f"{v.name}: set {shown(v, values[v.name])} (fmi2OK), read back {shown(v, read[v.name])}"
        for v in checked
        if not same(values[v.name], read[v.name])
    ]
    refusals = (
        f"; refused with an error status: {_listing(list(refused), 4)} (first: "
        f"{next(iter(refused.values()))})"
        if refused
        else ""
    )
    if wrong:
        raise _failed(
            "parameters set before initialization do not read back the value set (read in "
            "initialization mode)",
            len(checked),
            wrong,
            refusals,
        )
    if not checked:
        return Outcome.inconclusive(f"inconclusive: every value was refused{refusals}")
    return Outcome.ok(
        f"{len(checked)} of {len(parameters)} parameters set to another value read it back"
        + refusals
    )


@register(
    "fixed-values-unchanged",
    "behaviour",
    "fixed parameters and constants keep their values during a run",
    clause="FMI 2.0 §2.2.7 (variability = constant: the value never changes; fixed: the value "
    "does not change after initialization)",
)
def fixed_values_unchanged(ctx: CheckContext) -> Outcome:
    """Read every fixed and constant variable after initialization and after every step."""
    fut = ctx.fmu_under_test()
    watched = [
        v
        for v in ctx.md.modelVariables
        if v.type in NUMERIC and v.variability in ("fixed", "constant")
    ]
    if not watched:
        return Outcome.skip("no fixed or constant variable")
    n = _steps(fut, ctx.options.behaviour_steps)
    instance = fut.new_instance(watched)
    instance.start()
    initialized = instance.observe()
    run = instance.run(n)
    instance.close()
    changed = {}
    for t, row in zip(run.times, run.rows, strict=True):
        for v, before, now in zip(watched, initialized, row, strict=True):
            if v.name not in changed and not same(before, now):
                changed[v.name] = (
                    f"{v.name} ({v.causality}, {v.variability}): {shown(v, before)} after "
                    f"initialization, {shown(v, now)} at t={fmt_time(t)}"
                )
    if changed:
        raise _failed(
            "fixed or constant variables changed during the run (expected the value read "
            "after fmi2ExitInitializationMode)",
            len(watched),
            list(changed.values()),
        )
    return Outcome.ok(
        f"{len(watched)} fixed and constant variables unchanged over {len(run.times)} steps"
        + _ended(instance.ended)
    )
