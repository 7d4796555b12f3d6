"""Regression against stored reference results, in the manner of the fmi-cross-check rules.

For an FMU ``{model}.fmu`` the reference folder holds, either directly or in ``{model}/``:

``{model}_in.csv``
    Optional input signals (first column ``time``, then Real inputs by name; linear
    interpolation between rows, a repeated time is a jump and the later row holds from then on).
``{model}_ref.csv``
    Expected values of the signals named in its header at its sample times.
``{model}_ref.opt``
    ``StartTime``, ``StopTime``, ``StepSize`` (communication step) and the default tolerances
    ``RelTol`` and ``AbsTol``, one ``Name, value`` pair a line.
``{model}_tol.csv``
    Optional per-signal tolerances: header ``"signal","rtol","atol"``, one row per signal.

CSV files follow the cross-check rules: comma-separated, names double-quoted in the first line,
numbers as C floating-point literals. A sample passes when ``|y - y_ref| <= atol + rtol·|y_ref|``;
the check reports the worst deviation of every signal. ``--update-reference`` rewrites
``_ref.csv`` (and writes ``_ref.opt`` and ``_tol.csv`` when they are missing).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .checks import CheckContext, Outcome, register
from .harness import CheckFailure, Drive, Trajectory, fmt_time

DEFAULT_RTOL = 1e-6
DEFAULT_ATOL = 1e-9


@dataclass(frozen=True)
class ReferenceFiles:
    """The reference files of one model (they need not all exist)."""

    folder: Path
    model: str

    def _path(self, suffix: str) -> Path:
        return self.folder / f"{self.model}{suffix}"

    @property
    def inputs(self) -> Path:
        """``{model}_in.csv``."""
        return self._path("_in.csv")

    @property
    def ref(self) -> Path:
        """``{model}_ref.csv``."""
        return self._path("_ref.csv")

    @property
    def opt(self) -> Path:
        """``{model}_ref.opt``."""
        return self._path("_ref.opt")

    @property
    def tolerances(self) -> Path:
        """``{model}_tol.csv``."""
        return self._path("_tol.csv")


def find_reference(reference_dir: Path, model: str) -> ReferenceFiles | None:
    """Reference files of ``model`` in ``reference_dir`` or ``reference_dir/model`` (or None)."""
    for folder in (reference_dir / model, reference_dir):
        files = ReferenceFiles(folder, model)
        if files.ref.is_file() or files.inputs.is_file():
            return files
    return None


def read_csv(path: Path) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Read a cross-check CSV file.

    Returns
    -------
    names : list of str
        Signal names (the header without the first, time, column).
    times : numpy.ndarray
        Sample times, shape (m,), checked to be non-decreasing.
    values : numpy.ndarray
        Samples, shape (m, len(names)).
    """
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    if not rows:
        raise CheckFailure(f"{path.name} is empty")
    header, body = [name.strip() for name in rows[0]], rows[1:]
    try:
        data = np.array([[float(cell) for cell in row] for row in body if row], dtype=np.float64)
    except ValueError as error:
        raise CheckFailure(f"{path.name}: not a number: {error}") from error
    if data.ndim != 2 or data.shape[0] == 0 or data.shape[1] != len(header):
        raise CheckFailure(f"{path.name}: every row needs {len(header)} numbers")
    times = data[:, 0]
    if np.any(np.diff(times) < 0):
        raise CheckFailure(f"{path.name}: the times in the first column decrease")
    return header[1:], times, data[:, 1:]


def write_csv(path: Path, names: list[str], times: list[float], rows: list[list[float]]) -> None:
    """Write a cross-check CSV file; ``repr`` of a float round-trips exactly."""
    with path.open("w", newline="") as handle:
        handle.write(",".join(f'"{name}"' for name in ["time", *names]) + "\n")
        for t, row in zip(times, rows, strict=True):
            handle.write(",".join(repr(float(v)) for v in (t, *row)) + "\n")


def read_opt(path: Path) -> dict[str, float]:
    """Read ``{model}_ref.opt`` (``Name, value`` lines) and check the required entries."""
    options: dict[str, float] = {}
    for line in path.read_text().splitlines():
        line = line.split("//", 1)[0]  # the rules' examples annotate values with // comments
        parts = [part.strip() for part in line.split(",")]
        if len(parts) == 2 and parts[0]:
            try:
                options[parts[0]] = float(parts[1])
            except ValueError as error:
                raise CheckFailure(f"{path.name}: {line!r} is not 'Name, number'") from error
    missing = [k for k in ("StartTime", "StopTime", "StepSize") if k not in options]
    if missing:
        raise CheckFailure(f"{path.name}: missing {', '.join(missing)}")
    span = options["StopTime"] - options["StartTime"]
    if not (span > 0 and 0 < options["StepSize"] <= span):
        raise CheckFailure(f"{path.name}: need StartTime < StopTime and 0 < StepSize <= span")
    return options


