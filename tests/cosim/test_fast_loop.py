"""The C stepping loop reproduces the Python loop bit for bit, in every ending.

Each comparison runs the same system twice in one :class:`Master`, once with
``loop="python"`` (the readable reference) and once with ``loop="fast"``, and compares
everything the run produced: the recorded rows byte for byte (NaN patterns included), how and
when it ended, the steps, the reason, the FMUs' messages. The expected values are the Python
loop's, never the C loop's own.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import ScenarioError
from cosim.fast_loop import FastLoopError, build_library
from cosim.master import INTERRUPTED, Master
from cosim.scenario import SCENARIO_DIR, load_scenario
from plant_models.build import build_baseline_fmu, build_reference_fmu
from plant_models.serial_arm import ROBOTS

SCENARIOS = sorted(p.stem for p in SCENARIO_DIR.glob("[a-z]*.toml"))
ARMS = ("ur5", "panda")  # the arms of the built-in scenarios (their names' prefix)
HORIZON = 2.0  # s of every scenario: past the position-level divergence of neuro_d (0.52 s)
NATIVE = "components.controller.fmu='NeuroControllerNative.fmu'"


@pytest.fixture(scope="module")
def dists(
    tmp_path_factory: pytest.TempPathFactory,
    plant_fmu: Path,
    controller_fmu: Path,
    native_fmu: Path,
    arm_dist,
) -> dict[str, Path]:
    """The FMUs of every built-in scenario: the two-link ones (the session's plant and
    controllers, the reference FMU, the model-based baselines of the two-link URDF, which
    neurofmu run builds when a scenario needs them), and each arm's folder."""
    two_link = tmp_path_factory.mktemp("dist-two-link")
    for fmu in (plant_fmu, controller_fmu, native_fmu):
        shutil.copy(fmu, two_link / fmu.name)
    build_reference_fmu(two_link)
    build_baseline_fmu(ROBOTS / "two_link.urdf", two_link)
    return {"two_link": two_link, **{robot: arm_dist(robot) for robot in ARMS}}


def _scenario(name: str, dists: dict[str, Path], *overrides: str):
    robot = name.split("_")[0]
    dist = dists.get(robot, dists["two_link"])
    return load_scenario(name, [f"simulation.stop_time={HORIZON}", *overrides], dist=dist)


def _run(master: Master, scenario, loop: str, **options):
    sim = scenario.simulation
    return master.run(
        sim.stop_time,
        sim.step_size,
        options.pop("output_interval", sim.output_interval),
        start_time=sim.start_time,
        algorithm=options.pop("algorithm", sim.algorithm),
        progress=False,
        loop=loop,
        **options,
    )


def assert_same_run(python, fast) -> None:
    """Every product of the two runs is identical (the rows byte for byte)."""
    assert python.settings["loop"] == "python"
    assert fast.settings["loop"] == "fast", fast.settings.get("loop_note")
    assert fast.result.dtype == python.result.dtype
    assert fast.result.tobytes() == python.result.tobytes()
    for field in ("steps", "reason", "diverged", "diverged_at", "interrupted", "error", "rows"):
        assert getattr(fast, field) == getattr(python, field), field
    assert fast.messages == python.messages
    assert fast.warnings == python.warnings


@pytest.mark.timeout(900)
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("name", SCENARIOS)
def test_every_built_in_scenario_runs_bit_for_bit_as_in_the_python_loop(
    dists, name: str, algorithm: str
):
    scenario = _scenario(name, dists, f"simulation.algorithm={algorithm!r}")
    with Master(scenario.system) as master:
        python = _run(master, scenario, "python")
        fast = _run(master, scenario, "fast")
    assert_same_run(python, fast)
    assert python.steps > 0


def test_the_endings_of_the_built_in_scenarios_include_a_divergence(dists):
    """The comparison above covers the diverged ending: neuro_d (the paper's printed
    position-level configuration) diverges within the horizon."""
    scenario = _scenario("neuro_d", dists)
    with Master(scenario.system) as master:
        python = _run(master, scenario, "python")
        fast = _run(master, scenario, "fast")
    assert python.diverged
    assert python.diverged_at < HORIZON
    assert_same_run(python, fast)


