"""``neurofmu sweep CAMPAIGN.toml``: run a campaign, print its summary, write its figures."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cosim.metrics import MetricNames
from cosim.options import positive_float, positive_int
from cosim.sweep.campaign import Campaign, CampaignError, load_campaign
from cosim.sweep.engine import run_campaign
from cosim.sweep.execution import DaskExecutor, SerialExecutor, dask_client
from cosim.sweep.plots import plot_campaign
from cosim.sweep.results import ResultStore
from cosim.sweep.runs import expand_runs
from cosim.sweep.summary import format_summary, summarize, write_summary

__all__ = ["build_parser", "main", "resolve_runner"]

#: Override key that ``--stop-time`` sets (the scenario's stop time).
STOP_TIME_KEY = "simulation.stop_time"


def build_parser(prog: str = "neurofmu sweep") -> argparse.ArgumentParser:
    """Argument parser of the sweep command."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Run a robustness campaign (grid and Monte Carlo axes over a base scenario) "
        "on Dask; results resume from the table.",
    )
    parser.add_argument("campaign", type=Path, help="campaign TOML file")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override: plant.D=2 (every run), grid.plant.D=[0,1,2], random.X={...}, "
        "campaign.samples=50, scenario=NAME (repeatable; default: none)",
    )
    parser.add_argument(
        "--stop-time",
        type=positive_float,
        help="stop time of every run, s (default: the scenario's)",
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        help="results table, .parquet or .csv (default: results/sweeps/<name>.parquet)",
    )
    parser.add_argument(
        "--workers",
        "--jobs",
        "-j",
        dest="workers",
        type=positive_int,
        help="local worker processes (default: 2, at most the CPU count); --jobs is the same",
    )
    parser.add_argument(
        "--scheduler", help="address or scheduler file of an existing cluster (default: local)"
    )
    parser.add_argument("--serial", action="store_true", help="run in this process, no Dask")
    parser.add_argument(
        "--dist", type=Path, default=Path("dist"), help="folder of the FMUs (default: dist)"
    )
    parser.add_argument("--retry-errors", action="store_true", help="re-run runs that failed")
    parser.add_argument("--fresh", action="store_true", help="discard existing results first")
    parser.add_argument(
        "--limit", type=positive_int, help="run at most N pending runs, then stop (default: all)"
    )
    parser.add_argument("--dry-run", action="store_true", help="list the runs; run nothing")
    parser.add_argument(
        "--plots", type=Path, help="figures folder (default: <table>-plots beside the table)"
    )
    parser.add_argument("--no-plots", action="store_true", help="do not write figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def resolve_runner(campaign: Campaign, dist: Path = Path("dist")) -> Any:
    """The run function named by ``campaign.runner``.

    ``"synthetic"`` -> :func:`cosim.sweep.synthetic.synthetic_run`; ``"cosim"`` -> a
    :class:`cosim.sweep.scenario_runner.ScenarioRunner` over the FMUs in ``dist``;
    ``"package.module:name"`` -> that attribute.
    """
    name = campaign.runner
    if name == "synthetic":
        from cosim.sweep.synthetic import synthetic_run

        return synthetic_run
    if name == "cosim":
        from cosim.sweep.scenario_runner import ScenarioRunner

        return ScenarioRunner.for_campaign(campaign, dist)
    module, sep, attribute = name.partition(":")
    if not sep:
        raise CampaignError(
            "campaign.runner", f"must be cosim, synthetic or module:callable, got {name!r}"
        )
    try:
        return getattr(importlib.import_module(module), attribute)
    except (ImportError, AttributeError) as exc:
        raise CampaignError("campaign.runner", f"cannot load {name!r} ({exc})") from None


def _check_metric(campaign: Campaign, runner: Any) -> None:
    """An unknown ``campaign.metric`` is an error before any run (runners that list theirs)."""
    known = getattr(runner, "metric_names", None)
    if known is not None and campaign.metric not in known:
        listed = known if isinstance(known, MetricNames) else ", ".join(sorted(known))
        raise CampaignError(
            "campaign.metric", f"unknown metric {campaign.metric!r} (known: {listed})"
        )


def _dry_run(campaign: Campaign, store: ResultStore) -> int:
    done = store.load()
    specs = expand_runs(campaign)
    for spec in specs:
        state = done[spec.key]["status"] if spec.key in done else "pending"
        axes = ", ".join(f"{k}={v}" for k, v in spec.axes.items())
        print(f"{spec.index:5d} {spec.key} {state:<9} {axes}")
    print(f"{len(specs)} runs, {sum(s.key in done for s in specs)} in {store.path}")
    return 0


def _interrupted(campaign: Campaign, store: ResultStore) -> str:
    """The one line a Ctrl-C ends with: how many runs have a row, where, how to resume."""
    keys = {spec.key for spec in expand_runs(campaign)}
    done = sum(1 for key in store.rows if key in keys)
    return (
        f"neurofmu sweep: interrupted; {done}/{len(keys)} runs finished, in {store.path} "
        "(run the same command again to resume)"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``neurofmu sweep`` and ``python -m cosim.sweep``; returns the exit code.

    Exit codes: 0 when every run of the campaign has a row and none is an error (a diverged
    run is a result), 1 when runs remain pending (``--limit``, interrupted), 2 for an invalid
    campaign or option, 3 when the campaign is complete but one or more runs (up to all of
    them) ended with an error: a CI job fails on a partly failed sweep too.
    """
    args = build_parser().parse_args(list(argv) if argv is not None else None)
    overrides = list(args.overrides)
    if args.stop_time is not None:
        overrides.append(f"{STOP_TIME_KEY}={args.stop_time!r}")
    if args.output is not None:
        overrides.append(f"campaign.output={str(args.output)!r}")
    try:
        campaign = load_campaign(args.campaign, overrides)
        expand_runs(campaign)
        store = ResultStore(campaign.output_path())
        if args.dry_run:
            return _dry_run(campaign, store)
        runner = resolve_runner(campaign, args.dist)
        _check_metric(campaign, runner)
        if hasattr(runner, "check"):
            runner.check(campaign)
    except (CampaignError, ValueError, FileNotFoundError) as exc:
        print(f"neurofmu sweep: {exc}", file=sys.stderr)
        return 2
    progress = not args.no_progress and sys.stderr.isatty()
    common = dict(
        store=store,
        progress=progress,
        retry_errors=args.retry_errors,
        fresh=args.fresh,
        limit=args.limit,
    )
    try:
        if args.serial:
            result = run_campaign(campaign, runner, executor=SerialExecutor(), **common)
        else:
            with dask_client(args.scheduler, args.workers) as client:
                executor = DaskExecutor(client, run_timeout=campaign.run_timeout)
                result = run_campaign(campaign, runner, executor=executor, **common)
    except CampaignError as exc:  # e.g. the table belongs to another campaign
        print(f"neurofmu sweep: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(_interrupted(campaign, store), file=sys.stderr)
        return 1
    counts = result.counts()
    print(
        f"{campaign.name}: {len(result.rows)}/{len(result.specs)} runs in {result.path} "
        f"({result.executed} run now in {result.wall_time_s:.1f} s, {result.skipped} resumed; "
        f"{counts['ok']} ok, {counts['diverged']} diverged, {counts['error']} error)"
    )
    summary = summarize(result.rows, campaign.metric, campaign.group_axis)
    print(format_summary(summary, campaign.group_axis))
    stem = result.path.with_suffix("")
    write_summary(summary, stem.with_name(stem.name + ".summary.csv"))
    if not args.no_plots and result.rows:
        outdir = args.plots or stem.with_name(stem.name + "-plots")
        for path in plot_campaign(campaign, result.rows, outdir):
            if path.suffix == ".png":
                print(f"figure: {path}")
    errors = [r for r in result.rows if r.get("status") == "error"]
    for row in errors[:3]:
        print(f"error in run {row['run_index']} ({row['run_key']}): {row['message']}")
    if not result.complete:
        return 1
    if errors:
        print(
            f"neurofmu sweep: {len(errors)} of {len(result.rows)} runs failed with an error "
            "(--retry-errors runs them again)",
            file=sys.stderr,
        )
        return 3
    return 0
