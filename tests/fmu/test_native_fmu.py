"""``NeuroControllerNative.fmu``: the same controller as ``NeuroController.fmu``, without Python.

Both FMUs come from one variable table (:mod:`fmu_controller.variables`) and one native core;
the tests run them side by side in fmpy: identical interfaces, identical outputs for the same
scenario, the decay rates of the exactly matching loop (44) dΔ*/dt = AΔ*, state snapshots and
their serialisation, and errors reported as fmi2Error with a message naming the cause.
"""

from __future__ import annotations

import ctypes
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from controller_fmu_harness import Unpacked, controller, open_loop_inputs
from fmpy.validation import validate_fmu

from fmu_controller.activations import ActivationParameters, phi, sigma
from fmu_controller.native_fmu.build import build_native_controller_fmu
from fmukit.state import HEADER_SIZE

pytestmark = pytest.mark.timeout(600)

PD, EXACT, APPROXIMATE, SLIDING, LOCAL_OPTIMAL, NONE = range(6)


def attributes(unpacked: Unpacked) -> dict[str, tuple]:
    return {
        v.name: (
            v.valueReference,
            v.causality,
            v.variability,
            v.initial,
            v.type,
            getattr(v, "unit", None),
            v.start,
            v.description,
        )
        for v in unpacked.md.modelVariables
    }


def test_fmpy_validation_reports_no_problems(native_fmu: Path):
    assert validate_fmu(str(native_fmu)) == []


def test_interface_equals_the_pythonfmu_fmu_variable_for_variable(
    unpacked: Unpacked, unpacked_native: Unpacked
):
    """Names, value references, causality, variability, initial, type, unit, start and
    description: one table, two packagings, no extra variable."""
    assert attributes(unpacked_native) == attributes(unpacked)
    assert unpacked_native.md.coSimulation.modelIdentifier == "NeuroControllerNative"
    assert unpacked_native.md.coSimulation.canGetAndSetFMUstate
    assert unpacked_native.md.coSimulation.canSerializeFMUstate


def test_fmu_has_no_python_and_ships_its_sources(native_fmu: Path):
    with zipfile.ZipFile(native_fmu) as archive:
        names = archive.namelist()
        binary = archive.read("binaries/linux64/NeuroControllerNative.so")
    assert not any(name.startswith("resources/") for name in names)
    assert b"libpython" not in binary
    assert b"Py_Initialize" not in binary
    for required in ("sources/buildDescription.xml", "sources/fmi2_cosim.c",
                     "sources/native_variables.h", "sources/neurofmu_core.h"):  # fmt: skip
        assert required in names
    if "sources/daqp/src/daqp.c" in names:  # daqp is MIT: its licence travels with it
        assert "documentation/licenses/daqp-LICENSE.txt" in names


def test_build_is_reproducible(tmp_path: Path, native_fmu: Path):
    again = build_native_controller_fmu(tmp_path, n=2)
    assert again.read_bytes() == native_fmu.read_bytes()


# ----------------------------------------------------------------------------------------
# the same scenario through both FMUs
# ----------------------------------------------------------------------------------------

# Bounded runs (well-conditioned W2⁰ = 3·I inside a projection ball r = 1 < σmin(W2⁰), W1⁰ = 0):
# the paper's nearly singular W2⁰ makes open-loop runs chaotic, where rounding differences of
# 1e-16 grow without bound, so equality is meaningful only on bounded runs.
BOUNDED = {"r": 1.0} | {
    f"{w}[{i},{j}]": (3.0 if w == "W2_0" and i == j else 0.0)
    for w in ("W1_0", "W2_0")
    for i in (1, 2)
    for j in (1, 2)
}

