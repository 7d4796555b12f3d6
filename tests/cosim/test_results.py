"""Result and metadata files: exact CSV round trip, complete metadata, SSP cross-check."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.master import run_system
from cosim.results import read_result, write_result


def test_csv_round_trip_is_exact(tmp_path):
    dtype = [("time", float), ("a.w1[1,2]", float), ("b.x", float)]
    rng = np.random.default_rng(1)
    data = np.zeros(50, dtype=dtype)
    for name in data.dtype.names:
        data[name] = rng.standard_normal(50) * 10.0 ** rng.integers(-20, 20, 50)
    back = read_result(write_result(tmp_path / "r.csv", data))
    assert back.dtype.names == data.dtype.names
    np.testing.assert_array_equal(back.view(float), data.view(float))


def test_an_empty_result_round_trips(tmp_path):
    empty = np.empty(0, dtype=[("time", float), ("a.x", float)])
    back = read_result(write_result(tmp_path / "e.csv", empty))
    assert back.dtype.names == ("time", "a.x")
    assert len(back) == 0


def _write_scenario(tmp_path: Path, fmus: dict[str, Path], extra: str = "") -> Path:
    path = tmp_path / "loop.toml"
    path.write_text(
        f"""
description = "gain and lag"
[simulation]
stop_time = 2.0
step_size = 0.01
output_interval = 0.1
order = ["ctrl", "plant"]
seed = 7
[components.ctrl]
fmu = "{fmus["gain"]}"
parameters = {{ k = 2.0 }}
[components.plant]
fmu = "{fmus["lag"]}"
parameters = {{ a = -1.0, b = 1.5, y0 = 0.5 }}
[sources.ref]
type = "constant"
value = [1.0]
[connections]
"ctrl.y" = "plant.y"
"ctrl.r" = "ref.value[1]"
"plant.u" = "ctrl.u"
[metrics]
theta = "plant.y"
theta_ref = "ref.value"
torque = "ctrl.u"
{extra}
"""
    )
    return path


def test_run_writes_complete_results_and_metadata(tmp_path, test_fmus, capsys):
    scenario = _write_scenario(tmp_path, test_fmus)
    out = tmp_path / "results"
    ssp = tmp_path / "loop.ssp"
    from plant_models.build import build_reference_fmu

    build_reference_fmu(tmp_path / "dist", n=1)  # the SSP carries the sine source as this FMU
    argv = ["run", str(scenario), "--out", str(out), "--no-progress", "--ssp", str(ssp)]
    assert main([*argv, "--dist", str(tmp_path / "dist")]) == 0
    from fmpy.ssp.ssd import read_ssd

    assert {c.name for c in read_ssd(str(ssp)).system.elements} == {"ctrl", "plant", "ref"}
    result = read_result(out / "loop.csv")
    meta = json.loads((out / "loop.json").read_text())
    assert result.dtype.names == ("time", "ref.value[1]", "ctrl.u", "plant.y")
    assert len(result) == 21
    assert result["time"][-1] == 2.0
    for key in (
        "scenario",
        "seed",
        "simulation",
        "components",
        "sources",
        "connections",
        "metrics",
        "versions",
        "diverged",
        "wall_time_s",
        "us_per_step",
    ):
        assert key in meta
    assert meta["seed"] == 7
    assert meta["diverged"] is False
    from fmpy import read_model_description

    for name, fmu in (("ctrl", "gain"), ("plant", "lag")):
        assert meta["components"][name]["guid"] == read_model_description(str(test_fmus[fmu])).guid
    assert meta["components"]["plant"]["parameters"] == {"a": -1.0, "b": 1.5, "y0": 0.5}
    assert meta["versions"]["fmpy"]
    assert meta["connections"]["plant.u"] == "ctrl.u"
    assert meta["columns"] == list(result.dtype.names)
    # steady state of u = 2(1 − y) with y' = −y + 1.5u is y = 0.75, not reached in 2 s
    assert 0.5 < meta["metrics"]["final_error_theta1"] + 1.0 < 0.75


def test_diverged_run_is_written_and_exits_zero(tmp_path, test_fmus, capsys):
    extra = '[divergence]\nbounds = { "plant.y" = 0.6 }\n'
    scenario = _write_scenario(tmp_path, test_fmus, extra)
    out = tmp_path / "results"
    assert main(["run", str(scenario), "--out", str(out), "--no-progress"]) == 0
    meta = json.loads((out / "loop.json").read_text())
    assert meta["diverged"] is True
    assert 0.0 < meta["diverged_at"] < 2.0
    assert "plant.y" in meta["reason"]
    assert "diverged at" in capsys.readouterr().out
    result = read_result(out / "loop.csv")
    assert result["time"][-1] == meta["diverged_at"]


def test_ssp_export_is_run_identically_by_fmpy(tmp_path, lag_loop):
    from fmpy.ssp.simulation import simulate_ssp

    from cosim.sources import Sine
    from cosim.ssp import export_ssp, read_parameter_set, sources_as_fmus
    from cosim.system import System
    from plant_models.build import build_reference_fmu

    base = lag_loop()
    build_reference_fmu(tmp_path, n=1)  # the sine, as the FMU the SSP carries
    system = System(base.components, base.connections, {"ref": Sine((1.0,), 0.7)})
    system = sources_as_fmus(system, tmp_path)
    ssp = export_ssp(system, tmp_path / "loop.ssp", stop_time=5.0, step_size=0.01)
    ref = simulate_ssp(
        str(ssp), stop_time=5.0, step_size=0.01, parameter_set=read_parameter_set(ssp)
    )
    ours = run_system(system, 5.0, 0.01, algorithm="jacobi", ssp_compatible=True).result
    # fmpy's row at t holds the values after the step [t, t + h]: ours at t + h
    n = min(len(ref), len(ours) - 1)
    assert n >= 499
    for name in ("ctrl.u", "plant.y"):
        np.testing.assert_allclose(ref[name][:n], ours[name][1 : n + 1], rtol=0, atol=1e-12)
    assert np.abs(ref["plant.y"]).max() > 0.1  # the comparison is not trivial


@pytest.mark.timeout(120)
@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_ctrl_c_writes_partial_results_beside_the_complete_ones(tmp_path, test_fmus, signame):
    """Ctrl-C or a SIGTERM from outside: the rows so far go to ``loop.partial.*``, the complete
    ``loop.csv``/``.json`` of the run before stay byte for byte, no temporary file is left."""
    import os
    import select
    import signal
    import subprocess
    import sys
    import time

    scenario = _write_scenario(tmp_path, test_fmus)
    out = tmp_path / "results"
    assert main(["run", str(scenario), "--out", str(out), "--no-progress"]) == 0
    complete = {name: (out / name).read_bytes() for name in ("loop.csv", "loop.json")}
    text = scenario.read_text().replace("stop_time = 2.0", "stop_time = 100000.0")
    scenario.write_text(text)
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim.cli", "run", str(scenario), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # wait until the progress bar (shown after 1 s of stepping) appears on stderr
    seen, deadline = "", time.monotonic() + 120
    while "step" not in seen and time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], 1.0)
        if ready:
            seen += os.read(proc.stderr.fileno(), 4096).decode(errors="replace")
    proc.send_signal(getattr(signal, signame))
    _, err = proc.communicate(timeout=60)
    err = seen + err
    assert proc.returncode == 130, err
    assert f"partial results in {out / 'loop.partial.csv'}" in err
    assert f"the complete {out / 'loop.csv'} of an earlier run is kept" in err
    assert {name: (out / name).read_bytes() for name in complete} == complete
    meta = json.loads((out / "loop.partial.json").read_text())
    assert meta["interrupted"] is True
    assert meta["partial"] is True
    assert meta["diverged"] is False
    result = read_result(out / "loop.partial.csv")
    assert 1 < len(result) < 1_000_000
    assert result["time"][-1] == meta["diverged_at"]
    names = ["loop.csv", "loop.json", "loop.partial.csv", "loop.partial.json"]
    assert sorted(p.name for p in out.iterdir()) == names  # no .tmp left


@pytest.mark.timeout(120)
def test_a_run_stopped_by_an_error_keeps_its_rows_beside_the_complete_ones(tmp_path, test_fmus):
    """The reader of the progress bar goes away (its pipe closes): the bar's next write raises
    BrokenPipeError inside the run. The rows so far go to ``loop.partial.*`` marked with the
    error, the complete result of the run before stays, the exit code is not 0."""
    import os
    import select
    import subprocess
    import sys
    import time

    scenario = _write_scenario(tmp_path, test_fmus)
    out = tmp_path / "results"
    assert main(["run", str(scenario), "--out", str(out), "--no-progress"]) == 0
    complete = {name: (out / name).read_bytes() for name in ("loop.csv", "loop.json")}
    scenario.write_text(scenario.read_text().replace("stop_time = 2.0", "stop_time = 100000.0"))
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim.cli", "run", str(scenario), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "COLUMNS": "80"},
    )
    seen, deadline = "", time.monotonic() + 120
    while "step" not in seen and time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], 1.0)
        if ready:
            seen += os.read(proc.stderr.fileno(), 4096).decode(errors="replace")
    assert "step" in seen, "no progress bar appeared"
    proc.stderr.close()  # the bar's reader leaves
    out_text, _ = proc.communicate(timeout=60)
    assert proc.returncode not in (0, 130), out_text
    assert {name: (out / name).read_bytes() for name in complete} == complete
    meta = json.loads((out / "loop.partial.json").read_text())
    assert meta["partial"] is True
    assert meta["interrupted"] is False
    assert meta["diverged"] is False
    assert meta["error"].startswith("stopped by an error in the master: BrokenPipeError")
    result = read_result(out / "loop.partial.csv")
    assert 1 < len(result) < 1_000_000
    assert result["time"][-1] == meta["diverged_at"]


def test_a_complete_commit_supersedes_the_partial_twins_and_a_partial_one_keeps_the_targets(
    tmp_path,
):
    from cosim.results import ResultFiles

    target = tmp_path / "run.csv"
    target.write_text("complete")
    with ResultFiles() as files:
        files.write_text(target, "partial")
        assert files.commit(partial=True) == [tmp_path / "run.partial.csv"]
    assert target.read_text() == "complete"
    assert (tmp_path / "run.partial.csv").read_text() == "partial"
    with ResultFiles() as files:
        files.write_text(target, "newer")
    assert target.read_text() == "newer"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]


def test_plot_and_report_write_figures_and_index(tmp_path, test_fmus, capsys):
    extra = '[report]\ngroup = "X"\ntitle = "gain and lag"\n'
    scenario = _write_scenario(tmp_path, test_fmus, extra)
    out = tmp_path / "results"
    assert main(["run", str(scenario), "--out", str(out), "--no-progress"]) == 0
    assert main(["plot", str(out / "loop.csv"), "--out", str(tmp_path / "fig")]) == 0
    for stem in ("loop_overview", "loop_theta1"):
        for suffix in (".png", ".svg"):
            assert (tmp_path / "fig" / f"{stem}{suffix}").stat().st_size > 1000
    reports = tmp_path / "reports"
    assert main(["report", "--results", str(out), "--out", str(reports), "--name", "t"]) == 0
    index = (reports / "t" / "index.md").read_text()
    assert "| loop |" in index
    assert "figures/loop.png" in index  # one figure per run, named after the run
    assert (reports / "t" / "figures" / "loop.png").stat().st_size > 1000


def test_scenario_metrics_is_a_sweep_runner(tmp_path, test_fmus):
    from cosim.runner import scenario_metrics

    scenario = _write_scenario(tmp_path, test_fmus)
    slow = scenario_metrics(str(scenario), {"ctrl.k": 0.5})
    fast = scenario_metrics(str(scenario), {"ctrl.k": 4.0, "simulation.stop_time": 4.0})
    assert slow["diverged"] is False
    assert fast["steps"] == 400
    # higher gain: smaller steady error 1 − b k/(−a + b k) of the loop y' = −y + 1.5 k (1 − y)
    assert abs(fast["final_error_theta1"]) < abs(slow["final_error_theta1"])
    assert fast["final_error_theta1"] == pytest.approx(-1.0 / (1.0 + 1.5 * 4.0), abs=1e-3)


def test_a_streamed_run_hands_over_bounded_chunks_equal_to_the_kept_result(lag_loop):
    from cosim.master import CHUNK_ROWS, Master

    steps = 2 * CHUNK_ROWS + 123
    chunks: list[np.ndarray] = []
    with Master(lag_loop()) as master:
        kept = master.run(steps * 0.01, 0.01, progress=False)
        streamed = master.run(
            steps * 0.01, 0.01, progress=False, sink=lambda r: chunks.append(r.copy())
        )
    assert len(streamed.result) == 0
    assert streamed.rows == kept.rows == steps + 1
    assert max(len(c) for c in chunks) <= CHUNK_ROWS
    flat = kept.result.view(np.float64).reshape(len(kept.result), -1)
    np.testing.assert_array_equal(np.concatenate(chunks), flat)


_PEAK_MEMORY_PROBE = """
import json, sys, tracemalloc
from cosim.runner import run_scenario
from cosim.scenario import load_scenario
path, out = sys.argv[1], sys.argv[2]
peaks = []
for stop in (100.0, 300.0):  # 10k and 30k rows recorded every step
    scenario = load_scenario(path, ["simulation.output_interval=0.01"], stop_time=stop)
    tracemalloc.start()
    run_scenario(scenario, f"{out}/T{stop:g}", progress=False)
    peaks.append(tracemalloc.get_traced_memory()[1])
    tracemalloc.stop()
