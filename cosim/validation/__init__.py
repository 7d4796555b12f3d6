"""``neurofmu validate``: a compliance and regression gate for FMI 2.0 co-simulation FMUs.

Checks the archive and the model description (fmpy's validation and our rules), the behaviour
(instantiation, life cycle with the library held loaded, unloading, a clean exit, reset, FMU
state, non-finite inputs, finite outputs), whether the FMU does what its model description
declares (start values, ``initial``, parameters, ``variability``, dependencies, log
categories) and gives back what it takes (memory, the serialisation buffer), probes of the
calling sequence, and regressions against stored reference results, each check in a fresh
worker process. Compliance checks (the FMI 2.0 standard, each citing its clause) fail the gate;
policy checks and probes warn, and checks that could not take their steps are inconclusive,
unless ``Options(policy="strict")``. See ``docs/validate.md``.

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
