"""The campaign results table: one row per run, durable per row, resumable by run key.

Layout on disk for a table ``T`` (``T = results/sweeps/NAME.parquet`` or ``.csv``):

- ``T`` — the table (Parquet with the campaign metadata in its schema metadata, or CSV);
- ``T.journal.jsonl`` — rows finished since the table was last written, one JSON object per
  line, written to the operating system as each run finishes (a run that finished survives a
  kill of the process the next instant) and ``fsync``-ed at least every second (so a crash of
  the machine itself loses at most the last second of rows);
- ``T.meta.json`` — campaign metadata (definition, versions, counts) in readable form.

:meth:`ResultStore.flush` rewrites ``T`` atomically (temporary file + ``os.replace``) from the
table plus the journal and then empties the journal; loading merges both, deduplicating by run
key, so a crash between the two steps loses and duplicates nothing.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["LEADING_COLUMNS", "TRAILING_COLUMNS", "ResultStore", "read_metadata", "read_table"]

#: Columns every row has, first in the table.
LEADING_COLUMNS = ("run_key", "run_index", "scenario", "sample")
#: Columns every row has, last in the table.
TRAILING_COLUMNS = ("status", "message", "wall_time_s", "cpu_time_s", "worker", "parameters")

_METADATA_KEY = b"neurofmu.campaign"
#: Columns that are text in every row (read from CSV as written, even when they look numeric).
_TEXT_COLUMNS = frozenset({"run_key", "scenario", "status", "message", "worker", "parameters"})


def _column_type(values: list[Any]) -> str:
    present = [v for v in values if v is not None]
    if not present:
        return "null"
    if all(isinstance(v, bool) for v in present):
        return "bool"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return "int"
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return "float"
    return "string"


def _as_text(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def _order_columns(rows: list[dict[str, Any]]) -> list[str]:
    seen: dict[str, None] = {}
    for row in rows:
        for name in row:
            seen.setdefault(name, None)
    middle = [c for c in seen if c not in LEADING_COLUMNS and c not in TRAILING_COLUMNS]
    return [*LEADING_COLUMNS, *middle, *TRAILING_COLUMNS]


def _write_parquet(path: Path, rows: list[dict[str, Any]], metadata: Mapping[str, Any]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = _order_columns(rows)
    arrays: dict[str, Any] = {}
    types = {"null": pa.null(), "bool": pa.bool_(), "int": pa.int64(), "float": pa.float64()}
    for name in columns:
        values = [row.get(name) for row in rows]
        kind = _column_type(values)
        if kind == "string":
            values = [None if v is None else _as_text(v) for v in values]
            arrays[name] = pa.array(values, type=pa.string())
        else:
            if kind == "float":
                values = [None if v is None else float(v) for v in values]
            arrays[name] = pa.array(values, type=types[kind])
    table = pa.table(arrays)
    table = table.replace_schema_metadata({_METADATA_KEY: json.dumps(dict(metadata)).encode()})
    pq.write_table(table, path)


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    columns = _order_columns(rows)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for row in rows:
            cells = []
            for name in columns:
                value = row.get(name)
                if value is None:
                    cells.append("")
                elif isinstance(value, bool):
                    cells.append("true" if value else "false")
                elif isinstance(value, float):
                    cells.append(repr(value))  # repr round-trips a float exactly
                else:
                    cells.append(_as_text(value) if not isinstance(value, int) else str(value))
            writer.writerow(cells)


def _parse_cell(text: str) -> Any:
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a results table (Parquet or CSV; journal not included).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    list of dict
        One dict per row, column name to Python value (``None`` where missing).
    """
    path = Path(path)
    if path.suffix == ".csv":
        with path.open(newline="") as handle:
            reader = csv.reader(handle)
            header = next(reader, [])
            return [
                {
                    name: cell if name in _TEXT_COLUMNS else _parse_cell(cell)
                    for name, cell in zip(header, cells, strict=True)
                }
                for cells in reader
            ]
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()


def read_metadata(path: str | Path) -> dict[str, Any]:
    """Campaign metadata stored with a results table (``{}`` if none)."""
    path = Path(path)
    sidecar = path.with_name(path.name + ".meta.json")
    if sidecar.exists():
        return json.loads(sidecar.read_text())
    return {}