SCENARIOS = {
    "identify": {"mode": 0},
    "identify frozen": {"mode": 0, "learning": False},
    "pd": {"compensator": PD},
    "exact": {"compensator": EXACT},
    "approximate": {"compensator": APPROXIMATE, "difference_interval": 0.004},
    # τ of (46) = 150 samples: the native history grows past its first capacity (64) mid-run
    "approximate, long τ": {"compensator": APPROXIMATE, "difference_interval": 0.3},
    "sliding (61)": {"compensator": SLIDING, "sliding_p3_inverse": True, "boundary_layer": 0.1},
    "local optimal LQ": {"compensator": LOCAL_OPTIMAL, "k_local_optimal": -1.0},
    "none, velocity level": {"compensator": NONE, "level": 1},
    "sliding, velocity level": {"compensator": SLIDING, "level": 1},
    # per-joint limits that act: joint 2 saturated by γ (3), joint 1 by the actuator limit
    "per-joint limits": {
        "compensator": SLIDING,
        "torque_limit[1]": 1.0,
        "torque_limit[2]": 20.0,
        "input_bound[2]": 0.2,
    },
}


def run(unpacked: Unpacked, parameters: dict, steps: int, h: float) -> tuple[np.ndarray, int]:
    """Outputs after every step until the first failed doStep; (rows, failed step or -1)."""
    outputs = unpacked.names("output")
    rows = []
    with controller(unpacked, logging=False) as c:
        assert c.initialize(parameters, open_loop_inputs(0.0)) == 0, c.errors()
        rows.append(c.get(outputs))
        for k in range(steps):
            inputs = open_loop_inputs(c.time)
            inputs |= {"q[1]": 0.1 * c.time, "q[2]": -0.2, "q_ref[1]": 0.3, "dx_ref[1]": 0.1}
            c.set(inputs)
            if c.step(h) != 0:
                return np.array(rows, dtype=float), k
            rows.append(c.get(outputs))
    return np.array(rows, dtype=float), -1


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_same_scenario_gives_the_same_outputs_in_both_fmus(
    unpacked: Unpacked, unpacked_native: Unpacked, scenario: str
):
    parameters = BOUNDED | SCENARIOS[scenario]
    python, python_failed = run(unpacked, parameters, 300, 0.002)
    native, native_failed = run(unpacked_native, parameters, 300, 0.002)
    assert native_failed == python_failed == -1
    scale = np.maximum(np.max(np.abs(python), axis=0), 1e-300)
    np.testing.assert_allclose(native / scale, python / scale, rtol=0, atol=1e-10)


# ----------------------------------------------------------------------------------------
# exact matching (44): the plant is the network itself
# ----------------------------------------------------------------------------------------

W1 = np.array([[0.4, -0.3], [0.2, 0.1]])
W2 = np.array([[2.0, 0.3], [-0.2, 1.5]])
A = np.diag([-1.5, -1.0])
X_REF = np.array([0.5, -0.2])
DT = 1e-3


