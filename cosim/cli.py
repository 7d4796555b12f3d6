"""The ``neurofmu`` command line: build, list, run, plot, report, validate, sweep, demo.

Errors are one line (``neurofmu: error: pd.toml: simulation.stop_time: must be > 0``) with a
non-zero exit code; results written before an error are kept. A diverged run is a result:
``run`` reports it and exits 0.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from .errors import InputError, ScenarioError, SimulationError

DEMO_SCENARIOS = (
    "identification",
    "weight_search",
    "pd_b",
    "neuro_b",
    "neuro_b_frozen",
    "pd_matched",
    "pd_c",
    "neuro_c",
    "pd_d",
    "neuro_d",
    "velocity",
    "velocity_frozen",
    "velocity_b",
    "velocity_b_frozen",
    "velocity_c",
    "velocity_c_frozen",
    "velocity_d",
    "velocity_d_frozen",
    "pd_velocity",
    "pd_matched_velocity",
    "pd_matched_velocity_b",
    "pd_matched_velocity_c",
    "pd_matched_velocity_d",
    "pd_gravity_velocity",
    "velocity_noisy",
    "velocity_b_noisy",
)

#: The paper's arm as a URDF: ``two_link_baseline.fmu``, its model-based baselines (nominal model,
#: PD + gravity compensation or computed torque), is built from it when a scenario needs it.
TWO_LINK_URDF = Path(__file__).resolve().parents[1] / "plant_models" / "robots" / "two_link.urdf"
MODEL_BASED_FMU = "two_link_baseline.fmu"


def _build_model_based(scenario: Any) -> None:
    """Build ``two_link_baseline.fmu`` into the scenario's dist folder if it uses it and it is
    missing (a second or two); any other FMU is the user's to build."""
    for component in scenario.system.components:
        fmu = Path(component.fmu)
        if fmu.name == MODEL_BASED_FMU and not fmu.is_file():
            import build_fmu
            from plant_models.build import build_baseline_fmu

            print(f"neurofmu: building {fmu} (model-based baselines of {TWO_LINK_URDF.name})")
            build_fmu.validate(build_baseline_fmu(TWO_LINK_URDF, fmu.parent))


def _fail(message: str, code: int = 2) -> int:
    """Print the one-line error (a stderr nobody reads any more changes nothing) and return
    the exit code."""
    with contextlib.suppress(OSError):
        print(f"neurofmu: error: {message}", file=sys.stderr)
    return code


def _cmd_build(args: argparse.Namespace) -> int:
    import build_fmu

    argv = ["--dist", str(args.dist)] + [a for n in args.only or () for a in ("--only", n)]
    if args.n is not None:
        argv += ["--n", str(args.n)]
    if args.n_constraints is not None:
        argv += ["--n-constraints", str(args.n_constraints)]
    argv += ["--preset", args.preset]
    if args.compensator is not None:
        argv += ["--compensator", args.compensator]
    argv += [a for urdf in args.plant for a in ("--plant", str(urdf))]
    return build_fmu.main(argv)


def _cmd_design(args: argparse.Namespace) -> int:
    from .design import probe_plant, propose, write_design

    fmu = Path(args.fmu)
    if not fmu.is_file():
        return _fail(f"{fmu}: no such FMU file")
    probe = probe_plant(fmu, poses=args.poses, spread=args.spread, seed=args.seed)
    design = propose(probe)
    n = len(design.torque_limit)
    print(f"{fmu.name}: {n} joints, {len(probe.poses)} poses within theta0 ± {args.spread:g} rad")
    print(f"  eigenvalues of M(q)^-1: {design.lambda_min:.4g} .. {design.lambda_max:.4g}")
    print("  max |G_i(q)| (N.m):     " + ", ".join(f"{g:.4g}" for g in design.gravity_max))
    print("  torque limits (N.m):    " + ", ".join(f"{v:g}" for v in design.torque_limit))
    print(f"  proposal: W2_0 = {design.w2_scale:g}·I, r = {design.r:g}, A = {design.a:g}·I, "
          f"lambda_outer = {design.lambda_outer:g}·I, torque_limit = the plant's")  # fmt: skip
    for joint in design.weak_joints:
        print(f"  warning: joint {joint} carries more gravity load than its torque limit")
    out = Path(args.out) if args.out else Path(f"design_{fmu.stem}.toml")
    print(f"wrote {write_design(design, out, fmu.name)}")
    return 0