def test_an_unbounded_divergence_ends_in_the_same_fmu_error(dists):
    """Without bounds neuro_d runs until an FMU refuses the non-finite values it is given:
    the FMU-error ending, with the FMU's own message, in both loops."""
    scenario = _scenario("neuro_d", dists, "divergence.bounds={}", "simulation.stop_time=20.0")
    with Master(scenario.system) as master:
        python = _run(master, scenario, "python")
        fast = _run(master, scenario, "fast")
    assert python.diverged
    assert "returned" in python.reason or "not finite" in python.reason
    assert_same_run(python, fast)


def _runs_with_sink(dists, algorithm: str, on_chunk) -> dict[str, tuple[object, np.ndarray]]:
    """velocity_d for 6 s recorded at every step, in both loops, its rows streamed to a sink
    that keeps them and calls ``on_chunk(master, chunks_so_far)``: loop → (outcome, rows)."""
    scenario = _scenario("velocity_d", dists, NATIVE, "simulation.stop_time=6.0")
    runs = {}
    with Master(scenario.system) as master:
        for loop in ("python", "fast"):
            received: list[np.ndarray] = []

            def sink(rows: np.ndarray, _received=received) -> None:
                _received.append(rows.copy())
                on_chunk(master, len(_received))

            outcome = _run(
                master, scenario, loop, algorithm=algorithm, output_interval=0.001, sink=sink
            )
            runs[loop] = (outcome, np.concatenate(received))
    return runs


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_stop_requested_from_the_sink_ends_both_loops_at_the_same_step(dists, algorithm):
    """Recording every step, the sink receives the first chunk (4096 rows) and asks the
    master to stop, as Ctrl-C does: the run ends interrupted one step later in both loops,
    with the same rows handed over and kept."""
    runs = _runs_with_sink(dists, algorithm, lambda master, _chunks: master.stop())
    (python, python_rows), (fast, fast_rows) = runs["python"], runs["fast"]
    assert python.interrupted
    assert python.reason == INTERRUPTED
    assert python.steps == 4096  # the chunk's last row is t_4095, then one step
    assert_same_run(python, fast)
    assert fast_rows.tobytes() == python_rows.tobytes()


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_an_error_in_the_sink_ends_both_loops_at_the_last_recorded_row(dists, algorithm):
    """The sink fails on the first chunk it is handed (a full disk, then space again): both
    loops stop there, marked as an error, with the same rows, handed over once more."""

    def disk_full_once(_master, chunks: int) -> None:
        if chunks == 1:
            raise OSError(28, "No space left on device")

    runs = _runs_with_sink(dists, algorithm, disk_full_once)
    (python, python_rows), (fast, fast_rows) = runs["python"], runs["fast"]
    assert python.error
    assert not python.diverged
    assert "OSError" in python.reason
    assert python.steps == 4095  # the chunk's last row is t_4095
    assert python.diverged_at == pytest.approx(4.095)
    assert_same_run(python, fast)
    assert fast_rows.tobytes() == python_rows.tobytes()


def test_a_stop_from_another_thread_reaches_the_c_loop_within_its_block(dists):
    """Ctrl-C's flag is read by the C loop at every step: set from a timer thread while C
    runs, it stops the run part-way with its rows kept."""
    import threading

    scenario = _scenario("velocity_d", dists, NATIVE, "simulation.stop_time=400.0")
    with Master(scenario.system) as master:
        timer = threading.Timer(0.3, master.stop)
        timer.start()
        try:
            outcome = _run(master, scenario, "fast")
        finally:
            timer.cancel()
    assert outcome.interrupted
    assert 0 < outcome.steps < 400_000
    assert outcome.result["time"][-1] == pytest.approx(outcome.diverged_at)


CALLS = {"setReal": "fmi2SetReal", "doStep": "fmi2DoStep", "getReal": "fmi2GetReal"}
SLAVE_ATTRIBUTES = {"setReal": "set_real", "doStep": "do_step", "getReal": "get_real"}