def network(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    p = ActivationParameters.paper(2)
    return A @ x + W1 @ sigma(x, p) + W2 @ (phi(x, p) * u)


def matching_loop(unpacked: Unpacked, t_end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Compensator (43) on the plant ẋ = Ax + W1σ(x) + W2φ(x)u with the FMU's own weights."""
    parameters = {"compensator": EXACT, "learning": False, "eta": 0.01, "r": 1.0}
    parameters |= {f"A[{i},{j}]": A[i - 1, j - 1] for i in (1, 2) for j in (1, 2)}
    parameters |= {f"W1_0[{i},{j}]": W1[i - 1, j - 1] for i in (1, 2) for j in (1, 2)}
    parameters |= {f"W2_0[{i},{j}]": W2[i - 1, j - 1] for i in (1, 2) for j in (1, 2)}
    x, u = X_REF + np.array([1.0, -0.8]), np.zeros(2)
    times, errors, deltas = [], [], []
    with controller(unpacked, logging=False) as c:

        def measure(x: np.ndarray, u: np.ndarray) -> None:
            values = dict(zip(("x[1]", "x[2]"), x, strict=True))
            values |= dict(zip(("dx[1]", "dx[2]"), network(x, u), strict=True))
            values |= dict(zip(("x_ref[1]", "x_ref[2]"), X_REF, strict=True))
            c.set({k: float(v) for k, v in values.items()})

        measure(x, u)
        assert c.initialize(parameters) == 0, c.errors()
        for _ in range(round(t_end / DT)):
            measure(x, u)
            assert c.step(DT) == 0, c.errors()
            u = c.vector("u")
            times.append(c.time - DT)
            errors.append(c.get(["tracking_error"])[0])
            deltas.append(x - X_REF)
            for _ in range(4):  # RK4 of the plant over the sample, u held
                h = DT / 4
                k1 = network(x, u)
                k2 = network(x + 0.5 * h * k1, u)
                k3 = network(x + 0.5 * h * k2, u)
                k4 = network(x + h * k3, u)
                x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(times), np.array(errors), np.array(deltas)


def test_exact_matching_gives_the_decay_rates_of_a_in_both_fmus(
    unpacked: Unpacked, unpacked_native: Unpacked
):
    """(44) dΔ*/dt = AΔ*: each channel of Δ* = x − x* decays with its eigenvalue of A
    (−1.5, −1) within 1%, in both FMUs, with the same samples."""
    _, e_py, d_py = matching_loop(unpacked, 3.0)
    t_na, e_na, d_na = matching_loop(unpacked_native, 3.0)
    np.testing.assert_allclose(e_na, e_py, rtol=1e-10)
    np.testing.assert_allclose(d_na, d_py, rtol=1e-10)
    np.testing.assert_allclose(e_na, np.linalg.norm(d_na, axis=1), rtol=1e-12)  # ‖Δ*‖ at t
    window = (t_na >= 0.2) & (t_na <= 2.8)
    for i, eigenvalue in enumerate(np.diag(A)):
        rate = np.polyfit(t_na[window], np.log(np.abs(d_na[window, i])), 1)[0]
        assert rate == pytest.approx(eigenvalue, rel=0.01)


# ----------------------------------------------------------------------------------------
# FMU state
# ----------------------------------------------------------------------------------------

IDENTIFY = {"mode": 0}


def advance(c, steps: int, h: float = 0.002) -> list:
    rows = []
    for _ in range(steps):
        c.set(open_loop_inputs(c.time))
        assert c.step(h) == 0, c.errors()
        rows.append(c.outputs())
    return rows


def test_saved_state_restores_and_reruns_bit_identically(unpacked_native: Unpacked):
    with controller(unpacked_native) as c:
        assert c.initialize(IDENTIFY, open_loop_inputs(0.0)) == 0
        advance(c, 50)
        state, t = c.slave.getFMUstate(), c.time
        first = advance(c, 50)
        c.slave.setFMUstate(state)
        c.time = t
        assert advance(c, 50) == first
        c.slave.freeFMUstate(state)


def _continues_in_a_new_instance(
    unpacked_native: Unpacked, parameters: dict, before: int, after: int
) -> None:
    """The state serialised after ``before`` steps, restored in a second instance, gives the
    first instance's next ``after`` steps."""
    with controller(unpacked_native) as c:
        assert c.initialize(parameters, open_loop_inputs(0.0)) == 0, c.errors()
        advance(c, before)
        state = c.slave.getFMUstate()
        blob = bytes(c.slave.serializeFMUstate(state))
        c.slave.freeFMUstate(state)
        t = c.time
        expected = advance(c, after)
    with controller(unpacked_native, name="second") as d:
        restored = d.slave.deSerializeFMUstate(blob)
        d.slave.setFMUstate(restored)
        d.slave.freeFMUstate(restored)
        d.time = t
        assert advance(d, after) == expected


def test_serialized_state_continues_in_a_new_instance(unpacked_native: Unpacked):
    _continues_in_a_new_instance(unpacked_native, IDENTIFY, 40, 40)


def test_state_with_a_long_difference_history_restores_in_a_new_instance(
    unpacked_native: Unpacked,
):
    """Compensator (B) with τ = 100 samples: the history of (46) travels in the state."""
    parameters = BOUNDED | {"compensator": APPROXIMATE, "difference_interval": 0.2}
    _continues_in_a_new_instance(unpacked_native, parameters, 150, 60)


def _blob(unpacked_native: Unpacked) -> bytes:
    with controller(unpacked_native) as c:
        assert c.initialize(IDENTIFY, open_loop_inputs(0.0)) == 0
        advance(c, 10)
        state = c.slave.getFMUstate()
        blob = bytes(c.slave.serializeFMUstate(state))
        c.slave.freeFMUstate(state)
    return blob


def _with_version(blob: bytes, version: int) -> bytes:
    """The blob with another format version and a valid checksum (only the version is wrong)."""
    from fmukit.state import state_checksum

    body = blob[:8] + version.to_bytes(4, "little") + blob[12:-8]
    return body + state_checksum(body).to_bytes(8, "little")


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        (lambda b: b[:-1] + bytes([b[-1] ^ 1]), "checksum"),
        (lambda b: b[:200] + bytes([b[200] ^ 0x10]) + b[201:], "checksum"),
        (lambda b: b[: len(b) // 2], "checksum"),
        (lambda b: b"{}", "not a neurofmu FMU state"),
        (lambda b: _with_version(b, 1), "unsupported format version"),
    ],
    ids=["last byte", "a value", "truncated", "json", "version 1"],
)
def test_damaged_or_foreign_state_bytes_get_fmi2error(unpacked_native: Unpacked, damage, reason):
    blob = damage(_blob(unpacked_native))
    with controller(unpacked_native) as c:
        assert c.initialize(IDENTIFY, open_loop_inputs(0.0)) == 0
        before = c.outputs()
        assert c.status(c.slave.deSerializeFMUstate, blob) == 3  # fmi2Error
        assert any(reason in message for message in c.errors()), c.errors()
        assert c.outputs() == before
        advance(c, 3)  # the instance still works


def test_a_state_with_invalid_parameters_is_refused_atomically(unpacked_native: Unpacked):
    """A well-formed snapshot whose parameters break a design rule changes nothing."""
    from fmukit.state import state_checksum

    blob = bytearray(_blob(unpacked_native))
    vr = unpacked_native.vr["A[1,1]"]
    start = HEADER_SIZE + 4  # magic, version, count, GUID hash, phase
    length = int.from_bytes(blob[start : start + 4], "little")
    offset = start + 4 + length + 8 + 8 * vr  # message, time, then the values
    blob[offset : offset + 8] = np.float64(2.0).tobytes()  # A no longer Hurwitz
    blob[-8:] = state_checksum(bytes(blob[:-8])).to_bytes(8, "little")
    with controller(unpacked_native) as c:
        assert c.initialize(IDENTIFY, open_loop_inputs(0.0)) == 0
        restored = c.slave.deSerializeFMUstate(bytes(blob))
        before = c.outputs()
        assert c.status(c.slave.setFMUstate, restored) == 3
        assert any("parameter A" in m for m in c.errors()), c.errors()
        assert c.outputs() == before
        advance(c, 3)
        c.slave.freeFMUstate(restored)


# ----------------------------------------------------------------------------------------
# errors: fmi2Error with a message, never a crash
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("parameters", "message"),
    [
        ({"A[1,1]": 0.5}, "invalid parameter A: must be Hurwitz"),
        ({"compensator": 9}, "invalid parameter compensator: unknown value 9"),
        ({"substeps": 0}, "invalid parameter substeps"),
        ({"K1P[1,2]": -9.0, "K1P[2,1]": 9.0}, "invalid parameter K1P"),
        ({"r": 1e3}, "invalid parameter r"),
        ({"input_bound": -0.5}, "invalid parameter input_bound"),
        (
            {"torque_limit[2]": -1.0},
            "invalid parameter torque_limit: must be >= 0 (0 or inf = none), got -1 at entry 2",
        ),
        (
            {"k_local_optimal": -1.0, "A[1,2]": 2.0},
            "infeasible design: Riccati (70) has no symmetric positive-definite solution",
        ),
        (
            {"compensator": SLIDING, "sliding_p3_inverse": True, "disturbance_bound": 100.0},
            "invalid parameter k_sliding: k = 10 does not satisfy (64)",
        ),
    ],
)
def test_bad_parameters_fail_exit_initialization_with_fmi2error_and_a_message(
    unpacked: Unpacked, unpacked_native: Unpacked, parameters: dict, message: str
):
    for fmu in (unpacked_native, unpacked):  # the twin rejects the same design
        with controller(fmu) as c:
            assert c.initialize(parameters, open_loop_inputs(0.0)) == 3
            assert any(message in m for m in c.errors()), c.errors()
            if fmu is unpacked_native:
                assert c.step(0.01) == 3
                assert message in c.errors()[-1]


def test_non_finite_input_rejects_the_step_and_changes_nothing(unpacked_native: Unpacked):
    with controller(unpacked_native) as c:
        assert c.initialize(IDENTIFY, open_loop_inputs(0.0)) == 0
        advance(c, 5)
        before = c.outputs()
        c.set({"x_ref[2]": math.inf})
        assert c.step(0.002) == 3
        assert "input x_ref[2] is not finite" in c.errors()[-1]
        assert c.outputs() == before
        advance(c, 5)


def test_misuse_of_the_fmi_api_is_an_error_not_a_crash(unpacked_native: Unpacked):
    with controller(unpacked_native) as c:
        dll, component = c.slave.dll, c.slave.component
        assert c.step(0.01) == 3  # before initialization
        vr = (ctypes.c_uint * 1)(10_000)
        value = (ctypes.c_double * 1)()
        assert dll.fmi2GetReal(component, vr, 1, value) == 3
        assert dll.fmi2GetReal(component, None, 1, None) == 3
        assert c.initialize(IDENTIFY, open_loop_inputs(0.0)) == 0
        assert c.set({"eta": 0.5}) == 3  # a fixed parameter after initialization
        assert "parameter eta is fixed" in c.errors()[-1]
        assert c.set({"u[1]": 1.0}) == 3
        assert c.status(c.slave.doStep, 0.0, -1.0) == 3
        assert dll.fmi2SerializeFMUstate(component, None, None, 0) == 3
        advance(c, 2)


# ----------------------------------------------------------------------------------------
# other sizes and the closed loop through our master
# ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def unpacked_native_n3(tmp_path_factory: pytest.TempPathFactory) -> Unpacked:
    """n = 3 with m = 2 QP rows, like the pythonfmu ``controller_fmu_n3``."""
    fmu = build_native_controller_fmu(tmp_path_factory.mktemp("native-n3"), n=3, n_constraints=2)
    assert validate_fmu(str(fmu)) == []
    return Unpacked.of(fmu, tmp_path_factory.mktemp("native-n3-unpacked"))


def test_n3_constrained_local_optimal_77_equals_the_pythonfmu_fmu(
    unpacked_n3: Unpacked, unpacked_native_n3: Unpacked
):
    """Structural sizes and the QP of (77) (daqp in C): same interface and outputs as the
    pythonfmu FMU, and A0 (U1 + U2) ≤ B0 holds."""
    assert attributes(unpacked_native_n3) == attributes(unpacked_n3)
    a0 = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    b0 = np.array([0.5, 0.5])
    values = {"compensator": LOCAL_OPTIMAL, "k_local_optimal": -1.0, "b0[1]": 0.5, "b0[2]": 0.5}
    values |= {f"a0[{i},{j}]": a0[i - 1, j - 1] for i in (1, 2) for j in (1, 2, 3)}

    def inputs(t: float) -> dict[str, float]:
        out = {f"x[{i}]": 0.3 * math.sin(t + i) for i in (1, 2, 3)}
        return out | {f"x_ref[{i}]": 1.0 for i in (1, 2, 3)}

    rows = {}
    for fmu in (unpacked_n3, unpacked_native_n3):
        with controller(fmu, logging=False) as c:
            assert c.initialize(values, inputs(0.0)) == 0, c.errors()
            rows[fmu.path.name] = []
            for k in range(40):
                c.set(inputs(0.01 * k))
                assert c.step(0.01) == 0, c.errors()
                u1, u2 = c.vector("u1", 3), c.vector("u2", 3)
                assert np.all(a0 @ (u1 + u2) <= b0 + 1e-9)
                rows[fmu.path.name].append(c.outputs())
    python, native = (np.array(r, dtype=float) for r in rows.values())
    scale = np.maximum(np.max(np.abs(python), axis=0), 1e-300)
    np.testing.assert_allclose(native / scale, python / scale, rtol=0, atol=1e-10)


@pytest.mark.parametrize("scenario", ["velocity_frozen", "velocity"])
def test_velocity_level_loop_through_our_master_is_the_same_with_either_fmu(
    controller_fmu: Path, native_fmu: Path, plant_fmu: Path, tmp_path: Path, scenario: str
):
    """The velocity-level scenario (robot FMU, 1-ms steps, 2 s), weights frozen and learning:
    the same closed loop, to 1e-12, with either controller FMU. With learning on, this loop
    reaches the projection's fallback to W2⁰ at t ≈ 0.24 s, a discontinuity of (16) that a
    different rounding would take a step earlier or later: both FMUs step with the one native
    core, so they take it at the same sample."""
    from cosim.master import Master
    from cosim.scenario import load_scenario

    for fmu in (controller_fmu, native_fmu, plant_fmu):
        (tmp_path / fmu.name).write_bytes(fmu.read_bytes())
    results = []
    for name in ("NeuroController.fmu", "NeuroControllerNative.fmu"):
        loaded = load_scenario(
            scenario,
            overrides=[f'components.controller.fmu="{name}"'],
            dist=tmp_path,
            stop_time=2.0,
        )
        with Master(loaded.system) as master:
            outcome = master.run(2.0, loaded.simulation.step_size, 0.01, progress=False)
        assert not outcome.diverged, outcome.reason
        results.append(outcome.result)
    python, native = results
    assert python.dtype.names == native.dtype.names
    for column in python.dtype.names:
        scale = max(float(np.max(np.abs(python[column]))), 1e-300)
        np.testing.assert_allclose(native[column] / scale, python[column] / scale, atol=1e-12)


@pytest.mark.parametrize(
    "parameters",
    [{}, {"compensator": PD}, {"level": 1}, {"r": 0.3}, {"compensator": SLIDING, "r": 0.25}],
    ids=["defaults", "pd", "velocity level", "r < sigma_min", "sliding"],
)
def test_both_fmus_log_the_same_warnings_at_initialization(
    unpacked: Unpacked, unpacked_native: Unpacked, parameters: dict
):
    """The paper preset's printed-configuration warning and the r ≥ σmin(W2⁰) warning of (16):
    the same texts from both FMUs, and only when their rule holds."""
    logged = []
    for fmu in (unpacked, unpacked_native):
        with controller(fmu) as c:
            assert c.initialize(parameters, open_loop_inputs(0.0)) == 0, c.errors()
            logged.append([r.message for r in c.log if r.status == "warning"])
    assert logged[0] == logged[1]
    printed = any("printed position-level configuration" in m for m in logged[1])
    assert printed == (
        parameters.get("compensator", LOCAL_OPTIMAL) != PD and not parameters.get("level")
    )
    assert any("σmin(W2⁰)" in m for m in logged[1]) == ("r" not in parameters)


def test_constraints_without_daqp_sources_are_refused_at_build_time(tmp_path, monkeypatch):
    """No QP solver for (77) means no FMU with n_constraints > 0 (a clear build error)."""
    from fmu_controller import native_core
    from fmu_controller.native_fmu.build import NativeBuildError

    monkeypatch.setattr(native_core, "daqp_sources", lambda: None)
    with pytest.raises(NativeBuildError, match="n_constraints > 0 needs daqp's C sources"):
        build_native_controller_fmu(tmp_path, n=2, n_constraints=2)
    assert not list(tmp_path.iterdir())