def _cmd_list(args: argparse.Namespace) -> int:
    from .scenario import list_scenarios, read_scenario_data

    rows = []
    for path in list_scenarios():
        data = read_scenario_data(path)
        stop = data.get("simulation", {}).get("stop_time", "?")
        rows.append((path.stem, f"T = {stop} s", str(data.get("description", ""))))
    name_width = max(len(r[0]) for r in rows)
    stop_width = max(len(r[1]) for r in rows)
    for name, stop, description in rows:
        print(f"{name:<{name_width}}  {stop:>{stop_width}}  {description}")
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from .info import describe

    path = Path(args.fmu)
    if not path.is_file():
        return _fail(f"{path}: no such FMU file")
    import zipfile

    try:
        text = describe(path)
    except (zipfile.BadZipFile, KeyError) as error:
        return _fail(f"{path}: not a readable FMU ({error})")
    except Exception as error:  # fmpy's reader: a malformed modelDescription.xml
        return _fail(f"{path}: not a readable FMU: {str(error).splitlines()[0]}")
    print(text)  # a reader that leaves early (`| head`) ends in main's BrokenPipeError
    return 0


def _print_metrics(name: str, metrics: dict) -> None:
    keys = [
        "rms_theta1_before",
        "rms_theta2_before",
        "rms_theta1_after",
        "rms_theta2_after",
        "max_abs_torque",
        "max_w2_distance",
        "dead_zone_fraction",
        "us_per_step",
    ]
    from .study.report_format import fmt

    print(f"{name}: " + ", ".join(f"{k} = {fmt(metrics.get(k))}" for k in keys))


def _print_warnings(counted: dict[str, int]) -> None:
    """Each warning the FMUs logged, once, with how often it was logged when more than once."""
    for line, count in counted.items():
        times = f" (logged {count} times)" if count > 1 else ""
        print(f"neurofmu: {line}{times}", file=sys.stderr)


def _print_loop_note(settings: dict) -> None:
    """Why the run took the Python loop, when it was not asked for (10× slower)."""
    note = settings.get("loop_note", "")
    if settings.get("loop") == "python" and note != "simulation.loop = python":
        print(f"neurofmu: note: the Python stepping loop ran: {note}", file=sys.stderr)


def _cmd_run(args: argparse.Namespace) -> int:
    from .master import check_loadable
    from .runner import run_scenario
    from .scenario import load_scenario

    scenario = load_scenario(
        args.scenario, args.set or (), stop_time=args.stop_time, dist=args.dist
    )
    for note in scenario.notes:
        print(f"neurofmu: note: {note}", file=sys.stderr)
    _build_model_based(scenario)
    if args.ssp is not None:
        from .ssp import export_scenario

        export_scenario(scenario, args.ssp, args.dist)
        print(f"wrote {args.ssp} (a self-contained SSP 1.0: docs/cosim.md, 'SSP export')")
    where = scenario.path.name if scenario.path else scenario.name
    sim = scenario.simulation
    try:
        check_loadable(scenario.system, sim.start_time, sim.step_size)
        record = run_scenario(scenario, args.out, progress=not args.no_progress)
    except ScenarioError as error:
        raise ScenarioError(f"{where}: {error.field}", error.reason) from None
    except SimulationError as error:
        return _fail(f"{where}: {error}; nothing written, earlier results kept", 1)
    _print_warnings(record.outcome.warnings)
    _print_loop_note(record.outcome.settings)
    _print_metrics(scenario.name, record.metrics)
    if record.outcome.diverged:
        print(
            f"{scenario.name}: diverged at t = {record.outcome.diverged_at} s: "
            f"{record.outcome.reason}"
        )
    print("wrote " + ", ".join(str(p) for p in record.files))
    if record.outcome.error:
        return _fail(f"{where}: {record.outcome.reason}; {_partial_files(record)}", 1)
    if record.partial:
        return _fail(_interrupted_message(record), 130)
    return 0


def _partial_files(record: Any) -> str:
    """Where a partial run's results went, and whether a complete one is kept."""
    complete = record.csv.parent / f"{record.scenario.name}.csv"
    kept = f"; the complete {complete} of an earlier run is kept" if complete.is_file() else ""
    return f"partial results in {record.csv} and {record.json.name}{kept}"


def _interrupted_message(record: Any) -> str:
    """An interrupted run's time and where its partial results went."""
    at = record.outcome.diverged_at
    when = f" at t = {at} s" if at is not None else ""
    return f"interrupted{when}; {_partial_files(record)}"


