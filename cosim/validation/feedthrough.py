"""Declared dependencies against the FMU's direct feedthrough (FMI 2.0 §2.2.8).

``initial-dependencies`` does the same for ``<InitialUnknowns>``: it initializes one instance
per Real input with that input set to another value during initialization, and compares the
initial unknowns among the outputs with those of an instance initialized without the change.

``<ModelStructure><Outputs>`` says for each output on which inputs it depends *directly*: an
``fmi2SetReal`` of such an input changes the output at once, without a step. An output with no
``dependencies`` attribute depends on every input; ``dependencies=""`` on none. The check sets
each Real input to another value and reads the outputs without a step (right after
initialization and again after one step), then sets the input back.

An output that changes with an input its declared dependencies do not list fails. An output
without the attribute that changes with fewer than all inputs is a policy finding: the
declaration is legal, but a host that reads it sees algebraic loops that do not exist.
"""

from __future__ import annotations

from fmpy.model_description import ModelVariable

from .checks import CheckContext, Outcome, register
from .harness import CheckFailure, FmuUnderTest, Instance
from .model_checks import _listing
from .values import NUMERIC, other_value, same, set_value, shown


def _declared(unknowns: list) -> dict[str, set[str] | None]:
    """Unknown name -> names of the variables its dependencies list (None: no attribute)."""
    return {
        unknown.variable.name: (
            None
            if unknown.dependencies is None
            else {variable.name for variable in unknown.dependencies}
        )
        for unknown in unknowns
    }


def _undeclared(found: dict, declared: dict[str, set[str] | None]) -> list[str]:
    """What changed with an input that the declared dependencies do not list."""
    return [
        f"{out} changed ({text}) but its {_listed(declared.get(out))} do not list {name}"
        for (out, name), text in found.items()
        if declared.get(out) is not None and name not in declared[out]
    ]


def _changes(instance: Instance, inputs: list[ModelVariable], values: list[float]) -> dict:
    """(output, input) -> what changed, for every output that moves when one input is set.

    An output that differs between two reads with nothing set in between is not judged.
    """
    base = instance.observe()
    steady = [same(a, b) for a, b in zip(base, instance.observe(), strict=True)]
    found = {}
    for v, value in zip(inputs, values, strict=True):
        nudged = other_value(v, value)
        set_value(instance.slave, v, nudged)
        after = instance.observe()
        set_value(instance.slave, v, value)
        for out, before, now, ok in zip(instance.observed, base, after, steady, strict=True):
            if ok and not same(before, now):
                found[out.name, v.name] = (
                    f"{v.name}: {shown(v, value)} → {shown(v, nudged)}; "
                    f"{out.name}: {shown(out, before)} → {shown(out, now)}"
                )
    return found


def _listed(names: set[str] | None) -> str:
    return (
        "no dependencies attribute"
        if names is None
        else f'dependencies="{" ".join(sorted(names))}"'
    )


@register(
    "dependencies",
    "behaviour",
    "an output that changes with an input without a step lists it in its dependencies",
    clause="FMI 2.0 §2.2.8 (ModelStructure/Outputs: dependencies lists the inputs an output "
    "depends on directly; no attribute means every input, an empty list none)",
)
def dependencies(ctx: CheckContext) -> Outcome:
    """Set each Real input to another value and read the outputs without a step."""
    fut = ctx.fmu_under_test()
    inputs = fut.real_inputs
    outputs = [v for v in fut.outputs if v.type in NUMERIC]
    if not inputs or not outputs:
        return Outcome.skip("no Real input or no output")
    declared = _declared(ctx.md.outputs)
    instance = fut.new_instance(outputs)
    instance.start()
    found = _changes(instance, inputs, fut.drive.at(instance.time))
    instance.run(1)
    instance.set_inputs(instance.time)  # as the next step would
    found.update(
        (key, text)
        for key, text in _changes(instance, inputs, fut.drive.at(instance.time)).items()
        if key not in found
    )
    instance.close()
    undeclared = _undeclared(found, declared)
    if undeclared:
        raise CheckFailure(
            f"{len(undeclared)} direct dependence(s) not declared (an output read without a "
            "step after an input was set): " + "; ".join(undeclared[:4]),
            undeclared=undeclared,
        )
    names = [v.name for v in inputs]
    broad = {
        out.name: sorted({name for (o, name) in found if o == out.name}, key=names.index)
        for out in outputs
        if declared.get(out.name, None) is None
    }
    broad = {out: seen for out, seen in broad.items() if len(seen) < len(inputs)}
    if broad:
        examples = [f"{out} (with {', '.join(seen) or 'none'})" for out, seen in broad.items()]
        raise CheckFailure(
            f"{len(broad)} output(s) declare no dependencies, so each depends directly on all "
            f"{len(inputs)} inputs, but change without a step with fewer: "
            f"{_listing(examples, 4)} (a host sees algebraic loops that do not exist; declare "
            "the dependencies)",
            policy=True,
            broad=broad,
        )
    return Outcome.ok(
        f"{len(inputs)} inputs set without a step: every output that changed lists the input "
        f"({len(found)} direct dependence(s) seen)"
    )


def _initialized(
    fut: FmuUnderTest,
    observed: list[ModelVariable],
    changed: tuple[ModelVariable, float] | None = None,
) -> list[float]:
    """The observed values right after initialization, with ``changed`` = (input, value) set
    in initialization mode after the drive's inputs."""
    instance = fut.new_instance(observed)
    instance.instantiate()
    instance.slave.setupExperiment(startTime=fut.start_time)
    instance.slave.enterInitializationMode()
    instance.set_inputs(fut.start_time)
    if changed is not None:
        set_value(instance.slave, *changed)
    instance.slave.exitInitializationMode()
    values = instance.observe()
    instance.close()
    return values


@register(
    "initial-dependencies",
    "behaviour",
    "an initial unknown that changes with an input set during initialization lists it",
    clause="FMI 2.0 §2.2.8 (ModelStructure/InitialUnknowns: dependencies lists the knowns, "
    "inputs among them, the value after initialization depends on; no attribute means all)",
)
def initial_dependencies(ctx: CheckContext) -> Outcome:
    """One instance per Real input, that input changed in initialization mode."""
    fut = ctx.fmu_under_test()
    unknowns = [u for u in ctx.md.initialUnknowns if u.variable.causality == "output"]
    observed = [u.variable for u in unknowns if u.variable.type in NUMERIC]
    if not fut.real_inputs or not observed:
        return Outcome.skip("no Real input or no output among the InitialUnknowns")
    base = _initialized(fut, observed)
    found = {}
    for v, value in zip(fut.real_inputs, fut.drive.at(fut.start_time), strict=True):
        nudged = other_value(v, value)
        seen = _initialized(fut, observed, (v, nudged))
        for out, before, now in zip(observed, base, seen, strict=True):
            if not same(before, now):
                found[out.name, v.name] = (
                    f"{v.name}: {shown(v, value)} → {shown(v, nudged)}; "
                    f"{out.name}: {shown(out, before)} → {shown(out, now)}"
                )
    undeclared = _undeclared(found, _declared(unknowns))
    if undeclared:
        raise CheckFailure(
            f"{len(undeclared)} dependence(s) of initial unknowns not declared (read after "
            "fmi2ExitInitializationMode, an input set in initialization mode): "
            + "; ".join(undeclared[:4]),
            undeclared=undeclared,
        )
    return Outcome.ok(
        f"{len(fut.real_inputs)} inputs changed during initialization: every initial unknown "
        f"that changed lists the input ({len(found)} dependence(s) seen)"
    )
