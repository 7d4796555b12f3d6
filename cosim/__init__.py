"""Co-simulation of FMI 2.0 co-simulation FMUs through fmpy (see ``docs/cosim.md``).

The thin API, in the manner of fmpy's ``simulate_fmu``::

    from cosim import Component, Connection, System, simulate_system
    from cosim.sources import Reference

    result = simulate_system(system, stop_time=100.0, step_size=0.005, output_interval=0.1)

Names are imported lazily, so ``import cosim.sweep`` does not load the master.
"""

from __future__ import annotations

from typing import Any

_EXPORTS = {
    "Component": "cosim.system",
    "Connection": "cosim.system",
    "System": "cosim.system",
    "Master": "cosim.master",
    "RunOutcome": "cosim.master",
    "run_system": "cosim.master",
    "simulate_system": "cosim.master",
    "load_scenario": "cosim.scenario",
    "run_scenario": "cosim.runner",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")