def _inject_failure(master: Master, loop: str, component: str, call: str, at: int) -> list:
    """Make call number ``at`` of ``component``'s ``call`` return fmi2Error (after calling
    the FMU): the Python loop's through the slave's function, the C loop's through the
    address it takes from fmpy's library object. Returns what must stay alive."""
    slave = master.slaves[component]
    count = [0]
    original = getattr(slave, SLAVE_ATTRIBUTES[call])

    def failing(*args):
        status = original(*args)
        count[0] += 1
        return 3 if count[0] == at else status

    setattr(slave, SLAVE_ATTRIBUTES[call], failing)  # the Python loop's, and initialization's
    if loop == "python":
        return []
    function = getattr(slave.fmu.dll, CALLS[call])  # with the prototype fmpy gave it
    wrapper = ctypes.CFUNCTYPE(function.restype, *function.argtypes)(failing)
    setattr(slave.fmu.dll, CALLS[call], wrapper)
    return [wrapper]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize(
    ("component", "call", "at"),
    [
        ("controller", "setReal", 700),
        ("plant", "doStep", 1234),
        ("controller", "getReal", 900),
        # Gauss–Seidel reads the recorded-only outputs at every 100th step after the routed
        # ones: its read number 101·j + 1 (one after initialization) is the j-th of them
        ("controller", "getReal", 910),
    ],
)
def test_a_failing_fmu_call_ends_both_loops_alike(dists, algorithm, component, call, at):
    """An FMU call returning fmi2Error ends the run with the same reason, time, steps and
    rows. The failure is injected in the call's status (the FMU itself ran the call)."""
    scenario = _scenario("velocity_d", dists, NATIVE, f"simulation.algorithm={algorithm!r}")
    outcomes = {}
    for loop in ("python", "fast"):
        with Master(scenario.system) as master:
            keep = _inject_failure(master, loop, component, call, at)
            outcomes[loop] = _run(master, scenario, loop)
            del keep
    python = outcomes["python"]
    assert python.diverged
    assert f"{component}.get" in python.reason or f"{component}.{call}" in python.reason
    assert_same_run(python, outcomes["fast"])


def test_the_loop_is_chosen_and_said(dists, tmp_path: Path):
    """auto takes the C loop; python forces the reference; a source without its FMU makes
    auto fall back with the reason, and fast refuse naming it."""
    scenario = _scenario("velocity_d", dists, NATIVE)
    with Master(scenario.system) as master:
        assert _run(master, scenario, "auto").settings["loop"] == "fast"
        forced = _run(master, scenario, "python")
    assert forced.settings["loop"] == "python"
    assert forced.settings["loop_note"] == "simulation.loop = python"
    bare = tmp_path / "dist"  # the controller and the plant, not the reference FMU
    bare.mkdir()
    for name in ("NeuroControllerNative.fmu", "TwoLinkRobot.fmu"):
        (bare / name).write_bytes((dists["two_link"] / name).read_bytes())
    scenario = load_scenario("velocity_d", ["simulation.stop_time=0.1", NATIVE], dist=bare)
    with Master(scenario.system) as master:
        auto = _run(master, scenario, "auto")
        assert auto.settings["loop"] == "python"
        assert "no reference-trajectory FMU for n = 2" in auto.settings["loop_note"]
        with pytest.raises(ScenarioError, match=r"simulation\.loop"):
            _run(master, scenario, "fast")


def test_neurofmu_run_says_when_the_python_loop_ran_unasked(dists, tmp_path: Path, capsys):
    from cosim.cli import main

    bare = tmp_path / "dist"
    bare.mkdir()
    for name in ("NeuroControllerNative.fmu", "TwoLinkRobot.fmu"):
        shutil.copy(dists["two_link"] / name, bare / name)
    argv = ["run", "velocity_d", "--stop-time", "0.1", "--no-progress", "--set", NATIVE]
    assert main([*argv, "--dist", str(bare), "--out", str(tmp_path / "a")]) == 0
    assert "note: the Python stepping loop ran: source reference: no reference-trajectory" in (
        capsys.readouterr().err
    )
    asked = ["--set", "simulation.loop=python", "--dist", str(dists["two_link"])]
    assert main([*argv, *asked, "--out", str(tmp_path / "b")]) == 0
    assert "Python stepping loop" not in capsys.readouterr().err


