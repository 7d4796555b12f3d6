"""The reference-trajectory FMUs that compute the signal sources bit for bit.

``build_fmu.py`` writes ``ReferenceTrajectory.fmu`` (and, with ``--plant``,
``<robot>_reference.fmu``) beside the other FMUs. The SSP export makes each source a component
of it (:func:`cosim.ssp.sources_as_fmus`); the master's C loop (:mod:`cosim.fast_loop`) steps
it in place of the Python source.
"""

from __future__ import annotations

import functools
from pathlib import Path

from fmpy import read_model_description

from .sources import Source


def reference_fmus(dist: Path) -> dict[int, Path]:
    """The reference-trajectory FMUs in ``dist`` by their number of joints (an FMU with the
    parameter ``shape`` and the outputs ``value[i]``: ``build_fmu.py`` writes
    ``ReferenceTrajectory.fmu`` and, with ``--plant``, ``<robot>_reference.fmu``)."""
    fmus = sorted(Path(dist).glob("*.fmu"))
    return dict(_reference_fmus(tuple((fmu, fmu.stat().st_mtime_ns) for fmu in fmus)))


@functools.lru_cache(maxsize=64)
def _reference_fmus(fmus: tuple[tuple[Path, int], ...]) -> tuple[tuple[int, Path], ...]:
    """:func:`reference_fmus` for the files and modification times ``fmus`` (read once)."""
    found: dict[int, Path] = {}
    for fmu, _mtime in fmus:
        try:
            variables = read_model_description(str(fmu), validate=False).modelVariables
        except Exception:  # not an FMU we can read: not a reference FMU either
            continue
        names = {v.name for v in variables}
        values = [name for name in names if name.startswith("value[")]
        if "shape" in names and values and "theta[1]" in names:
            found.setdefault(len(values), fmu)
    return tuple(found.items())


def source_joints(source: Source) -> int:
    """The number of joints of a source: the largest index of its output names."""
    return max(int(name[name.index("[") + 1 : -1]) for name in source.names)
