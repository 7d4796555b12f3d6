"""``NeuroController.fmu`` in two other FMI importers: libcosim (libcosimpy) and ecos (ecospy).

Each importer drives the FMU with the same prescribed inputs as fmpy and must produce the same
outputs to 1e-12. "Same inputs" includes the communication steps: libcosim keeps time in integer
nanoseconds and passes ``h_k = t_{k+1} − t_k`` of the converted times (which differs from 0.01 in
the last bit), ecos passes the fixed step; the fmpy reference is run with the step sequence of
the importer it is compared with. The sliding-mode configuration amplifies a last-bit difference
in h to O(1) within 300 steps, so agreement to 1e-12 is a strict check.
"""

from __future__ import annotations

import ctypes
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from controller_fmu_harness import Unpacked, controller, open_loop_inputs

H = 0.01
STEPS = 300
STEP_NS = round(H * 1e9)

LIMITS = {"torque_limit[1]": 20.0, "torque_limit[2]": 20.0}  # per joint
CONFIGURATIONS = {
    "identify": {"mode": 0},
    "sliding": {"compensator": 3, **LIMITS, "k_sliding": 5.0},
    "approximate": {"compensator": 2, **LIMITS, "eta": 0.05},
}


def output_names(u: Unpacked) -> tuple[list[str], list[str]]:
    outputs = u.names("output")
    return (
        [n for n in outputs if u.types[n] == "Real"],
        [n for n in outputs if u.types[n] == "Boolean"],
    )


def fmpy_reference(u: Unpacked, params: dict, steps: list[tuple[float, float]]) -> np.ndarray:
    reals, bools = output_names(u)
    rows = []
    with controller(u, logging=False) as c:
        c.initialize(params, open_loop_inputs(0.0))
        for k, (t, h) in enumerate(steps):
            c.set(open_loop_inputs(k * H))
            c.slave.doStep(t, h)
            rows.append(c.get(reals) + [float(b) for b in c.get(bools)])
    return np.array(rows)


def libcosim_steps() -> list[tuple[float, float]]:
    return [(k * STEP_NS / 1e9, (k + 1) * STEP_NS / 1e9 - k * STEP_NS / 1e9) for k in range(STEPS)]


def run_libcosim(fmu: Path, u: Unpacked, params: dict) -> np.ndarray:
    from libcosimpy.CosimEnums import CosimVariableType  # noqa: F401 (import check)
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)  # its default level is DEBUG
    execution = CosimExecution.from_step_size(step_size=STEP_NS)
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="ctrl"))
    override = CosimManipulator.create_override()
    execution.add_manipulator(override)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    for name, value in params.items():
        if u.types[name] == "Integer":
            execution.integer_initial_value(index, u.vr[name], value)
        else:
            execution.real_initial_value(index, u.vr[name], float(value))
    for name, value in open_loop_inputs(0.0).items():
        execution.real_initial_value(index, u.vr[name], value)
    reals, bools = output_names(u)
    in_names = list(open_loop_inputs(0.0))
    in_refs = [u.vr[n] for n in in_names]
    rows = []
    for k in range(STEPS):
        values = open_loop_inputs(k * H)
        override.slave_real_values(index, in_refs, [values[n] for n in in_names])
        assert execution.step()
        real_values = observer.last_real_values(index, [u.vr[n] for n in reals])
        bool_values = observer.last_boolean_values(index, [u.vr[n] for n in bools])
        rows.append(list(real_values) + [float(b) for b in bool_values])
    del execution
    return np.array(rows)


def load_tbb() -> Path | None:
    """Load the ``tbb`` wheel's ``libtbb.so.12`` globally, so that ecospy's library finds it.

    The wheel installs it into the environment's ``lib/``, which the dynamic loader does not
    search; a library already loaded under that soname satisfies ecospy's dependency.
    """
    library = Path(sys.prefix) / "lib" / "libtbb.so.12"
    if not library.is_file():  # not Linux, or the dev extra is not installed: the system's copy
        return None
    ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
    return library


def run_ecos(fmu: Path, u: Unpacked, params: dict) -> np.ndarray:
    load_tbb()
    from ecospy import EcosSimulation, EcosSimulationStructure
    from ecospy.lib import EcosLib

    EcosLib.set_log_level("err")
    reals, bools = output_names(u)
    start = {
        f"ctrl::{name}": int(value) if u.types[name] == "Integer" else float(value)
        for name, value in {**params, **open_loop_inputs(0.0)}.items()
    }
    rows = []
    with EcosSimulationStructure() as structure:
        structure.add_model("ctrl", str(fmu))
        structure.add_parameter_set("start", start)
        with EcosSimulation(structure=structure, step_size=H) as sim:
            sim.init(parameter_set="start")
            for k in range(STEPS):
                for name, value in open_loop_inputs(k * H).items():
                    sim.set_real(f"ctrl::{name}", value)
                sim.step()
                rows.append(
                    [sim.get_real(f"ctrl::{n}") for n in reals]
                    + [float(sim.get_bool(f"ctrl::{n}")) for n in bools]
                )
            sim.terminate()
    return np.array(rows)