def write_opt(path: Path, options: dict[str, float]) -> None:
    """Write a ``{model}_ref.opt`` file."""
    path.write_text("".join(f"{key}, {value!r}\n" for key, value in options.items()))


def read_tolerances(path: Path, rtol: float, atol: float) -> dict[str, tuple[float, float]]:
    """Per-signal ``(rtol, atol)`` from ``{model}_tol.csv`` (empty if the file is missing)."""
    if not path.is_file():
        return {}
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    table: dict[str, tuple[float, float]] = {}
    for row in rows[1:]:
        if not row:
            continue
        try:
            r = float(row[1]) if len(row) > 1 and row[1].strip() else rtol
            a = float(row[2]) if len(row) > 2 and row[2].strip() else atol
        except ValueError as error:
            raise CheckFailure(f"{path.name}: bad tolerance row {row!r}") from error
        if r < 0 or a < 0:
            raise CheckFailure(f"{path.name}: negative tolerance for {row[0]}")
        table[row[0].strip()] = (r, a)
    return table


def _reference_files(ctx: CheckContext) -> ReferenceFiles | None:
    if not ctx.options.reference:
        return None
    return find_reference(Path(ctx.options.reference), ctx.model_name)


def reference_drive(ctx: CheckContext) -> Drive | None:
    """A :class:`Drive` from ``{model}_in.csv`` when the FMU has reference inputs (else None)."""
    files = _reference_files(ctx)
    if files is None or not files.inputs.is_file():
        return None
    names, times, values = read_csv(files.inputs)
    by_name = {v.name: v for v in ctx.md.modelVariables}
    wrong = [n for n in names if n not in by_name or by_name[n].causality != "input"]
    if wrong:
        raise CheckFailure(f"{files.inputs.name}: not inputs of the FMU: {', '.join(wrong)}")
    not_real = [n for n in names if by_name[n].type != "Real"]
    if not_real:
        raise CheckFailure(f"{files.inputs.name}: only Real inputs supported: {not_real}")
    return Drive(names, [float(v) for v in values[0]], times, values)


def _run(ctx: CheckContext, signals: list[str], options: dict[str, float]) -> Trajectory:
    fut = ctx.fmu_under_test()
    instance = fut.new_instance(fut.variables(signals))
    start, stop, h = options["StartTime"], options["StopTime"], options["StepSize"]
    instance.start(start_time=start)
    trajectory = Trajectory(instance.names, [start], [instance.observe()])
    instance.run(round((stop - start) / h), h=h, record=trajectory)
    instance.close()
    return trajectory


def _update(ctx: CheckContext, files: ReferenceFiles | None) -> Outcome:
    if files is None:
        files = ReferenceFiles(Path(str(ctx.options.reference)) / ctx.model_name, ctx.model_name)
    files.folder.mkdir(parents=True, exist_ok=True)
    if files.opt.is_file():
        options = read_opt(files.opt)
    else:
        de = ctx.md.defaultExperiment
        fut = ctx.fmu_under_test(use_reference_inputs=False)
        options = {
            "StartTime": fut.start_time,
            "StopTime": fut.stop_time,
            "StepSize": fut.step_size,
            "RelTol": float(de.tolerance) if de and de.tolerance else DEFAULT_RTOL,
            "AbsTol": DEFAULT_ATOL,
        }
        write_opt(files.opt, options)
    old = read_csv(files.ref) if files.ref.is_file() else None
    if old is not None:
        signals = old[0]
    else:
        signals = [v.name for v in ctx.md.modelVariables if v.causality == "output"]
    trajectory = _run(ctx, signals, options)
    rtol = options.get("RelTol", DEFAULT_RTOL)
    atol = options.get("AbsTol", DEFAULT_ATOL)
    changes = ""
    data: dict = {"reference": str(files.ref)}
    if old is not None:  # say what the rewrite changes, so it is deliberate
        tolerances = read_tolerances(files.tolerances, rtol, atol)
        try:
            table = compare(trajectory, *old, tolerances, (rtol, atol))
        except CheckFailure as error:
            changes = f"; the old reference did not compare: {error}"
        else:
            moved = [row["signal"] for row in table if not row["passed"]]
            data["signals"] = table
            changes = f"; {len(moved)} of {len(table)} signals had left their tolerance" + (
                f" ({', '.join(moved[:6])})" if moved else ""
            )
    write_csv(files.ref, signals, trajectory.times, trajectory.rows)
    if not files.tolerances.is_file():
        rows = "".join(f'"{name}",{rtol!r},{atol!r}\n' for name in signals)
        files.tolerances.write_text('"signal","rtol","atol"\n' + rows)
    return Outcome(
        "pass",
        f"reference rewritten: {files.ref} ({len(signals)} signals × "
        f"{len(trajectory.times)} samples){changes}",
        data,
    )