def _cmd_ssp(args: argparse.Namespace) -> int:
    from .scenario import load_scenario
    from .ssp import export_scenario

    scenario = load_scenario(
        args.scenario, args.set or (), stop_time=args.stop_time, dist=args.dist
    )
    export_scenario(scenario, args.output, args.dist)
    print(f"wrote {args.output} (a self-contained SSP 1.0: docs/cosim.md, 'SSP export')")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from .results import read_result
    from .study.plots import plot_overview, plot_tracking

    path = Path(args.result)
    result = read_result(path)  # both files are read before any figure is drawn
    runs = [(path.stem, result)]
    if args.baseline:
        runs.append((Path(args.baseline).stem, read_result(Path(args.baseline))))
    if not len(result):
        return _fail(f"{path}: no rows to plot (the run failed before its first step)")
    out = Path(args.out) if args.out else path.parent / "figures"
    written = plot_overview(result, out / f"{path.stem}_overview", title=path.stem)
    for joint in (1, 2):
        written += plot_tracking(runs, joint, out / f"{path.stem}_theta{joint}", title=path.stem)
    for p in written:
        print(f"wrote {p}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from .study.report import require_runs, write_report

    results = Path(args.results)
    out = Path(args.out) / (args.name or results.resolve().name)
    require_runs(results)
    index = write_report(results, out, title=args.title, force=args.force)
    print(f"wrote {index}")
    return 0


#: Sub-commands with a command line of their own: ``neurofmu NAME ARGS`` is ``NAME.main(ARGS)``.
_DELEGATED = {"validate": "cosim.validation", "sweep": "cosim.sweep"}


def _cmd_delegated(args: argparse.Namespace) -> int:
    import importlib

    return int(importlib.import_module(_DELEGATED[args.command]).main(list(args.rest)))


def _run_one(job: tuple[str, str, str]) -> tuple[str, dict, float]:
    from .runner import run_scenario
    from .scenario import load_scenario

    name, dist, out = job
    started = time.perf_counter()
    scenario = load_scenario(name, dist=Path(dist))
    record = run_scenario(scenario, Path(out), progress=False, keep_failures=True)
    return scenario.name, record.metrics, time.perf_counter() - started


def _cmd_fmu_python(args: argparse.Namespace) -> int:
    import json
    import subprocess

    from fmu_controller.fmu import neurofmu_python_record as python_record

    try:
        record = python_record.record_of(args.python)
    except (OSError, RuntimeError, subprocess.TimeoutExpired) as error:
        return _fail(f"--python {args.python}: {error}")
    print(json.dumps(record, indent=2))
    reason = python_record.problem(record)
    return 0 if reason is None else _fail(reason, 1)


def _cmd_demo(args: argparse.Namespace) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from .study.report import claim_report_folder, write_report

    started = time.perf_counter()
    dist = Path(args.dist)
    out = Path(args.out)
    report = Path(args.reports) / "paper"
    # before anything: a report folder of other results is refused now, not minutes later
    claim_report_folder(out, report, force=args.force)
    if not (dist / "NeuroController.fmu").is_file() or not (dist / "TwoLinkRobot.fmu").is_file():
        import build_fmu

        if build_fmu.main(["--dist", str(dist)]):
            return _fail("building the FMUs failed", 1)
    names = list(args.only or DEMO_SCENARIOS)
    if args.learning_map is None:
        args.learning_map = not args.only
    if args.arm is None:
        args.arm = not args.only
    jobs = [(name, str(dist), str(out)) for name in names]
    # longest first so that two workers finish together
    from .scenario import load_scenario

    loaded = {n: load_scenario(n, dist=dist) for n in names}
    for scenario in loaded.values():
        _build_model_based(scenario)
    cost = {n: _estimated_steps(s) for n, s in loaded.items()}
    jobs.sort(key=lambda j: -cost[j[0]])
    failures = 0
    print(f"demo: {len(jobs)} scenarios on {args.jobs} worker(s) -> {out}", flush=True)
    from tqdm import tqdm

    bar = tqdm(total=len(jobs), desc="demo", unit="run", disable=None)
    done = [0]  # scenarios finished (a disabled bar does not count)
    with bar, _heartbeat(bar, started, lambda: f"{done[0]}/{len(jobs)} scenarios done"):
        if args.jobs > 1:
            with ProcessPoolExecutor(max_workers=args.jobs) as pool:
                futures = {pool.submit(_run_one, job): job[0] for job in jobs}
                for future in _as_completed(futures):
                    failures += _report_one(futures[future], future, write=bar.write)
                    done[0] += 1
                    bar.update()
        else:
            for job in jobs:
                failures += _report_one(job[0], None, job, write=bar.write)
                done[0] += 1
                bar.update()
    if args.learning_map:
        from .study.learning_map import run_learning_map

        print("demo: learning map (cosim/campaigns/learning_matters.toml)", flush=True)
        try:
            run_learning_map(
                dist, out / "learning_map", workers=args.jobs, progress=sys.stderr.isatty()
            )
        except (ScenarioError, SimulationError, OSError, ValueError) as error:
            print(f"demo: learning map: error: {error}", flush=True)
            failures += 1
    if args.arm:
        from .study.arm_report import ARM_SCENARIOS, run_arm_scenarios

        print(f"demo: the 6-joint arm, {len(ARM_SCENARIOS)} ur5_* scenarios -> {out / 'arm'}")
        failures += run_arm_scenarios(dist / "ur5", out / "arm")
    index = write_report(out, report, title="Reproduction of Section 4", force=args.force)
    print(f"wrote {index}; demo took {time.perf_counter() - started:.0f} s", flush=True)
    return 1 if failures else 0


#: Seconds between the demo's progress lines when stderr is not a terminal (no bar there).
HEARTBEAT_SECONDS = 30.0


@contextlib.contextmanager
def _heartbeat(
    bar: Any, started: float, state: Callable[[], str], every: float | None = None
) -> Iterator[None]:
    """Keep the demo's progress visible while scenarios run (a run can take minutes).

    On a terminal the bar is redrawn every second, so its elapsed time moves from the start;
    elsewhere (a CI log) a line ``demo: 3/17 scenarios done, 95 s`` is printed every
    :data:`HEARTBEAT_SECONDS`.
    """
    import threading

    every = HEARTBEAT_SECONDS if every is None else every
    stop = threading.Event()

    def tick() -> None:
        last = time.perf_counter()
        while not stop.wait(1.0 if not bar.disable else min(every, 1.0)):
            now = time.perf_counter()
            if not bar.disable:
                bar.refresh()
            elif now - last >= every:
                print(f"demo: {state()}, {now - started:.0f} s", flush=True)
                last = now

    thread = threading.Thread(target=tick, name="demo-progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def _as_completed(futures: dict):
    from concurrent.futures import as_completed

    return as_completed(futures)


def _report_one(
    name: str,
    future: object,
    job: tuple[str, str, str] | None = None,
    write: Callable[[str], None] = print,
) -> int:
    try:
        if future is not None:
            name, metrics, wall = future.result()  # type: ignore[attr-defined]
        else:
            name, metrics, wall = _run_one(job)  # type: ignore[arg-type]
    except (ScenarioError, SimulationError, OSError) as error:
        write(f"demo: {name}: error: {error}")
        return 1
    if metrics.get("failed"):  # a scenario of the demo that cannot start is an error of the demo
        write(f"demo: {name}: error: could not start: {metrics.get('reason', '')}")
        return 1
    state = f"stopped at {metrics['diverged_at']} s" if metrics.get("diverged") else "completed"
    write(f"demo: {name}: {state} in {wall:.1f} s")
    return 0


def _estimated_steps(scenario: object) -> float:
    sim = scenario.simulation  # type: ignore[attr-defined]
    steps = (sim.stop_time - sim.start_time) / sim.step_size
    if scenario.kind == "weight_search":  # type: ignore[attr-defined]
        ws = scenario.weight_search  # type: ignore[attr-defined]
        steps = ws["loops"] * ws["window"] / sim.step_size
    return steps


EXAMPLES = """\
examples:
  neurofmu build                                  # four FMUs: 2 controllers, robot, reference
  neurofmu list                                   # the scenarios of Section 4
  neurofmu run pd_b --stop-time 100               # results/pd_b.csv + .json
  neurofmu run velocity_d --set plant.D=2         # override a parameter (D acts from 480 s)
  neurofmu info dist/NeuroController.fmu          # every variable, parameters grouped
  neurofmu plot results/pd_b.csv                  # PNG + SVG figures
  neurofmu report                                 # reports/results/index.md from results/
  neurofmu sweep cosim/campaigns/monte_carlo.toml --jobs 2
  neurofmu validate dist/NeuroController.fmu --junit report.xml
  neurofmu demo                                   # the paper's experiment, about 5 minutes

Each command has its own help: neurofmu COMMAND -h.
"""


def _version() -> str:
    import importlib.metadata

    try:
        return importlib.metadata.version("neurofmu")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - not installed
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``neurofmu``."""
    from build_fmu import COMPENSATORS, PRESETS, TARGETS

    from .options import count, positive_float, positive_int

    parser = argparse.ArgumentParser(
        prog="neurofmu",
        description="Co-simulate the neurocontroller and robot FMUs (fmpy).",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"neurofmu {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def dist_option(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--dist", type=Path, default=Path("dist"), help="folder of the FMUs (default: dist)"
        )

    def jobs_option(p: argparse.ArgumentParser, default: int) -> None:
        p.add_argument(
            "--jobs",
            "--workers",
            "-j",
            dest="jobs",
            type=positive_int,
            default=default,
            help=f"worker processes (default: {default}); --workers is the same option",
        )

    p = sub.add_parser("build", help="build the FMUs into dist/ (build_fmu.py)")
    dist_option(p)
    p.add_argument(
        "--n", type=positive_int, default=None, help="controller state dimension (default: 2)"
    )
    p.add_argument(
        "--n-constraints",
        type=count,
        default=None,
        help="rows of the QP constraint A0 (U1 + U) <= B0 (default: 0)",
    )
    p.add_argument(
        "--only",
        action="append",
        choices=TARGETS,
        help="build only this FMU (repeatable; default: all)",
    )
    p.add_argument(
        "--preset",
        choices=PRESETS,
        default="paper",
        help="parameter defaults of the controller FMUs (default: paper, the printed "
        "position-level configuration; velocity: the one to use on a robot, see docs/fmu.md)",
    )
    p.add_argument(
        "--compensator",
        choices=COMPENSATORS,
        default=None,
        help="compensator of the velocity preset (default: local_optimal)",
    )
    p.add_argument(
        "--plant",
        action="append",
        default=[],
        metavar="URDF",
        help="build a serial-arm plant FMU <robot>.fmu and its model-based baselines "
        "<robot>_baseline.fmu from this URDF (repeatable; default: none; alone, only these are "
        "built)",
    )
    p.set_defaults(func=_cmd_build)

    p = sub.add_parser(
        "design",
        help="propose W2_0, r, gains and torque limits for an arm plant FMU (probed through FMI)",
        description="Probe an arm plant FMU (inputs tau[i], outputs ddtheta[i], parameters "
        "theta0[i]) at poses around its theta0: M(q)^-1 and G(q) through FMI only, then propose "
        "the velocity-level exact compensator's W2_0, r, A, lambda_outer and torque limits "
        "(docs/serial_arm.md, 'Choosing the weights and gains'), written as a scenario base.",
    )
    p.add_argument("fmu", help="the plant FMU")
    p.add_argument("--poses", type=positive_int, default=50, help="poses probed (default: 50)")
    p.add_argument(
        "--spread",
        type=float,
        default=1.0,
        help="poses uniform within theta0 ± SPREAD rad (default: 1.0)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the poses (default: 0)")
    p.add_argument(
        "--out", default=None, help="scenario base to write (default: design_<plant>.toml)"
    )
    p.set_defaults(func=_cmd_design)

    p = sub.add_parser("list", help="list the scenarios")
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser("info", help="print an FMU's interface: variables, parameters, units")
    p.add_argument("fmu", type=Path, help="any FMI 2.0 FMU")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("run", help="run a scenario, write results/<name>.csv and .json")
    p.add_argument("scenario", help="scenario name (see list) or path of a TOML file")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override, e.g. plant.D=2 or components.plant.fmu=my_robot.fmu (repeatable; "
        "default: none)",
    )
    p.add_argument(
        "--stop-time",
        type=positive_float,
        default=None,
        help="override the stop time, s (default: the scenario's)",
    )
    dist_option(p)
    p.add_argument(
        "--out", type=Path, default=Path("results"), help="results folder (default: results)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--ssp", type=Path, help="also export the system as an SSP 1.0 archive (default: none)"
    )
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser(
        "ssp", help="write a scenario as a self-contained SSP 1.0 archive (every FMU inside)"
    )
    p.add_argument("scenario", help="scenario name (neurofmu list) or TOML file")
    p.add_argument(
        "-o", "--output", type=Path, required=True, help="the .ssp file to write (no default)"
    )
    p.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override (repeatable; default: none)"
    )
    p.add_argument(
        "--stop-time",
        type=positive_float,
        default=None,
        help="the archive's stop time, s (default: the scenario's)",
    )
    dist_option(p)
    p.set_defaults(func=_cmd_ssp)

    p = sub.add_parser("plot", help="figures of a result CSV")
    p.add_argument("result", help="results/<name>.csv")
    p.add_argument(
        "--baseline", help="a second result CSV to overlay, e.g. the PD run (default: none)"
    )
    p.add_argument("--out", help="output folder (default: figures/ beside the result)")
    p.set_defaults(func=_cmd_plot)

    p = sub.add_parser("report", help="write reports/<name>/index.md from a results folder")
    p.add_argument("--results", default="results", help="results folder (default: results)")
    p.add_argument("--out", default="reports", help="folder of the reports (default: reports)")
    p.add_argument(
        "--name",
        default=None,
        help="report folder under --out (default: the results folder's name, so that reports "
        "of different results folders never overwrite one another)",
    )
    p.add_argument(
        "--force", action="store_true", help="replace a report made from another results folder"
    )
    p.add_argument(
        "--title",
        default="Reproduction of Section 4",
        help="heading of the report (default: Reproduction of Section 4)",
    )
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser("validate", help="validate FMUs (neurofmu validate -h)", add_help=False)
    p.add_argument("rest", nargs=argparse.REMAINDER)
    p.set_defaults(func=_cmd_delegated, command="validate")

    p = sub.add_parser("sweep", help="parameter sweeps (neurofmu sweep -h)", add_help=False)
    p.add_argument("rest", nargs=argparse.REMAINDER)
    p.set_defaults(func=_cmd_delegated, command="sweep")

    p = sub.add_parser(
        "fmu-python",
        help="what NeuroController.fmu learns from NEUROFMU_PYTHON=PYTHON in a non-Python host",
        description="Print the record (libpython, home, version, site-packages of numpy, scipy "
        "and daqp) that NeuroController.fmu reads from an interpreter named by NEUROFMU_PYTHON; "
        "exit 1 if that interpreter cannot serve the FMU.",
    )
    p.add_argument("--python", default=sys.executable, help="interpreter (default: this one)")
    p.set_defaults(func=_cmd_fmu_python)

    p = sub.add_parser("demo", help="build if needed, run the paper's experiment, write the report")
    dist_option(p)
    p.add_argument(
        "--out",
        type=Path,
        default=Path("results/demo"),
        help="results folder (default: results/demo)",
    )
    p.add_argument(
        "--reports",
        type=Path,
        default=Path("reports"),
        help="the report goes to REPORTS/paper (default: reports)",
    )
    p.add_argument(
        "--force", action="store_true", help="replace a report made from another results folder"
    )
    jobs_option(p, 2)
    p.add_argument(
        "--only", action="append", help="run only this scenario (repeatable; default: all)"
    )
    p.add_argument(
        "--learning-map",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="run the 'where learning matters' sweep (default: on without --only)",
    )
    p.add_argument(
        "--arm",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="run the 6-joint arm (UR5) experiment into OUT/arm, with its FMUs in DIST/ur5, for "
        "the report's section 'A 6-joint arm' (default: on without --only)",
    )
    p.set_defaults(func=_cmd_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``neurofmu`` console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in _DELEGATED:  # their own options, -h included, reach them untouched
        args = argparse.Namespace(func=_cmd_delegated, command=argv[0], rest=argv[1:])
    else:
        args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (ScenarioError, InputError) as error:
        return _fail(str(error))
    except SimulationError as error:
        return _fail(str(error), 1)
    except KeyboardInterrupt:
        return _fail("interrupted; results written so far are kept", 130)
    except BrokenPipeError:  # `neurofmu info X | head`: the reader left, that is all
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as error:  # one line; NEUROFMU_DEBUG=1 shows the traceback
        import os

        if os.environ.get("NEUROFMU_DEBUG"):
            raise
        first = str(error).splitlines()[0] if str(error) else ""
        return _fail(f"{type(error).__name__}: {first} (NEUROFMU_DEBUG=1 for details)", 1)


if __name__ == "__main__":
    sys.exit(main())