@pytest.mark.parametrize("config", list(CONFIGURATIONS))
def test_libcosim_gives_the_same_outputs_as_fmpy(controller_fmu: Path, unpacked, config):
    params = CONFIGURATIONS[config]
    reference = fmpy_reference(unpacked, params, libcosim_steps())
    result = run_libcosim(controller_fmu, unpacked, params)
    assert result.shape == reference.shape
    np.testing.assert_allclose(result, reference, rtol=0.0, atol=1e-12)


@pytest.fixture
def ecos_tmpdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """ecos unpacks FMUs into ``$TMPDIR/ecos_*`` and leaves them behind: confine and clean."""
    before = set(Path("/tmp").glob("ecos_*"))
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    yield tmp_path
    import shutil

    for leftover in [*tmp_path.glob("ecos_*"), *(set(Path("/tmp").glob("ecos_*")) - before)]:
        shutil.rmtree(leftover, ignore_errors=True)


@pytest.mark.parametrize("config", list(CONFIGURATIONS))
def test_ecos_gives_the_same_outputs_as_fmpy(controller_fmu: Path, unpacked, ecos_tmpdir, config):
    params = CONFIGURATIONS[config]
    reference = fmpy_reference(unpacked, params, [(k * H, H) for k in range(STEPS)])
    result = run_ecos(controller_fmu, unpacked, params)
    assert result.shape == reference.shape
    np.testing.assert_allclose(result, reference, rtol=0.0, atol=1e-12)


def test_the_step_sequence_matters_for_the_sliding_mode(unpacked):
    """Why the reference follows each importer's steps: last-bit changes of h grow to O(1)."""
    params = CONFIGURATIONS["sliding"]
    fixed = fmpy_reference(unpacked, params, [(k * H, H) for k in range(STEPS)])
    integer_ns = fmpy_reference(unpacked, params, libcosim_steps())
    assert np.max(np.abs(fixed - integer_ns)) > 1e-6


def test_libcosim_runs_two_instances_in_parallel_threads(controller_fmu: Path, unpacked):
    """libcosim steps its slaves from worker threads: two differently parameterised instances."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    configs = [CONFIGURATIONS["sliding"], CONFIGURATIONS["approximate"]]
    execution = CosimExecution.from_step_size(step_size=STEP_NS)
    override = CosimManipulator.create_override()
    execution.add_manipulator(override)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    reals, _ = output_names(unpacked)
    in_names = list(open_loop_inputs(0.0))
    indices = []
    for k, params in enumerate(configs):
        index = execution.add_local_slave(
            CosimLocalSlave(fmu_path=str(controller_fmu), instance_name=f"ctrl{k}")
        )
        for name, value in {**params, **open_loop_inputs(0.0)}.items():
            if unpacked.types[name] == "Integer":
                execution.integer_initial_value(index, unpacked.vr[name], value)
            else:
                execution.real_initial_value(index, unpacked.vr[name], float(value))
        indices.append(index)
    rows: list[list] = [[], []]
    for k in range(STEPS):
        values = open_loop_inputs(k * H)
        for index in indices:
            override.slave_real_values(
                index, [unpacked.vr[n] for n in in_names], [values[n] for n in in_names]
            )
        assert execution.step()
        for i, index in enumerate(indices):
            rows[i].append(observer.last_real_values(index, [unpacked.vr[n] for n in reals]))
    del execution
    for params, result in zip(configs, rows, strict=True):
        reference = fmpy_reference(unpacked, params, libcosim_steps())[:, : len(reals)]
        np.testing.assert_allclose(np.array(result), reference, rtol=0.0, atol=1e-12)


@pytest.mark.timeout(120)
def test_ecospy_uses_the_tbb_of_the_environment_not_a_system_package():
    """``make test`` installs no system package: ecospy's libtbb comes from the ``tbb`` wheel."""
    script = (
        "import sys; sys.path.insert(0, sys.argv[1]); from test_interop import load_tbb\n"
        "assert load_tbb() is not None, 'the tbb wheel is not installed'\n"
        "import ecospy.lib\n"
        "maps = open('/proc/self/maps').read().split()\n"
        "import json; print(json.dumps(sorted({p for p in maps if 'libtbb.so' in p})))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, str(Path(__file__).parent)],
        capture_output=True,
        text=True,
        timeout=100,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    mapped = json.loads(done.stdout)
    assert mapped, "libtbb is not loaded"
    prefixes = (sys.prefix, str(Path(sys.prefix).resolve()))
    assert all(p.startswith(prefixes) for p in mapped), mapped