def compare(
    trajectory: Trajectory,
    names: list[str],
    times: np.ndarray,
    expected: np.ndarray,
    tolerances: dict[str, tuple[float, float]],
    default: tuple[float, float],
) -> list[dict]:
    """Worst deviation of every signal from its reference, with its tolerance.

    Returns
    -------
    list of dict
        Per signal: ``signal``, ``max_abs_deviation``, ``time`` (of the worst sample),
        ``rtol``, ``atol``, ``worst_ratio`` (deviation over allowed band; > 1 fails), ``passed``.
    """
    run_t = np.asarray(trajectory.times)
    run = trajectory.array()
    if times[-1] > run_t[-1] * (1 + 1e-12) + 1e-12:
        raise CheckFailure(
            f"the run ended at t={fmt_time(run_t[-1])} before the reference ({fmt_time(times[-1])})"
        )
    table = []
    for j, name in enumerate(names):
        rtol, atol = tolerances.get(name, default)
        actual = np.interp(times, run_t, run[:, j])
        ref = expected[:, j]
        both_nan = np.isnan(actual) & np.isnan(ref)
        deviation = np.where(both_nan, 0.0, np.abs(actual - ref))
        deviation = np.where(np.isnan(deviation), math.inf, deviation)
        allowed = atol + rtol * np.abs(np.nan_to_num(ref))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(allowed > 0, deviation / allowed, np.where(deviation > 0, np.inf, 0))
        worst = int(np.argmax(deviation))
        table.append(
            {
                "signal": name,
                "max_abs_deviation": float(deviation[worst]),
                "time": float(times[worst]),
                "rtol": rtol,
                "atol": atol,
                "worst_ratio": float(np.max(ratio)),
                "passed": bool(np.all(deviation <= allowed)),
            }
        )
    return table


@register(
    "regression",
    "regression",
    "outputs match the stored reference within tolerances",
    kind="regression",
)
def regression(ctx: CheckContext) -> Outcome:
    """Run with ``{model}_in.csv`` and compare with ``{model}_ref.csv`` signal by signal."""
    if not ctx.options.reference:
        return Outcome.skip("no --reference folder given")
    files = _reference_files(ctx)
    if ctx.options.update_reference:
        return _update(ctx, files)
    if files is None or not files.ref.is_file():
        raise CheckFailure(
            f"no reference results {ctx.model_name}_ref.csv in {ctx.options.reference} "
            "(create them with --update-reference)"
        )
    if not files.opt.is_file():
        raise CheckFailure(f"{files.opt.name} is missing")
    options = read_opt(files.opt)
    default = (options.get("RelTol", DEFAULT_RTOL), options.get("AbsTol", DEFAULT_ATOL))
    names, times, expected = read_csv(files.ref)
    tolerances = read_tolerances(files.tolerances, *default)
    trajectory = _run(ctx, names, options)
    table = compare(trajectory, names, times, expected, tolerances, default)
    failed = [row for row in table if not row["passed"]]

    def describe(row: dict) -> str:
        return (
            f"{row['signal']} max |Δ|={row['max_abs_deviation']:.3g} at t={fmt_time(row['time'])} "
            f"(tol {row['atol']:g} + {row['rtol']:g}·|ref|)"
        )

    summary = f"{len(names)} signals × {len(times)} samples"
    if failed:
        worst = sorted(failed, key=lambda row: -row["worst_ratio"])
        return Outcome(
            "fail",
            f"{len(failed)} of {summary} out of tolerance: " + "; ".join(map(describe, worst)),
            {"signals": table},
        )
    worst = max(table, key=lambda row: row["worst_ratio"]) if table else None
    if worst is None or worst["max_abs_deviation"] == 0.0:
        return Outcome("pass", f"{summary} identical to the reference", {"signals": table})
    worst_text = f"; worst {describe(worst)}, {worst['worst_ratio']:.2g} of its band"
    return Outcome("pass", f"{summary} within tolerance{worst_text}", {"signals": table})
