"""A process that used ``NeuroController.fmu`` exits cleanly (no glibc heap-corruption abort).

pythonfmu 0.7.0's library destroys its static ``std::shared_ptr<PyState>`` twice at process
exit: the C++ static destructor frees the control block, then its ELF destructor
``finalizePythonInterpreter`` decrements the use count inside the freed block. glibc keeps the
free-list links there, so a later exit-time ``free`` of the same arena aborts with
"free(): corrupted unsorted chunks" (first seen with a co-simulation in a Dask worker thread:
scipy's libgfortran frees its units, allocated in that thread's arena, from its own ELF
destructor). The status shim runs ``finalizePythonInterpreter`` once from an ``atexit`` handler
before the static destructors (docs/fmu.md, "Heap corruption at exit").

The reproducer runs a co-simulation master holding only the controller FMU (as in the report),
in the main thread or in a worker thread, and exits. ``GLIBC_TUNABLES`` disables the per-thread
cache and the fast bins so that the freed block lands in the arena's unsorted list, where the
stray write is detected at the next free: with the unguarded library the worker-thread variant
then aborted in 21 of 48 runs (glibc 2.36; none of 40 with glibc's defaults), so 16
repetitions catch a regression with probability > 0.999. The main-thread variant shows the same
stray write under valgrind but seldom aborts (once in the original reports); it is run for its
exit code. The process exit status must be 0 and stderr free of glibc's messages.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from controller_fmu_harness import Controller, Unpacked

REPRODUCER = textwrap.dedent(
    """
    import sys
    import threading

    from cosim.master import Master
    from cosim.system import Component, System

    def run():
        system = System(components=[Component("controller", sys.argv[1])])
        with Master(system) as master:
            outcome = master.run(0.2, 0.01)
        assert not outcome.diverged, outcome

    if sys.argv[2] == "thread":
        worker = threading.Thread(target=run)
        worker.start()
        worker.join()
    else:
        run()
    print("clean", flush=True)
    """
)
# freed small blocks go to the arena's free lists at once, where a stray write is detected
STRICT_MALLOC = "glibc.malloc.tcache_count=0:glibc.malloc.mxfast=0"
RUNS = {"thread": 16, "main": 4}
GLIBC_MESSAGES = ("corrupted", "free()", "double free", "malloc()", "munmap_chunk")


def shim_library(unpacked: Unpacked) -> Path:
    return Path(unpacked.directory) / "binaries" / "linux64" / "NeuroController.so"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the status shim is linux64")
def test_exit_guard_is_armed_after_instantiation(unpacked: Unpacked) -> None:
    """The shim found pythonfmu's finalizePythonInterpreter and registered its exit handler."""
    controller = Controller(unpacked)
    try:
        shim = ctypes.CDLL(str(shim_library(unpacked)))  # the already loaded library
        assert shim.neurofmu_shim_exit_guard() == 1
    finally:
        controller.slave.terminate()
        controller.slave.freeInstance()


@pytest.fixture(scope="module")
def shimmed_test_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A plain pythonfmu FMU (the co-simulation tests' lag) given the shim by add_status_shim."""
    from pythonfmu import FmuBuilder

    from fmu_controller.build import add_status_shim

    source = Path(__file__).parents[1] / "cosim" / "fmus" / "cosim_test_lag.py"
    fmu = Path(FmuBuilder.build_FMU(source, dest=tmp_path_factory.mktemp("shimmed")))
    assert add_status_shim(fmu)
    return fmu


def assert_exits_cleanly(fmu: Path, tmp_path: Path, where: str) -> None:
    script = tmp_path / "exit_reproducer.py"
    script.write_text(REPRODUCER)
    env = dict(os.environ, GLIBC_TUNABLES=STRICT_MALLOC)
    env.pop("MALLOC_CHECK_", None)
    for run in range(RUNS[where]):
        done = subprocess.run(
            [sys.executable, str(script), str(fmu), where],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
            check=False,
        )
        context = f"{where} run {run}: exit status {done.returncode}, stderr:\n{done.stderr}"
        assert done.returncode == 0, context
        assert done.stdout.strip().endswith("clean"), context
        assert not any(text in done.stderr for text in GLIBC_MESSAGES), context


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc-specific reproducer")
@pytest.mark.parametrize("where", ["thread", "main"])
def test_process_exits_cleanly(controller_fmu: Path, tmp_path: Path, where: str) -> None:
    assert_exits_cleanly(controller_fmu, tmp_path, where)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the status shim is linux64")
def test_add_status_shim_arms_the_exit_guard_of_a_plain_pythonfmu_fmu(
    shimmed_test_fmu: Path, tmp_path: Path
) -> None:
    """add_status_shim (which the co-simulation tests' FMUs get) puts the same guarded shim in
    front of any pythonfmu FMU: after instantiation its exit handler is registered, and the FMU
    still steps through pythonfmu's library."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    description = read_model_description(shimmed_test_fmu)
    folder = extract(shimmed_test_fmu, unzipdir=tmp_path / "unpacked")
    identifier = description.coSimulation.modelIdentifier
    slave = FMU2Slave(
        guid=description.guid,
        unzipDirectory=folder,
        modelIdentifier=identifier,
        instanceName="lag",
    )
    slave.instantiate()
    try:
        shim = ctypes.CDLL(str(Path(folder) / "binaries" / "linux64" / f"{identifier}.so"))
        assert shim.neurofmu_shim_exit_guard() == 1
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slave.doStep(0.0, 0.1)  # fmpy raises unless fmi2OK
    finally:
        slave.terminate()
        slave.freeInstance()
