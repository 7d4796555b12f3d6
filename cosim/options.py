"""Argument types of every ``neurofmu`` command: a bad number is a one-line usage error.

``argparse`` reports a ``ValueError`` raised by a type function as ``neurofmu run: error:
argument --stop-time: must be a finite number, got 'inf'`` and exits with status 2, before
anything runs. Every numeric option of ``neurofmu``, ``neurofmu sweep`` and ``neurofmu
validate`` uses one of these, so none of them can reach a worker pool or a loop with a value
that would hang it (``--workers -2``) or overflow it (``--stop-time 1e300``).
"""

from __future__ import annotations

import argparse
import math


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def finite_float(text: str) -> float:
    """A finite number (``nan``, ``inf`` refused)."""
    return _number(text)


def positive_float(text: str) -> float:
    """A finite number > 0 (times, intervals, timeouts)."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def _whole_number(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (workers, jobs, steps, dimensions)."""
    return _whole_number(text, 1)


def count(text: str) -> int:
    """An integer >= 0 (counts that may be zero, e.g. QP constraint rows)."""
    return _whole_number(text, 0)
