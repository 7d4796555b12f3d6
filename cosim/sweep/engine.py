"""Running a campaign: expand, skip what the table already has, execute, record every run."""

from __future__ import annotations

import contextlib
import datetime as dt
import importlib.metadata
import json
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.sweep.campaign import Campaign, CampaignError
from cosim.sweep.execution import Executor, Runner, RunOutcome, SerialExecutor
from cosim.sweep.results import LEADING_COLUMNS, TRAILING_COLUMNS, ResultStore, read_metadata
from cosim.sweep.runs import RunSpec, canonical_json, expand_runs

__all__ = ["CampaignResult", "make_row", "pending_runs", "run_campaign"]

_RESERVED = {*LEADING_COLUMNS, *TRAILING_COLUMNS}


def _cell(value: Any) -> Any:
    """Table cell for an axis or metric value (lists/tables become JSON text)."""
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return canonical_json(value)


def make_row(spec: RunSpec, outcome: RunOutcome) -> dict[str, Any]:
    """The results-table row of one run.

    Columns: ``run_key, run_index, scenario, sample``, one column per axis (its dotted name),
    one per metric (prefixed ``metric.`` only if it clashes with another column), then
    ``status, message, wall_time_s, cpu_time_s, worker, parameters`` (the run's overrides as
    JSON).
    """
    row: dict[str, Any] = {
        "run_key": spec.key,
        "run_index": spec.index,
        "scenario": spec.scenario,
        "sample": spec.sample,
    }
    for name, value in spec.axes.items():
        if name != "scenario":
            row[name] = _cell(value)
    for name, value in outcome.metrics.items():
        column = f"metric.{name}" if name in _RESERVED or name in row else name
        row[column] = _cell(value)
    row.update(
        status=outcome.status,
        message=outcome.message,
        wall_time_s=outcome.wall_time_s,
        cpu_time_s=outcome.cpu_time_s,
        worker=outcome.worker,
        parameters=canonical_json(spec.parameters),
    )
    return row


def pending_runs(
    specs: list[RunSpec], done: Mapping[str, Mapping[str, Any]], retry_errors: bool = False
) -> list[RunSpec]:
    """Specs that still have to run: not in ``done`` (or in it with an error, if retrying)."""
    out = []
    for spec in specs:
        row = done.get(spec.key)
        if row is None or (retry_errors and row.get("status") == "error"):
            out.append(spec)
    return out


@dataclass
class CampaignResult:
    """Outcome of :func:`run_campaign`.

    Parameters
    ----------
    campaign : Campaign
    specs : list of RunSpec
        All runs of the campaign.
    rows : list of dict
        The campaign's rows (one per spec that has finished, in expansion order).
    executed : int
        Runs executed by this call (the others were already in the table).
    skipped : int
        Runs found in the table and not run again.
    wall_time_s : float
        Wall time of this call's execution phase.
    path : Path
        Results table.
    """

    campaign: Campaign
    specs: list[RunSpec]
    rows: list[dict[str, Any]]
    executed: int
    skipped: int
    wall_time_s: float
    path: Path

    @property
    def complete(self) -> bool:
        """Whether every run of the campaign has a row."""
        return len(self.rows) == len(self.specs)

    def counts(self) -> dict[str, int]:
        """Number of rows per status."""
        out = {"ok": 0, "diverged": 0, "error": 0}
        for row in self.rows:
            out[str(row.get("status"))] = out.get(str(row.get("status")), 0) + 1
        return out


def _versions() -> dict[str, str]:
    out = {}
    for name in ("neurofmu", "fmpy", "pythonfmu", "dask", "distributed", "numpy", "pyarrow"):
        with contextlib.suppress(importlib.metadata.PackageNotFoundError):
            out[name] = importlib.metadata.version(name)
    return out


def _metadata(campaign: Campaign, runner: Runner, n_runs: int) -> dict[str, Any]:
    meta: dict[str, Any] = {
        "campaign": campaign.to_dict(),
        "campaign_text": campaign.text,
        "n_runs": n_runs,
        "versions": _versions(),
    }
    describe = getattr(runner, "metadata", None)
    if callable(describe):
        try:
            meta["runner"] = json.loads(canonical_json(describe()))
        except Exception as exc:  # metadata is informative; never fail the campaign on it
            meta["runner"] = {"error": str(exc)}
    return meta


