"""The check registry: every check has a stable name, a group, a one-line summary and a function.

A check function takes a :class:`CheckContext` and returns an :class:`Outcome`; it fails by
raising :class:`~cosim.validation.harness.CheckFailure` (or by letting an fmpy
``FMICallException`` escape, which is reported with the FMU's last log message). The functions
run inside a worker process (:mod:`cosim.validation.worker`), one fresh process per check.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from fmpy.model_description import ModelDescription

from .harness import CallTracker, CheckFailure, Drive, FmuUnderTest, LogCollector

__all__ = [
    "GROUPS",
    "REGISTRY",
    "Check",
    "CheckContext",
    "Options",
    "Outcome",
    "Verdict",
    "register",
]

Verdict = Literal["pass", "fail", "warn", "inconclusive", "skip", "not-run", "error"]
Kind = Literal["compliance", "policy", "probe", "regression"]
GROUPS = ("model", "behaviour", "probes", "regression")
KINDS = ("compliance", "policy", "probe", "regression")


@dataclass(frozen=True)
class Outcome:
    """Result of one check.

    Attributes
    ----------
    verdict : {"pass", "fail", "warn", "inconclusive", "skip", "not-run", "error"}
        ``skip`` means not applicable (e.g. a capability the FMU does not claim); ``not-run``
        that a defect reported by another check prevented it (e.g. no instance); ``error``
        means the check itself could not run (a validator problem, not necessarily the FMU's);
        ``inconclusive`` that the check could not take the steps it needs (a step the FMU
        completed only in part) and so has not passed. A worker returns ``fail``; the runner
        turns a policy finding into ``warn``, and keeps ``inconclusive``, unless the policy is
        strict (then both fail).
    detail : str
        One line for the terminal table; the full text goes to the JUnit and JSON reports.
    data : dict
        JSON-safe figures (e.g. the worst deviation per signal).
    policy : bool or None
        For a failure: True for a finding of house policy (a warning by default), False for one
        that always fails (a crash, a hang, a corrupted later run), None for the check's kind.
    """

    verdict: Verdict
    detail: str
    data: dict = field(default_factory=dict)
    policy: bool | None = None

    @classmethod
    def ok(cls, detail: str, **data: object) -> Outcome:
        """A passed check."""
        return cls("pass", detail, dict(data))

    @classmethod
    def skip(cls, detail: str) -> Outcome:
        """A check that does not apply to this FMU."""
        return cls("skip", detail)

    @classmethod
    def inconclusive(cls, detail: str, **data: object) -> Outcome:
        """A check that could not take the steps it needs: it has not passed."""
        return cls("inconclusive", detail, dict(data))

    @classmethod
    def not_run(cls, detail: str) -> Outcome:
        """A check prevented by a defect that another check reports."""
        return cls("not-run", detail)

    @classmethod
    def failed(cls, error: CheckFailure) -> Outcome:
        """The failure a check raised, with its figures and its policy flag."""
        return cls("fail", str(error), error.data, error.policy)


@dataclass(frozen=True)
class Options:
    """Settings shared by all checks of one validation run (JSON-serialisable).

    Attributes
    ----------
    reference : str or None
        Folder with reference results (``{model}_ref.csv`` etc., directly or in ``{model}/``).
    update_reference : bool
        Rewrite the reference results instead of comparing against them.
    behaviour_steps : int
        Communication steps of the short runs of the behaviour checks.
    max_steps : int
        Upper bound on the steps of the smoke run over the default experiment.
    memory_cycles : int
        Instantiate/initialise/free cycles of the memory check.
    policy : {"warn", "strict"}
        ``warn``: findings of policy checks and probes are warnings, and inconclusive checks
        stay inconclusive, neither failing the gate; ``strict``: they fail it.
    """

    reference: str | None = None
    update_reference: bool = False
    behaviour_steps: int = 50
    max_steps: int = 20_000
    memory_cycles: int = 64
    policy: Literal["warn", "strict"] = "warn"


@dataclass
class CheckContext:
    """What a check gets: the FMU, its extracted folder and model description, the options.

    ``log`` sees every call of the logger during the check; ``partial_steps`` collects why a
    run ended on a step the FMU completed only in part (see :class:`FmuUnderTest`).
    """

    fmu: Path
    unzip_dir: Path
    md: ModelDescription | None
    tracker: CallTracker
    options: Options
    log: LogCollector = field(default_factory=LogCollector)
    partial_steps: list[str] = field(default_factory=list)

    @property
    def model_name(self) -> str:
        """The FMU's file name without extension, as in the fmi-cross-check layout."""
        return self.fmu.stem

    def fmu_under_test(
        self,
        drive: Drive | None = None,
        use_reference_inputs: bool = True,
        hold_library: bool = True,
    ):
        """An :class:`FmuUnderTest` driven by the reference inputs when there are any.

        With ``hold_library`` the FMU's shared library stays loaded for the whole check (an
        extra handle on it), as in a simulator that keeps it loaded for a session.
        """
        if drive is None and use_reference_inputs:
            from .regression import reference_drive

            drive = reference_drive(self)
        return FmuUnderTest(
            self.unzip_dir,
            self.md,
            self.tracker,
            drive,
            self.log,
            hold_library=hold_library,
            partial_steps=self.partial_steps,
        )


CheckFunction = Callable[[CheckContext], Outcome]


@dataclass(frozen=True)
class Check:
    """A registered check.

    Attributes
    ----------
    kind : {"compliance", "policy", "probe", "regression"}
        ``compliance``: the FMI 2.0 standard (a failure fails the gate); ``policy``: a house
        rule; ``probe``: a call out of sequence a robust FMU refuses; ``regression``: the FMU's
        own reference results (a failure fails the gate). Findings of policy checks and probes
        are warnings unless ``--policy strict``; a crash, a hang or a corrupted later run fails
        whatever the kind.
    clause : str
        The clause of the FMI 2.0 standard the check rests on ("" for policy checks).
    in_process : bool
        Runs in the validator's process: it only reads the archive, never loads the binary.
    clean_exit : bool
        Its worker leaves through a normal interpreter exit (finalisers, static destructors).
    needs_steps : bool
        Judges runs of the FMU: when one of them ends on a step the FMU completed only in part,
        the check is inconclusive instead of passing (see the worker).
    """

    name: str
    group: str
    summary: str
    function: CheckFunction
    kind: Kind = "compliance"
    clause: str = ""
    in_process: bool = False
    clean_exit: bool = False
    needs_steps: bool = True


REGISTRY: dict[str, Check] = {}


def register(
    name: str,
    group: str,
    summary: str,
    kind: Kind = "compliance",
    clause: str = "",
    in_process: bool = False,
    clean_exit: bool = False,
    needs_steps: bool = True,
) -> Callable[[CheckFunction], CheckFunction]:
    """Decorator adding a check function to :data:`REGISTRY` under ``name``."""
    if group not in GROUPS:
        raise ValueError(f"group: must be one of {GROUPS}, got {group!r}")
    if kind not in KINDS:
        raise ValueError(f"kind: must be one of {KINDS}, got {kind!r}")
    if kind == "compliance" and not clause:
        raise ValueError(f"check {name!r}: a compliance check names the clause it rests on")

    def decorate(function: CheckFunction) -> CheckFunction:
        if name in REGISTRY:
            raise ValueError(f"check {name!r} registered twice")
        REGISTRY[name] = Check(
            name, group, summary, function, kind, clause, in_process, clean_exit, needs_steps
        )
        return function

    return decorate


def load_all() -> dict[str, Check]:
    """Import every check module (registering its checks); the registry ordered by group."""
    from . import (  # noqa: F401
        archive,
        behaviour_checks,
        declaration_checks,
        feedthrough,
        logger_check,
        model_checks,
        probes,
        regression,
        resource_checks,
    )

    modules = (
        "archive",
        "model_checks",
        "behaviour_checks",
        "declaration_checks",
        "feedthrough",
        "resource_checks",
        "logger_check",
        "probes",
        "regression",
    )

    def order(check: Check) -> tuple[int, int]:  # independent of the order of imports
        return GROUPS.index(check.group), modules.index(check.function.__module__.split(".")[-1])

    ordered = sorted(REGISTRY.values(), key=order)
    return {check.name: check for check in ordered}
