"""``neurofmu validate``: a compliance and regression gate for FMI 2.0 co-simulation FMUs.

Checks the model description (fmpy's validation and our rules), the behaviour (life cycle,
reset, FMU state, non-finite inputs, finite outputs) and regressions against stored reference
results, each check in a fresh worker process. See ``docs/validate.md``.

Examples
--------
>>> from cosim.validation import main
>>> main(["dist/TwoLinkRobot.fmu", "--reference", "tests/reference"])  # doctest: +SKIP
0
"""

from __future__ import annotations

from .checks import Options
from .command import main
from .runner import CheckResult, FmuReport, validate_fmu

__all__ = ["CheckResult", "FmuReport", "Options", "main", "validate_fmu"]