def _check_same_campaign(campaign: Campaign, store: ResultStore) -> None:
    """Refuse to add runs to a table of another campaign that has the same name.

    A table belongs to the campaign file that started it (or, for a campaign built in code, to
    its name, scenario and runner). The same file may change (more samples, another axis) and
    resume; a different campaign must use its own ``output`` or ``--fresh``.
    """
    previous = read_metadata(store.path).get("campaign")
    if not previous or not (store.path.exists() or store.journal_path.exists()):
        return
    mine = campaign.to_dict()
    if previous.get("source") and mine.get("source"):
        same = Path(previous["source"]).resolve() == Path(mine["source"]).resolve()
    else:
        same = all(previous.get(k) == mine.get(k) for k in ("name", "scenario", "runner"))
    if not same:
        origin = previous.get("source") or f"campaign {previous.get('name')!r}"
        raise CampaignError(
            "campaign.output",
            f"{store.path} holds the runs of another campaign ({origin}); set another output "
            "(-o PATH) or pass --fresh to replace it",
        )


def run_campaign(
    campaign: Campaign,
    runner: Runner,
    *,
    executor: Executor | None = None,
    store: ResultStore | None = None,
    progress: bool = False,
    retry_errors: bool = False,
    fresh: bool = False,
    limit: int | None = None,
    flush_every: int = 50,
    flush_seconds: float = 30.0,
) -> CampaignResult:
    """Run every run of ``campaign`` that the results table does not have yet.

    Parameters
    ----------
    campaign : Campaign
    runner : Runner
        The per-run function (``runner(scenario, parameters) -> metrics``).
    executor : Executor, optional
        Where runs execute; default :class:`~cosim.sweep.execution.SerialExecutor`.
    store : ResultStore, optional
        Results table; default at ``campaign.output_path()``.
    progress : bool
        Show a progress bar over runs (tqdm).
    retry_errors : bool
        Run again the runs whose row has status ``"error"``.
    fresh : bool
        Discard the existing table first.
    limit : int, optional
        Execute at most this many pending runs (the rest stay pending for a later call).
    flush_every, flush_seconds : int, float
        Rewrite the table after this many new rows (or 10% of the table, if more) or seconds;
        each row is durable in the journal as soon as it finishes anyway.

    Returns
    -------
    CampaignResult
    """
    specs = expand_runs(campaign)
    executor = executor or SerialExecutor()
    store = store or ResultStore(campaign.output_path())
    if fresh:
        store.clear()
    else:
        _check_same_campaign(campaign, store)
    done = store.load()
    todo = pending_runs(specs, done, retry_errors)
    if limit is not None:
        todo = todo[: max(limit, 0)]
    store.metadata.update(_metadata(campaign, runner, len(specs)))
    skipped = len(specs) - len(pending_runs(specs, done, retry_errors))
    start = time.perf_counter()
    last_flush = start
    executed = 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(specs), initial=skipped, unit="run", desc=campaign.name)
    try:
        for spec, outcome in executor.map(runner, todo):
            store.append(make_row(spec, outcome))
            executed += 1
            if bar is not None:
                bar.update(1)
                if outcome.status != "ok":
                    bar.set_postfix_str(f"last {outcome.status}: run {spec.index}", refresh=False)
            now = time.perf_counter()
            # rewriting the table costs O(rows): for big tables rewrite after 10% more rows
            every = max(flush_every, len(store.rows) // 10)
            if store.unflushed >= every or now - last_flush >= flush_seconds:
                store.flush()
                last_flush = now
    finally:
        if bar is not None:
            bar.close()
        wall = time.perf_counter() - start
        store.flush({"updated": dt.datetime.now(dt.UTC).isoformat(timespec="seconds")})
        store.close()
    rows = [dict(store.rows[s.key]) for s in specs if s.key in store.rows]
    return CampaignResult(campaign, specs, rows, executed, skipped, wall, store.path)