UNBUILDABLE_RUN = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from cosim.errors import ScenarioError
    from cosim.master import Master
    from cosim.scenario import load_scenario

    overrides = ["simulation.stop_time=0.1", sys.argv[2]]
    scenario = load_scenario("velocity_d", overrides, dist=Path(sys.argv[1]))
    with Master(scenario.system) as master:
        auto = master.run(0.1, 0.001, progress=False)
        print("auto:", auto.settings["loop"], auto.settings["loop_note"], auto.steps)
        try:
            master.run(0.1, 0.001, progress=False, loop="fast")
        except ScenarioError as error:
            print("fast:", error)
    """
)


def test_a_cache_folder_that_cannot_be_written_falls_back_to_the_python_loop(dists, tmp_path):
    """The C loop cannot be built (its cache folder is under a file): auto runs the Python
    loop and says why, fast refuses with that reason; nothing crashes."""
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the cache folder should be")
    script = tmp_path / "unbuildable.py"
    script.write_text(UNBUILDABLE_RUN)
    done = subprocess.run(
        [sys.executable, str(script), str(dists["two_link"]), NATIVE],
        env={**os.environ, "NEUROFMU_CACHE": str(blocker / "cache")},
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    auto, fast = done.stdout.splitlines()[-2:]
    assert auto.startswith("auto: python cannot build the C loop in ")
    assert auto.endswith(" 100")  # the run itself completed, in the Python loop
    assert fast.startswith("fast: simulation.loop: the C loop cannot run this: cannot build")


def test_simulation_loop_is_a_scenario_setting_and_lands_in_the_json(dists, tmp_path: Path):
    from cosim.runner import run_scenario

    for loop in ("python", "fast"):
        scenario = _scenario("velocity_d", dists, NATIVE, f"simulation.loop={loop!r}")
        run_scenario(scenario, out_dir=tmp_path / loop)
        meta = (tmp_path / loop / "velocity_d.json").read_text()
        assert f'"loop": "{loop}"' in meta
    with pytest.raises(ScenarioError, match=r"simulation\.loop"):
        _scenario("velocity_d", dists, "simulation.loop='turbo'")


SANITIZED_RUN = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from cosim import fast_loop
    from cosim.master import Master
    from cosim.scenario import load_scenario

    fast_loop.load_library(Path(sys.argv[1]))
    dist = Path(sys.argv[2])
    for name, extra in (("velocity_d", []), ("neuro_d", []), ("identification", [])):
        for algorithm in ("gauss-seidel", "jacobi"):
            overrides = ["simulation.stop_time=20.0", f"simulation.algorithm={algorithm!r}"]
            overrides.append("components.controller.fmu='NeuroControllerNative.fmu'")
            scenario = load_scenario(name, overrides + extra, dist=dist)
            sim = scenario.simulation
            with Master(scenario.system) as master:
                chunks = []
                out = master.run(sim.stop_time, sim.step_size, sim.step_size,
                                 algorithm=algorithm, progress=False, loop="fast",
                                 sink=lambda rows: chunks.append(len(rows)))
                assert out.settings["loop"] == "fast"
                print(name, algorithm, out.steps, sum(chunks), out.reason or "completed")
    print("sanitized runs done")
    """
)


@pytest.mark.timeout(600)
def test_the_c_loop_is_clean_under_address_and_undefined_behaviour_sanitizers(dists, tmp_path):
    """The loop built with ASan/UBSan, loaded into a Python preloaded with the ASan runtime,
    runs scenarios that fill and hand over the recording buffer several times (20 s, every
    step recorded), that diverge and end in an FMU error, in both algorithms: no out-of-bounds
    access, no undefined behaviour."""
    try:
        library = build_library(sanitize=True)
    except FastLoopError as error:
        pytest.fail(f"the sanitized loop does not build: {error}")
    runtime = subprocess.run(
        [os.environ.get("CC", "cc"), "-print-file-name=libasan.so"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout.strip()
    assert Path(runtime).is_file(), f"no ASan runtime ({runtime})"
    env = {
        **os.environ,
        "LD_PRELOAD": runtime,
        "ASAN_OPTIONS": "detect_leaks=0:abort_on_error=0",  # CPython's arenas are not leaks
        "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1",
    }
    script = tmp_path / "sanitized_run.py"
    script.write_text(SANITIZED_RUN)
    done = subprocess.run(
        [sys.executable, str(script), str(library), str(dists["two_link"])],
        env=env,
        capture_output=True,
        text=True,
        timeout=500,
        check=False,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]
    assert "sanitized runs done" in done.stdout
    assert "ERROR: AddressSanitizer" not in done.stderr
    assert "runtime error" not in done.stderr
