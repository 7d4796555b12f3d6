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
import os
import platform
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from .errors import InputError


class CsvWriter:
    """A result CSV written row chunk by row chunk (same format as :func:`write_result`)."""

    def __init__(self, handle: IO[str], names: Sequence[str]) -> None:
        self.handle = handle
        self.width = len(names)
        csv.writer(handle, quoting=csv.QUOTE_ALL).writerow(list(names))

    def append(self, rows: np.ndarray) -> None:
        """Write a 2-D float array of rows."""
        if len(rows):
            np.savetxt(self.handle, rows.reshape(len(rows), self.width), fmt="%.17g", delimiter=",")


def write_result(path: Path, result: np.ndarray) -> Path:
    """Write a structured result array as CSV (see the module docstring), atomically."""
    names = list(result.dtype.names or ())
    with ResultFiles() as files:
        writer = CsvWriter(files.open(path), names)
        writer.append(result.view(np.float64).reshape(len(result), len(names)))
    return path


PARTIAL = ".partial"
"""Infix of the files of a run that did not reach its end (interrupted): beside the complete."""


def partial_path(target: Path) -> Path:
    """Where the partial result of ``target`` goes: ``velocity.csv`` -> ``velocity.partial.csv``."""
    target = Path(target)
    return target.with_name(f"{target.stem}{PARTIAL}{target.suffix}")


class ResultFiles:
    """Files of one run, written beside their targets and renamed into place together.

    Each :meth:`open` creates ``.<name>.<random>.tmp`` in the target's folder. :meth:`commit`
    (or leaving the ``with`` block normally) renames every file onto its target;
    ``commit(partial=True)`` renames them onto the targets' partial twins instead
    (:func:`partial_path`). :meth:`discard` (or an exception leaving the block) removes them and
    leaves the targets as they were. So an earlier complete result is replaced only by a complete
    new one, and a run that fails before its first step writes nothing.
    """

    def __init__(self) -> None:
        self._files: list[tuple[Path, Path, IO[str]]] = []

    def open(self, target: Path) -> IO[str]:
        """A text handle on a new temporary file for ``target``."""
        target = Path(target)
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, temp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        handle = os.fdopen(fd, "w", newline="")
        self._files.append((target, Path(temp), handle))
        return handle

    def write_text(self, target: Path, text: str) -> None:
        """Write ``text`` as the content of ``target``."""
        self.open(target).write(text)

    def commit(self, *, partial: bool = False) -> list[Path]:
        """Rename every file onto its target (``partial``: onto its partial twin); the paths.

        A complete commit also removes the targets' partial twins, which it supersedes.
        """
        for _, temp, handle in self._files:
            handle.close()
            os.chmod(temp, 0o644)
        written = []
        for target, temp, _ in self._files:
            twin = partial_path(target)
            destination = twin if partial else target
            os.replace(temp, destination)
            if not partial:
                twin.unlink(missing_ok=True)
            written.append(destination)
        self._files.clear()
        return written

    def discard(self) -> None:
        """Remove the temporary files; the targets are untouched."""
        for _, temp, handle in self._files:
            handle.close()
            temp.unlink(missing_ok=True)
        self._files.clear()

    def __enter__(self) -> ResultFiles:
        return self

    def __exit__(self, kind: object, *rest: object) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


class ResultFileError(InputError):
    """A file that is not a result CSV of :func:`write_result` (the message names the file)."""


def read_result(path: Path) -> np.ndarray:
    """Read a CSV written by :func:`write_result` back into a structured array.

    Raises
    ------
    ResultFileError
        For a missing file, a folder, an empty file, a file that is not such a CSV (no header
        starting with ``time``, non-numeric rows) -- one line naming the file.
    """
    path = Path(path)
    if path.is_dir():
        raise ResultFileError(f"{path}: is a folder, not a result CSV")
    if not path.is_file():
        raise ResultFileError(f"{path}: no such result file")
    try:
        with path.open(newline="") as handle:
            names = next(csv.reader(handle), None)
            rest = handle.read()
    except (UnicodeDecodeError, csv.Error):
        raise ResultFileError(f"{path}: not a result CSV (not text)") from None
    if not names:
        raise ResultFileError(f"{path}: empty file, not a result CSV")
    if names[0] != "time":
        raise ResultFileError(
            f"{path}: not a result CSV: its first column is {names[0][:40]!r}, not 'time'"
        )
    dtype = np.dtype([(n, np.float64) for n in names])
    if not rest.strip():  # a run that failed before its first row
        return np.empty(0, dtype=dtype)
    try:
        data = np.loadtxt(io.StringIO(rest), delimiter=",", ndmin=2)
    except ValueError as error:
        detail = str(error).splitlines()[0]
        raise ResultFileError(f"{path}: not a result CSV: {detail}") from None
    if data.shape[1] != len(names):
        raise ResultFileError(
            f"{path}: not a result CSV: {len(names)} columns in the header, "
            f"{data.shape[1]} in the rows"
        )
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


def format_metadata(metadata: Mapping[str, Any]) -> str:
    """``metadata`` as indented JSON text (NaN/inf as strings)."""
    return json.dumps(_json_safe(metadata), indent=2, allow_nan=False) + "\n"


def write_metadata(path: Path, metadata: Mapping[str, Any]) -> Path:
    """Write ``metadata`` as indented JSON (NaN/inf as strings), atomically."""
    with ResultFiles() as files:
        files.write_text(path, format_metadata(metadata))
    return path


def read_metadata(path: Path) -> dict[str, Any]:
    """Read the JSON metadata written by :func:`write_metadata`."""
    return json.loads(Path(path).read_text())


def is_partial(meta: Mapping[str, Any]) -> bool:
    """True for a run that stopped before its end without diverging (interrupted): its numbers
    cover only the time it ran."""
    return bool(meta.get("partial") or meta.get("interrupted"))


def load_runs(results: Path) -> dict[str, dict[str, Any]]:
    """Metadata of every run in ``results`` (by scenario name), its CSV's path as ``"_csv"``.

    A run with a complete result and a partial one (``<name>.partial.json``, an interrupted
    run) is read from the complete one; a run with only a partial one is read from that (and
    :func:`is_partial` says so). Files that are not a run's metadata are skipped.
    """
    runs: dict[str, dict[str, Any]] = {}
    for path in sorted(Path(results).glob("*.json")):
        try:
            meta = read_metadata(path)
        except (ValueError, OSError):
            continue
        csv_path = path.with_suffix(".csv")
        if "scenario" not in meta or not csv_path.is_file():
            continue
        name = meta["scenario"]
        if name not in runs or (is_partial(runs[name]) and not is_partial(meta)):
            runs[name] = {**meta, "_csv": str(csv_path)}
    return runs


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
