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

from .harness import CallTracker, Drive, FmuUnderTest, LogCollector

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

Verdict = Literal["pass", "fail", "skip", "error"]
GROUPS = ("model", "behaviour", "regression")


@dataclass(frozen=True)
class Outcome:
    """Result of one check.

    Attributes
    ----------
    verdict : {"pass", "fail", "skip", "error"}
        ``skip`` means not applicable (e.g. a capability the FMU does not claim); ``error``
        means the check itself could not run (a validator problem, not necessarily the FMU's).
    detail : str
        One line for the terminal table; the full text goes to the JUnit and JSON reports.
    data : dict
        JSON-safe figures (e.g. the worst deviation per signal).
    """

    verdict: Verdict
    detail: str
    data: dict = field(default_factory=dict)

    @classmethod
    def ok(cls, detail: str, **data: object) -> Outcome:
        """A passed check."""
        return cls("pass", detail, dict(data))

    @classmethod
    def skip(cls, detail: str) -> Outcome:
        """A check that does not apply to this FMU."""
        return cls("skip", detail)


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
    """

    reference: str | None = None
    update_reference: bool = False
    behaviour_steps: int = 50
    max_steps: int = 20_000


@dataclass
class CheckContext:
    """What a check gets: the FMU, its extracted folder and model description, the options."""

    fmu: Path
    unzip_dir: Path
    md: ModelDescription
    tracker: CallTracker
    options: Options
    log: LogCollector = field(default_factory=LogCollector)

    @property
    def model_name(self) -> str:
        """The FMU's file name without extension, as in the fmi-cross-check layout."""
        return self.fmu.stem

    def fmu_under_test(self, drive: Drive | None = None, use_reference_inputs: bool = True):
        """An :class:`FmuUnderTest` driven by the reference inputs when there are any."""
        if drive is None and use_reference_inputs:
            from .regression import reference_drive

            drive = reference_drive(self)
        return FmuUnderTest(self.unzip_dir, self.md, self.tracker, drive, self.log)


CheckFunction = Callable[[CheckContext], Outcome]


@dataclass(frozen=True)
class Check:
    """A registered check."""

    name: str
    group: str
    summary: str
    function: CheckFunction


REGISTRY: dict[str, Check] = {}


def register(name: str, group: str, summary: str) -> Callable[[CheckFunction], CheckFunction]:
    """Decorator adding a check function to :data:`REGISTRY` under ``name``."""
    if group not in GROUPS:
        raise ValueError(f"group: must be one of {GROUPS}, got {group!r}")

    def decorate(function: CheckFunction) -> CheckFunction:
        if name in REGISTRY:
            raise ValueError(f"check {name!r} registered twice")
        REGISTRY[name] = Check(name, group, summary, function)
        return function

    return decorate


def load_all() -> dict[str, Check]:
    """Import every check module (registering its checks); the registry ordered by group."""
    from . import behaviour_checks, model_checks, regression  # noqa: F401

    ordered = sorted(REGISTRY.values(), key=lambda check: GROUPS.index(check.group))
    return {check.name: check for check in ordered}