print(json.dumps(peaks), flush=True)
# the test FMUs are plain pythonfmu 0.7 FMUs, whose interpreter clean-up at exit can abort the
# process (heap corruption): leave without it, the files are already renamed into place
import os
os._exit(0)
"""


@pytest.mark.timeout(300)
def test_a_written_run_streams_to_disk_in_memory_independent_of_the_horizon(tmp_path, test_fmus):
    """Peak traced memory of ``run_scenario`` with an output folder does not grow with T.

    Measured in a fresh interpreter, as ``neurofmu run`` meets it: inside the long-lived test
    process, garbage and threads left by earlier tests move the traced peak by a few hundred kB.
    """
    import subprocess
    import sys

    from cosim.metrics import compute_metrics
    from cosim.scenario import load_scenario

    path = _write_scenario(tmp_path, test_fmus)
    probe = subprocess.run(
        [sys.executable, "-c", _PEAK_MEMORY_PROBE, str(path), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=240,
        check=True,
    )
    peaks = json.loads(probe.stdout.strip().splitlines()[-1])
    rows_bytes = 20_000 * 4 * 8  # what 20k more rows of 4 columns would take in memory
    assert peaks[1] - peaks[0] < rows_bytes / 4, peaks
    record = json.loads((tmp_path / "T300" / "loop.json").read_text())
    result = read_result(tmp_path / "T300" / "loop.csv")
    assert len(result) == 30_001
    assert result["time"][-1] == 300.0
    # the metrics accumulated chunk by chunk equal those of the file read all at once
    expected = compute_metrics(result, load_scenario(path).metrics)
    for key, value in expected.items():
        written = float(record["metrics"][key])  # the JSON writes a NaN as the string "nan"
        assert written == pytest.approx(value, rel=1e-12, nan_ok=True), key
    # ... and those of the definitions, computed here from the file (no t_change: all "before")
    (ref,) = [n for n in result.dtype.names if n.startswith("ref.value")]
    error = result["plant.y"] - result[ref]
    by_definition = {
        "rms_theta1_before": np.sqrt(np.mean(error**2)),
        "final_error_theta1": error[-1],
        "max_abs_torque": np.abs(result["ctrl.u"]).max(),
    }
    for key, value in by_definition.items():
        assert float(record["metrics"][key]) == pytest.approx(value, rel=1e-12), key


def test_fmu_warnings_are_shown_on_the_console_once_each(tmp_path, test_fmus, capsys):
    """A warning the gain FMU logs at every one of its 200 steps appears once, with its count;
    the JSON keeps the messages as before."""
    scenario = _write_scenario(tmp_path, test_fmus)
    out = tmp_path / "results"
    argv = ["run", str(scenario), "--out", str(out), "--no-progress", "--set", "ctrl.k=-0.5"]
    assert main(argv) == 0
    err = capsys.readouterr().err.splitlines()
    shown = [line for line in err if "negative gain k" in line]
    assert shown == [
        "neurofmu: ctrl [warning] negative gain k: positive feedback (logged 200 times)"
    ]
    assert (
        "ctrl [warning] negative gain k: positive feedback"
        in json.loads((out / "loop.json").read_text())["messages"]
    )


@pytest.mark.timeout(300)
def test_the_paper_presets_divergence_warning_is_shown_when_neuro_d_runs(
    fmu_dist, tmp_path, capsys
):
    argv = ["run", "neuro_d", "--stop-time", "2", "--dist", str(fmu_dist), "--no-progress"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.splitlines()
    known = [line for line in err if "which is known to diverge on a robot" in line]
    assert len(known) == 1
    assert known[0].startswith("neurofmu: controller [warning] this is the paper's printed")