class ResultStore:
    """Append-only store of run rows behind a results table.

    Parameters
    ----------
    path : str or Path
        Table path; ``.csv`` selects CSV, anything else Parquet.
    metadata : Mapping, optional
        Campaign metadata written with the table.
    sync_interval : float
        Most seconds between ``fsync`` calls on the journal (each costs milliseconds; every row
        reaches the operating system at once regardless).

    Notes
    -----
    One process writes a given table at a time (the campaign's client); workers never write.
    """

    def __init__(
        self,
        path: str | Path,
        metadata: Mapping[str, Any] | None = None,
        sync_interval: float = 1.0,
    ) -> None:
        self.path = Path(path)
        self.format = "csv" if self.path.suffix == ".csv" else "parquet"
        self.journal_path = self.path.with_name(self.path.name + ".journal.jsonl")
        self.metadata_path = self.path.with_name(self.path.name + ".meta.json")
        self.metadata: dict[str, Any] = dict(metadata or {})
        self.rows: dict[str, dict[str, Any]] = {}
        self._journal: Any = None
        self._unflushed = 0
        self.sync_interval = sync_interval
        self._last_sync = 0.0

    def load(self) -> dict[str, dict[str, Any]]:
        """Read the table and the journal; later rows win. Returns rows by run key."""
        self.rows = {}
        if self.path.exists():
            for row in read_table(self.path):
                self.rows[str(row["run_key"])] = row
        if self.journal_path.exists():
            with self.journal_path.open() as handle:
                for line in handle:
                    line = line.strip()
                    if not line:
                        continue
                    try:
                        row = json.loads(line)
                    except json.JSONDecodeError:
                        continue  # a line cut short by a kill during the write
                    self.rows[str(row["run_key"])] = row
        return self.rows

    def clear(self) -> None:
        """Delete the table, journal and metadata (a fresh campaign)."""
        self.close()
        for path in (self.path, self.journal_path, self.metadata_path):
            path.unlink(missing_ok=True)
        self.rows = {}

    def append(self, row: Mapping[str, Any]) -> None:
        """Record one finished run durably (journal line written through to the OS)."""
        row = dict(row)
        if self._journal is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._journal = self.journal_path.open("a")
        line = json.dumps(row, allow_nan=True)
        self._journal.write(line + "\n")
        self._journal.flush()
        now = time.monotonic()
        if now - self._last_sync >= self.sync_interval:
            os.fsync(self._journal.fileno())
            self._last_sync = now
        self.rows[str(row["run_key"])] = row
        self._unflushed += 1

    @property
    def unflushed(self) -> int:
        """Rows appended since the table was last written."""
        return self._unflushed

    def flush(self, extra_metadata: Mapping[str, Any] | None = None) -> None:
        """Write the table atomically (rows sorted by run index), then empty the journal."""
        if extra_metadata:
            self.metadata.update(extra_metadata)
        rows = sorted(self.rows.values(), key=_sort_key)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if rows:
            tmp = self.path.with_name(f".{self.path.name}.tmp-{os.getpid()}")
            if self.format == "csv":
                _write_csv(tmp, rows)
            else:
                _write_parquet(tmp, rows, self.metadata)
            os.replace(tmp, self.path)
        meta_tmp = self.metadata_path.with_name(self.metadata_path.name + ".tmp")
        meta_tmp.write_text(json.dumps(self.metadata, indent=2, default=str) + "\n")
        os.replace(meta_tmp, self.metadata_path)
        self.close()
        if rows:
            self.journal_path.unlink(missing_ok=True)
        self._unflushed = 0

    def close(self) -> None:
        """Sync and close the journal file (rows already appended stay on disk)."""
        if self._journal is not None:
            self._journal.flush()
            os.fsync(self._journal.fileno())
            self._journal.close()
            self._journal = None


def _sort_key(row: Mapping[str, Any]) -> tuple[float, str]:
    index = row.get("run_index")
    number = float(index) if isinstance(index, int | float) and math.isfinite(index) else math.inf
    return (number, str(row.get("run_key")))
