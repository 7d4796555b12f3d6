"""The results table: exact round trip, durability per row, atomic rewrite."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from cosim.sweep.results import ResultStore, read_table

ROWS = [
    {
        "run_key": "a" * 16,
        "run_index": 0,
        "scenario": "pd",
        "sample": None,
        "plant.D": 0.1 + 0.2,  # not representable in few digits: checks exact float storage
        "tiny": 5e-324,
        "rms_after": 1.0 / 3.0,
        "diverged": False,
        "status": "ok",
        "message": "",
        "wall_time_s": 0.25,
        "worker": "host:1",
        "parameters": '{"plant.D":0.30000000000000004}',
    },
    {
        "run_key": "b" * 16,
        "run_index": 1,
        "scenario": "pd",
        "sample": None,
        "plant.D": 2.0,
        "tiny": None,
        "rms_after": math.nan,
        "diverged": True,
        "status": "diverged",
        "message": "diverged at t = 3 s",
        "wall_time_s": 0.5,
        "worker": "host:2",
        "parameters": "{}",
    },
]


def same(a: object, b: object) -> bool:
    return (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)) or (
        a == b and type(a) is type(b)
    )


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_table_round_trips_values_and_types_exactly(tmp_path: Path, suffix: str) -> None:
    store = ResultStore(tmp_path / f"t{suffix}", {"campaign": {"name": "x"}})
    for row in ROWS:
        store.append(row)
    store.flush()
    back = read_table(store.path)
    assert len(back) == 2
    for original, read in zip(ROWS, back, strict=True):
        for name, value in original.items():
            assert same(read[name], value), (name, read[name], value)


def test_a_row_is_on_disk_as_soon_as_it_is_appended(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "t.parquet")
    store.append(ROWS[0])
    # no flush, no close: another process (a resumed campaign) sees the row
    assert list(ResultStore(tmp_path / "t.parquet").load()) == ["a" * 16]


def test_a_journal_line_cut_short_by_a_kill_is_ignored(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "t.parquet")
    store.append(ROWS[0])
    store.close()
    with store.journal_path.open("a") as handle:
        handle.write('{"run_key": "bbbb')
    assert list(ResultStore(tmp_path / "t.parquet").load()) == ["a" * 16]


def test_flush_moves_the_journal_into_the_table_and_keeps_metadata(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "t.parquet", {"campaign": {"name": "x"}})
    store.append(ROWS[1])
    store.append(ROWS[0])
    store.flush()
    assert not store.journal_path.exists()
    assert [r["run_index"] for r in read_table(store.path)] == [0, 1]
    import pyarrow.parquet as pq

    assert b"neurofmu.campaign" in pq.read_schema(store.path).metadata
    assert '"name": "x"' in store.metadata_path.read_text()
    # rows in both the table and a later journal are deduplicated by key
    again = ResultStore(tmp_path / "t.parquet")
    again.load()
    again.append({**ROWS[0], "wall_time_s": 9.0})
    assert len(ResultStore(tmp_path / "t.parquet").load()) == 2
    assert ResultStore(tmp_path / "t.parquet").load()["a" * 16]["wall_time_s"] == 9.0
