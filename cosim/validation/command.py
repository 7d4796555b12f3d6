"""Command line of ``neurofmu validate`` (also ``python -m cosim.validation``)."""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from .checks import GROUPS, Options, load_all
from .report import format_table, write_json, write_junit
from .runner import Stopped, validate_fmu

__all__ = ["build_parser", "main"]

DESCRIPTION = """\
Compliance and regression gate for FMI 2.0 co-simulation FMUs. Every check runs in a fresh
worker process, so a crashing FMU is reported as a failed check. Compliance checks (the FMI 2.0
standard) fail the gate; policy checks (house rules such as units) and probes of the calling
sequence report warnings, and checks that could not take the steps they need report
inconclusive; both fail the gate only with --policy strict. Exit code 0 only when no check
fails (checks that do not apply to an FMU are reported as not applicable); 130 or 143 when
interrupted by SIGINT or SIGTERM (workers killed, temporary files removed)."""


def build_parser(prog: str = "neurofmu validate") -> argparse.ArgumentParser:
    """The argument parser (also used by the co-simulation CLI's ``validate`` subcommand)."""
    parser = argparse.ArgumentParser(prog=prog, description=DESCRIPTION)
    parser.add_argument("fmus", nargs="*", type=Path, metavar="FMU", help="FMUs to validate")
    parser.add_argument(
        "--reference",
        type=Path,
        metavar="DIR",
        help="reference results: DIR/{model}_ref.csv or DIR/{model}/{model}_ref.csv (and "
        "_in.csv, _ref.opt, _tol.csv); without it the regression check is not applicable",
    )
    parser.add_argument(
        "--update-reference",
        action="store_true",
        help="rewrite {model}_ref.csv from this FMU instead of comparing (needs --reference)",
    )
    parser.add_argument("--junit", type=Path, metavar="PATH", help="write a JUnit XML report")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write a JSON report")
    parser.add_argument(
        "--check",
        action="append",
        metavar="NAME",
        help="run only this check or group (repeatable; see --list-checks)",
    )
    parser.add_argument(
        "--skip", action="append", metavar="NAME", help="do not run this check or group"
    )
    parser.add_argument(
        "--jobs",
        "--workers",
        "-j",
        dest="jobs",
        type=int,
        default=1,
        help="worker processes at once (default 1); --workers is the same option",
    )
    parser.add_argument(
        "--timeout", type=float, default=300.0, help="seconds allowed per check (default 300)"
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=Options.behaviour_steps,
        help="communication steps of each behaviour run (default %(default)s)",
    )
    parser.add_argument(
        "--max-steps",
        type=int,
        default=Options.max_steps,
        help="at most this many steps of the default experiment in the smoke run",
    )
    parser.add_argument(
        "--memory-cycles",
        type=int,
        default=Options.memory_cycles,
        help="instantiate/initialize/free cycles of the memory-freed check (default "
        "%(default)s; its bound on the growth does not depend on them)",
    )
    parser.add_argument(
        "--policy",
        choices=("warn", "strict"),
        default="warn",
        help="findings of policy checks and probes: warnings (warn, the default) or failures "
        "(strict; use it on your own FMUs)",
    )
    parser.add_argument(
        "--strict",
        action="store_const",
        const="strict",
        dest="policy",
        help="the same as --policy strict",
    )
    parser.add_argument("--list-checks", action="store_true", help="list the checks and exit")
    parser.add_argument("--quiet", "-q", action="store_true", help="print only the summary")
    return parser


def _select(names: list[str] | None, skip: list[str] | None) -> list[str]:
    registry = load_all()

    def expand(items: list[str]) -> list[str]:
        chosen = []
        for item in items:
            if item in GROUPS:
                chosen += [n for n, c in registry.items() if c.group == item]
            elif item in registry:
                chosen.append(item)
            else:
                raise ValueError(f"unknown check or group {item!r} (see --list-checks)")
        return chosen

    selected = expand(names) if names else list(registry)
    dropped = set(expand(skip or []))
    return [n for n in registry if n in selected and n not in dropped]


def main(argv: list[str] | None = None) -> int:
    """Run ``neurofmu validate``; returns 0 when every check passes, 1 otherwise, 2 on misuse."""
    parser = build_parser()
    args = parser.parse_args(argv)
    registry = load_all()
    if args.list_checks:
        width = max(len(name) for name in registry)
        for name, check in registry.items():
            print(f"{name:<{width}}  {check.group:<10} {check.kind:<10} {check.summary}")
            if check.clause:
                print(f"{'':<{width}}  {check.clause}")
        return 0
    problems = []
    if not args.fmus:
        problems.append("give at least one FMU")
    problems += [f"{fmu}: no such file" for fmu in args.fmus if not fmu.is_file()]
    if args.update_reference and args.reference is None:
        problems.append("--update-reference needs --reference DIR")
    timeout_ok = math.isfinite(args.timeout) and args.timeout > 0
    counts = (args.jobs, args.steps, args.max_steps, args.memory_cycles)
    if min(counts) < 1 or not timeout_ok:
        problems.append(
            "--jobs, --steps, --max-steps, --memory-cycles and --timeout must be positive "
            "(and finite)"
        )
    try:
        checks = _select(args.check, args.skip)
    except ValueError as error:
        problems.append(str(error))
        checks = []
    if problems:
        for problem in problems:
            print(f"neurofmu validate: {problem}", file=sys.stderr)
        return 2
    options = Options(
        reference=str(args.reference.resolve()) if args.reference else None,
        update_reference=args.update_reference,
        behaviour_steps=args.steps,
        max_steps=args.max_steps,
        memory_cycles=args.memory_cycles,
        policy=args.policy,
    )
    reports = []
    try:
        for fmu in args.fmus:
            report = validate_fmu(fmu, checks, options, jobs=args.jobs, timeout=args.timeout)
            reports.append(report)
            if not args.quiet:
                print(format_table([report]))
    except (Stopped, KeyboardInterrupt) as stop:
        signum = stop.signum if isinstance(stop, Stopped) else signal.SIGINT
        print(
            f"neurofmu validate: interrupted by {signal.Signals(signum).name}: workers stopped, "
            "temporary files removed",
            file=sys.stderr,
        )
        return 128 + int(signum)
    if args.junit:
        write_junit(reports, args.junit)
    if args.json:
        write_json(reports, args.json)
    failed = [r.model for r in reports if not r.passed]
    print(
        f"neurofmu validate: {len(reports) - len(failed)} of {len(reports)} FMU(s) passed"
        + (f"; failed: {', '.join(failed)}" if failed else "")
    )
    return 1 if failed else 0
