"""Exceptions of the co-simulation layer; each message names the bad file, field or value."""

from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario file, system description or command-line override is invalid.

    Parameters
    ----------
    field : str
        Dotted location of the bad value (``components.plant.parameters.D``), prefixed with
        the file name when known (``pd.toml: simulation.stop_time``).
    reason : str
        What is wrong with it.
    """

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


class InputError(ValueError):
    """A file or folder given to a command is not what it needs (the message names it).

    The CLI reports it in one line and exits 2, like a bad scenario field.
    """


class SimulationError(RuntimeError):
    """The co-simulation could not be set up or an FMU failed outside the stepping loop."""
