"""Exceptions of the controller core.

The core raises precise exceptions; the facades (FMU, CLI) translate them into a status and a
log message.
"""

from __future__ import annotations

__all__ = ["ConfigurationError", "InfeasibleDesignError", "NumericalDivergenceError"]


class ConfigurationError(ValueError):
    """A configuration value is invalid.

    Parameters
    ----------
    field : str
        Name of the offending configuration field (e.g. ``"a_matrix"``).
    reason : str
        Why the value is rejected (e.g. ``"must be Hurwitz"``).

    Examples
    --------
    >>> str(ConfigurationError("eta", "must be >= 0"))
    'eta: must be >= 0'
    """

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason

    def __reduce__(self):  # keep the two-argument constructor picklable (worker processes)
        return (type(self), (self.field, self.reason))


class InfeasibleDesignError(ValueError):
    """A matrix equation of the design has no symmetric positive-definite solution.

    Parameters
    ----------
    equation : str
        The equation that failed, with the paper's number (e.g. ``"Riccati (14)"``).
    condition : str
        The condition that does not hold (e.g. ``"frequency condition (13) violated"``).
    """

    def __init__(self, equation: str, condition: str) -> None:
        super().__init__(f"{equation} has no symmetric positive-definite solution: {condition}")
        self.equation = equation
        self.condition = condition

    def __reduce__(self):
        return (type(self), (self.equation, self.condition))


class NumericalDivergenceError(ValueError):
    """An integration step produced a non-finite state (e.g. learning rates far too large for the
    step length). The state passed in is left unchanged, so the caller can report and recover."""
