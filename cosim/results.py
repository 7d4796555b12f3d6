"""Result files: the recorded signals as CSV and the run's metadata as JSON beside it.

``<stem>.csv`` has a header row of quoted signal names (``"time","plant.theta[1]",...``; names
may contain commas, e.g. ``controller.w1[1,2]``) and one row per output interval with every
value written with 17 significant digits (exact round trip of float64). ``<stem>.json`` holds
the metadata (:func:`collect_metadata`) and the metrics.
"""

from __future__ import annotations

import csv
import importlib.metadata
import io
import json
import math
import platform
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def write_result(path: Path, result: np.ndarray) -> Path:
    """Write a structured result array as CSV (see the module docstring)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(result.dtype.names or ())
    flat = result.view(np.float64).reshape(len(result), -1) if len(result) else np.empty((0, 0))
    with path.open("w", newline="") as handle:
        csv.writer(handle, quoting=csv.QUOTE_ALL).writerow(names)
        if len(result):
            np.savetxt(handle, flat, fmt="%.17g", delimiter=",")
    return path


def read_result(path: Path) -> np.ndarray:
    """Read a CSV written by :func:`write_result` back into a structured array."""
    with Path(path).open(newline="") as handle:
        names = next(csv.reader(handle))
        rest = handle.read()
    dtype = np.dtype([(n, np.float64) for n in names])
    if not rest.strip():  # a run that failed before its first row
        return np.empty(0, dtype=dtype)
    data = np.loadtxt(io.StringIO(rest), delimiter=",", ndmin=2)
    out = np.empty(len(data), dtype=dtype)
    out.view(np.float64).reshape(len(data), len(names))[:] = data
    return out


def _json_safe(value: Any) -> Any:
    """Make ``value`` JSON-serialisable (non-finite floats become strings)."""
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_metadata(path: Path, metadata: Mapping[str, Any]) -> Path:
    """Write ``metadata`` as indented JSON (NaN/inf as strings)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_json_safe(metadata), indent=2, allow_nan=False) + "\n")
    return path


def read_metadata(path: Path) -> dict[str, Any]:
    """Read the JSON metadata written by :func:`write_metadata`."""
    return json.loads(Path(path).read_text())


def versions() -> dict[str, str]:
    """Versions of Python, the platform and the packages a result depends on."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for package in ("neurofmu", "fmpy", "numpy", "scipy", "pythonfmu"):
        try:
            out[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            out[package] = "not installed"
    return out


def fmu_info(path: Path) -> dict[str, Any]:
    """GUID, names and generation data of an FMU, read from its model description."""
    from fmpy import read_model_description

    md = read_model_description(str(path), validate=False)
    return {
        "path": str(path),
        "guid": md.guid,
        "model_name": md.modelName,
        "fmi_version": md.fmiVersion,
        "generation_tool": md.generationTool,
        "generation_date": md.generationDateAndTime,
        "size_bytes": Path(path).stat().st_size,
    }
