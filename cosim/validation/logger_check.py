"""The FMU's use of the host's logger, watched during every check.

Every worker's :class:`~cosim.validation.harness.LogCollector` records the calls of the logger
with a NULL ``instanceName``, ``category`` or ``message`` (a C host that builds a string from
one crashes) and the categories used. The worker adds that use to its result
(``data["logger"]``); the runner then judges the ``logger-calls`` check over the use seen in
every check of the run, its own life cycle with all declared categories enabled included.
"""

from __future__ import annotations

from collections.abc import Mapping

from fmpy.model_description import ModelDescription

from .behaviour_checks import _steps
from .checks import CheckContext, Outcome, register
from .harness import LogCollector
from .model_checks import _listing

LOGGER_CHECK = "logger-calls"


def logger_use(log: LogCollector, md: ModelDescription | None) -> dict:
    """The malformed calls and the undeclared categories ``log`` saw ({} when all was well)."""
    declared = {category.name for category in md.logCategories} if md is not None else set()
    undeclared = {name: n for name, n in sorted(log.categories.items()) if name not in declared}
    use: dict = {}
    if log.malformed_calls:
        use["malformed"] = list(log.malformed)
        use["malformed_calls"] = log.malformed_calls
    if undeclared:
        use["undeclared"] = undeclared
    return use


def judge(uses: Mapping[str, dict], declared: int) -> Outcome:
    """The verdict on the logger use of several checks (check name -> :func:`logger_use`, {}
    for a check that saw nothing wrong).

    A NULL argument fails whatever the policy; a category that ``<LogCategories>`` (with
    ``declared`` categories) does not declare is a policy finding.
    """
    malformed = {name: use["malformed"] for name, use in uses.items() if use.get("malformed")}
    undeclared: dict[str, int] = {}
    for use in uses.values():
        for category, n in use.get("undeclared", {}).items():
            undeclared[category] = undeclared.get(category, 0) + n
    watched = f"the logger watched in {len(uses)} check(s)"
    if malformed:
        calls = sum(use.get("malformed_calls", 0) for use in uses.values())
        first_check, found = next(iter(malformed.items()))
        return Outcome(
            "fail",
            f"{calls} logger call(s) with a NULL argument (expected a string for "
            f"instanceName, category and message), in {_listing(list(malformed), 6)}; first, in "
            f"{first_check}: {found[0]}",
            {"malformed": malformed},
            policy=False,
        )
    if undeclared:
        listed = ", ".join(f"{category!r} ({n}×)" for category, n in undeclared.items())
        return Outcome(
            "fail",
            f"categories not declared in <LogCategories> ({declared} declared) used: {listed}",
            {"undeclared": undeclared},
            policy=True,
        )
    return Outcome.ok(
        f"every logger call had an instance name, a declared category and a message ({watched})"
    )


@register(
    LOGGER_CHECK,
    "behaviour",
    "every logger call has an instance name, a category and a message; categories are declared",
    clause="FMI 2.0 §2.1.5 (fmi2CallbackLogger: instanceName, category and message are "
    "strings, message a printf format) and §2.2.4 (LogCategories: the categories of the "
    "messages, selected with fmi2SetDebugLogging)",
    needs_steps=False,  # judges the logger's use, however long the runs were
)
def logger_calls(ctx: CheckContext) -> Outcome:
    """A life cycle with every declared category enabled; the runner adds the other checks."""
    fut = ctx.fmu_under_test()
    instance = fut.new_instance()
    instance.instantiate()
    categories = [category.name for category in ctx.md.logCategories]
    instance.slave.setDebugLogging(True, categories)
    instance.restart()  # set up the experiment and initialize
    instance.run(_steps(fut, ctx.options.behaviour_steps))
    instance.close()
    return judge({LOGGER_CHECK: logger_use(ctx.log, ctx.md)}, len(categories))
