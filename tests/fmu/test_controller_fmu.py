"""FMI behaviour of ``NeuroController.fmu`` (issue 5): interface, timing, state, errors.

Expected values come from the paper's Section 4 and the documented interface (docs/fmu.md),
never from the FMU's own code.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from controller_fmu_harness import Controller, RobotLoop, Unpacked, controller, open_loop_inputs
from fmpy.validation import validate_fmu

from fmukit.state import decode_state, encode_state

N = 2
IDX = range(1, N + 1)

# The paper's Section 4 values the parameters must default to.
PAPER_DEFAULTS = {
    "A": np.diag([-1.5, -1.0]),
    "act_a": np.array([2.0, 2.0]),
    "act_b": np.array([2.0, 2.0]),
    "act_c": np.array([0.5, 0.5]),
    "W1_0": np.array([[0.51, 3.8], [-2.3, 1.51]]),
    "W2_0": np.array([[3.12, -2.78], [5.52, -4.021]]),
    "K1P": np.diag([5.0, 2.0]),
    "K2P": np.diag([5.0, 2.0]),
    "Q0": np.eye(2),
    "eta": 0.1,
    "r": 5.0,
    "kp": 10.0 * np.eye(2),  # (87)
    "kd": 5.0 * np.eye(2),  # (87)
    "k_sliding": 10.0,  # (90)
    "k_local_optimal": 20.0,  # (92)
    "q4": 0.5 * np.eye(2),  # Q = 1/2 of Section 4 (D)
    "r4": np.eye(2) / 20.0,  # R = 1/20 of Section 4 (D)
    "input_bound": np.zeros(2),  # 0 = none: the paper has no bound, written finitely
    "torque_limit": np.zeros(2),
}

OK, ERROR = 0, 3  # fmi2Status

# Compensator integer values are binding (docs/fmu.md).
PD, EXACT, APPROXIMATE, SLIDING, LOCAL_OPTIMAL, NONE = range(6)


def names(prefix: str, shape: tuple[int, ...]) -> list[str]:
    if not shape:
        return [prefix]
    if len(shape) == 1:
        return [f"{prefix}[{i}]" for i in range(1, shape[0] + 1)]
    return [f"{prefix}[{i},{j}]" for i in range(1, shape[0] + 1) for j in range(1, shape[1] + 1)]


def matrix_values(prefix: str, value) -> dict[str, float]:
    value = np.asarray(value, dtype=float)
    return dict(zip(names(prefix, value.shape), value.ravel().tolist(), strict=True))


def expected_interface(n: int, m: int) -> dict[str, list[str]]:
    """The variable names documented in docs/fmu.md (binding)."""
    v, mat = (n,), (n, n)
    inputs = [
        nm
        for p in ("x", "dx", "x_ref", "dx_ref", "u_excitation", "q", "q_ref")
        for nm in names(p, v)
    ]
    outputs = [nm for p in ("u", "x_hat", "u1", "u2") for nm in names(p, v)]
    outputs += [
        "identification_error",
        "tracking_error",
        "dead_zone_active",
        "w2_distance",
        "w2phi_condition",
        *names("w1", mat),
        *names("w2", mat),
    ]
    parameters = []
    for p in ("A", "K1P", "K2P", "Q0", "W1_0", "W2_0", "kp", "kd", "q4", "r4", "lambda_outer"):
        parameters += names(p, mat)
    for p in ("act_a", "act_b", "act_c", "input_bound", "torque_limit"):
        parameters += names(p, v)
    parameters += [
        "eta",
        "r",
        "series_parallel",
        "substeps",
        "learning",
        "mode",
        "compensator",
        "level",
        "k_sliding",
        "boundary_layer",
        "difference_interval",
        "k_local_optimal",
    ]
    parameters += names("a0", (m, n)) + names("b0", (m,))
    return {"input": inputs, "output": outputs, "parameter": parameters}


def run_steps(ctrl: Controller, inputs_at, steps: int, h: float = 0.01) -> list[list]:
    rows = []
    for k in range(steps):
        ctrl.set(inputs_at(k * h))
        assert ctrl.step(h) == 0, ctrl.errors()
        rows.append(ctrl.outputs())
    return rows


# ----------------------------------------------------------------------------------------
# model description
# ----------------------------------------------------------------------------------------


def test_fmpy_validation_reports_no_problems(controller_fmu: Path):
    assert validate_fmu(str(controller_fmu)) == []


def test_interface_has_the_contract_names_and_causalities(unpacked: Unpacked):
    causality = {v.name: v.causality for v in unpacked.md.modelVariables}
    m = sum(1 for name in causality if name.startswith("b0["))
    for kind, expected in expected_interface(N, m).items():
        for name in expected:
            assert causality.get(name) == kind, name


def test_shared_interface_tool_accepts_the_controller(unpacked: Unpacked):
    """The names /work/shared/tools/check_fmu_interface.py checks (inputs, outputs)."""
    tool = Path("/work/shared/tools/check_fmu_interface.py")
    if not tool.exists():  # the tool's rules are also covered by the test above
        expected = expected_interface(N, 0)
        wanted = {"input": expected["input"][: 4 * N], "output": expected["output"]}
    else:
        namespace: dict = {}
        exec(compile(tool.read_text(), str(tool), "exec"), namespace)
        wanted = namespace["controller_names"](N)
    causality = {v.name: v.causality for v in unpacked.md.modelVariables}
    missing = [nm for kind, group in wanted.items() for nm in group if causality.get(nm) != kind]
    assert missing == []


def test_every_variable_is_described_and_units_are_declared(unpacked: Unpacked):
    declared = {u.name for u in unpacked.md.unitDefinitions}
    for v in unpacked.md.modelVariables:
        assert v.description, v.name
        if v.unit is not None:
            assert v.unit in declared
    units = {v.name: v.unit for v in unpacked.md.modelVariables}
    assert units["u[1]"] == "N.m"
    assert units["q[2]"] == "rad"
    assert units["difference_interval"] == "s"


def test_outputs_are_calculated_and_parameters_fixed(unpacked: Unpacked):
    # initialization computes the outputs from the inputs (FMI 2.0 §2.2.7: not "exact")
    for v in unpacked.md.modelVariables:
        if v.causality == "output":
            assert v.initial == "calculated", v.name
            assert v.start is None, v.name
        if v.causality == "parameter":
            assert v.variability == "fixed", v.name


def test_parameters_default_to_the_papers_section_4_values(unpacked: Unpacked):
    start = {v.name: v.start for v in unpacked.md.modelVariables}
    for prefix, value in PAPER_DEFAULTS.items():
        for name, expected in matrix_values(prefix, value).items():
            assert float(start[name]) == expected, name
    assert start["series_parallel"] in (True, "true")  # (84)
    assert int(start["mode"]) == 1  # control
    assert int(start["level"]) == 0  # position level, x = θ
    assert int(start["n"]) == N


def test_model_description_advertises_state_handling(unpacked: Unpacked):
    cs = unpacked.md.coSimulation
    assert cs.canGetAndSetFMUstate
    assert cs.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize


def test_build_is_reproducible(tmp_path: Path, controller_fmu: Path):
    from fmu_controller.build import build_controller_fmu

    again = build_controller_fmu(tmp_path, n=N)
    assert again.read_bytes() == controller_fmu.read_bytes()


def test_bundled_modules_have_unique_names(controller_fmu: Path):
    import zipfile

    with zipfile.ZipFile(controller_fmu) as archive:
        files = archive.namelist()
        slave = archive.read("resources/slavemodule.txt").decode().strip()
    top_level = {f.split("/")[1].removesuffix(".py") for f in files if f.startswith("resources/")}
    assert slave.startswith("neurofmu_controller_slave_")
    assert not any(name == "fmu_controller" for name in top_level)
    assert any(name.startswith("neurofmu_core_") for name in top_level)


# ----------------------------------------------------------------------------------------
# outputs after initialization and the control laws
# ----------------------------------------------------------------------------------------

X0 = np.array([0.3, -0.2])
DX0 = np.array([0.1, 0.4])
XREF = np.array([1.0, 0.5])
DXREF = np.array([0.2, 0.0])


def initial_inputs() -> dict[str, float]:
    values = {}
    for i in IDX:
        values[f"x[{i}]"] = X0[i - 1]
        values[f"dx[{i}]"] = DX0[i - 1]
        values[f"x_ref[{i}]"] = XREF[i - 1]
        values[f"dx_ref[{i}]"] = DXREF[i - 1]
    return values


def test_initial_outputs_follow_the_pd_law_87(unpacked: Unpacked):
    with controller(unpacked) as c:
        c.initialize({"compensator": PD}, initial_inputs())
        expected_u = -10.0 * (X0 - XREF) - 5.0 * (DX0 - DXREF)
        np.testing.assert_allclose(c.vector("u"), expected_u, rtol=1e-15)
        np.testing.assert_array_equal(c.vector("x_hat"), X0)  # x̂(0) = x(0)
        w1 = np.array(c.get(names("w1", (N, N)))).reshape(N, N)
        w2 = np.array(c.get(names("w2", (N, N)))).reshape(N, N)
        np.testing.assert_array_equal(w1, PAPER_DEFAULTS["W1_0"])
        np.testing.assert_array_equal(w2, PAPER_DEFAULTS["W2_0"])
        identification, tracking, distance = c.get(
            ["identification_error", "tracking_error", "w2_distance"]
        )
        assert identification == 0.0
        assert distance == 0.0
        assert tracking == pytest.approx(np.linalg.norm(X0 - XREF), rel=1e-15)


def test_initial_control_is_the_feedback_linearization_40(unpacked: Unpacked):
    """Compensator NONE: γ(u) = U1 = [W2φ(x)]⁻¹ [ϕ − A x* − W1 σ(x)] (40) with (4), (5), (84)."""
    a, b, c_ = 2.0, 2.0, 0.5
    logistic = a / (1.0 + np.exp(-b * X0))
    sigma, phi = logistic - c_, logistic + c_
    w2phi = PAPER_DEFAULTS["W2_0"] @ np.diag(phi)
    rhs = DXREF - PAPER_DEFAULTS["A"] @ XREF - PAPER_DEFAULTS["W1_0"] @ sigma
    expected = np.linalg.solve(w2phi, rhs)
    with controller(unpacked) as c:
        c.initialize({"compensator": NONE}, initial_inputs())
        np.testing.assert_allclose(c.vector("u"), expected, rtol=1e-12)
        np.testing.assert_allclose(c.vector("u1"), expected, rtol=1e-12)
        np.testing.assert_array_equal(c.vector("u2"), np.zeros(N))
        assert c.get(["w2phi_condition"])[0] == pytest.approx(np.linalg.cond(w2phi), rel=1e-9)


def test_sliding_mode_compensation_as_printed_in_90(unpacked: Unpacked):
    """Default (C) form of the paper: U2 = −k sgn(θ − θ*) with k = 10."""
    with controller(unpacked) as c:
        c.initialize({"compensator": SLIDING}, initial_inputs())
        np.testing.assert_array_equal(c.vector("u2"), -10.0 * np.sign(X0 - XREF))


def test_identify_mode_applies_the_excitation(unpacked: Unpacked):
    with controller(unpacked) as c:
        c.initialize({"mode": 0}, open_loop_inputs(0.0))
        for k in range(50):
            t = 0.01 * k
            c.set(open_loop_inputs(t))
            assert c.step(0.01) == 0
            assert c.vector("u").tolist() == [7.0 * math.sin(t), 0.0]


@pytest.mark.parametrize(
    "limits",
    [{"torque_limit": 2.0}, {"torque_limit[1]": 2.0, "torque_limit[2]": 0.5}],
    ids=["one for every joint", "per joint"],
)
def test_torque_limit_clips_the_control_joint_by_joint(unpacked: Unpacked, limits):
    bound = np.array([limits.get("torque_limit[1]", 2.0), limits.get("torque_limit[2]", 2.0)])
    with controller(unpacked) as c:
        c.initialize({"compensator": PD, **limits}, initial_inputs())
        pd = -10.0 * (X0 - XREF) - 5.0 * (DX0 - DXREF)
        assert np.all(np.abs(pd) > bound)  # both joints limited
        np.testing.assert_array_equal(c.vector("u"), np.clip(pd, -bound, bound))


def table_starts() -> dict:
    """Name -> start value in the FMU's variable table (outputs: the core's initial outputs)."""
    from fmu_controller.variables import variable_table

    return {v.name: v.start for v in variable_table(N).variables}


def test_outputs_after_default_initialization_are_the_cores(unpacked: Unpacked):
    # the outputs are calculated (no start in the model description): the core's outputs
    # after initialization with the defaults and all inputs at 0, as the variable table has them
    start = table_starts()
    with controller(unpacked) as c:
        c.initialize()
        for name, value in zip(unpacked.names("output"), c.outputs(), strict=True):
            expected = start[name]
            assert value == expected, name


def test_step_timing_u_from_inputs_at_t_identifier_to_t_plus_h(unpacked: Unpacked):
    """doStep(t, h): u(t) from the inputs set for t (PD (87)), x̂ advanced to t + h."""
    with controller(unpacked) as c:
        c.initialize({"compensator": PD}, initial_inputs())
        x_hat_0 = c.vector("x_hat")
        x1 = np.array([0.7, 0.1])
        c.set_vector("x", x1)
        assert c.step(0.01) == 0
        np.testing.assert_allclose(c.vector("u"), -10.0 * (x1 - XREF) - 5.0 * (DX0 - DXREF))
        assert not np.array_equal(c.vector("x_hat"), x_hat_0)


# ----------------------------------------------------------------------------------------
# FMU state
# ----------------------------------------------------------------------------------------

STATE_TEST_PARAMETERS = {"compensator": APPROXIMATE, "torque_limit": 20.0}


def record(c: Controller):
    return c.outputs


def test_save_at_50_restore_and_rerun_to_100_is_bit_identical(unpacked: Unpacked):
    with controller(unpacked, logging=False) as c:
        c.initialize(STATE_TEST_PARAMETERS)
        loop = RobotLoop(c)
        loop.run_until(50.0)
        saved = c.slave.getFMUstate()
        plant_state, t_saved = loop.state.copy(), loop.t
        first = loop.run_until(100.0, record(c))
        c.slave.setFMUstate(saved)
        loop.state, loop.t, c.time = plant_state.copy(), t_saved, t_saved
        second = loop.run_until(100.0, record(c))
        c.slave.freeFMUstate(saved)
    assert len(first) == 5000
    assert first == second  # bit-identical, element by element


def test_serialized_state_restores_in_a_new_instance(unpacked: Unpacked):
    with controller(unpacked, logging=False) as c:
        c.initialize(STATE_TEST_PARAMETERS)
        loop = RobotLoop(c)
        loop.run_until(5.0)
        state = c.slave.getFMUstate()
        blob = c.slave.serializeFMUstate(state)
        c.slave.freeFMUstate(state)
        plant_state, t_saved = loop.state.copy(), loop.t
        first = loop.run_until(8.0, record(c))
    assert bytes(blob[:8]) == b"NFMUSTAT"  # the portable binary format of every FMU, not pickle
    with controller(unpacked, name="fresh", logging=False) as fresh:
        fresh.slave.setupExperiment(startTime=0.0)
        fresh.slave.enterInitializationMode()
        fresh.set({"compensator": SLIDING})  # overwritten by the restored parameters
        fresh.slave.exitInitializationMode()
        restored = fresh.slave.deSerializeFMUstate(blob)
        fresh.slave.setFMUstate(restored)
        fresh.slave.freeFMUstate(restored)
        assert fresh.get(["compensator"]) == [APPROXIMATE]
        loop = RobotLoop(fresh)
        loop.state, loop.t, fresh.time = plant_state, t_saved, t_saved
        second = loop.run_until(8.0, record(fresh))
    assert first == second


HOSTILE = [
    b"",
    b"\xff\xfe\x00garbage",
    b"[1, 2, 3]",
    b'{"format": "something-else"}',
    b'{"format": "neurofmu-controller-state", "version": 1}',
    b'{"format": "neurofmu-controller-state", "version": 99, "n": 2}',
    b"[" * 100000,
    b'{"format": "neurofmu-controller-state", "version": "%s%s%n"}',  # printf in the message
    b"NFMUSTAT" + bytes(100),  # our magic, then nothing that checks out
]


@pytest.mark.parametrize("blob", HOSTILE, ids=range(len(HOSTILE)))
def test_hostile_state_bytes_are_rejected_without_a_crash(unpacked: Unpacked, blob: bytes):
    with controller(unpacked) as c:
        c.initialize({"mode": 0}, open_loop_inputs(0.0))
        reference = run_steps(c, open_loop_inputs, 3)
        before = c.outputs()
        state = c.slave.deSerializeFMUstate(blob)
        assert c.status(c.slave.setFMUstate, state) == ERROR
        c.slave.freeFMUstate(state)
        assert any("setFMUstate" in e and "state unchanged" in e for e in c.errors())
        assert c.outputs() == before
        assert len(run_steps(c, open_loop_inputs, 2)) == 2
    assert len(reference) == 3


def _state_identity(unpacked: Unpacked) -> str:
    info = Path(unpacked.directory) / "resources" / "neurofmu_controller_build.json"
    return json.loads(info.read_text())["state_identity"]


def test_tampered_state_values_are_rejected(unpacked: Unpacked):
    """A real snapshot, re-encoded with a valid checksum but a NaN weight, another identity or
    a value too few, is refused, atomically; re-encoded unchanged it is accepted."""
    identity = _state_identity(unpacked)
    with controller(unpacked) as c:
        c.initialize({"mode": 0}, open_loop_inputs(0.0))
        run_steps(c, open_loop_inputs, 3)
        state = c.slave.getFMUstate()
        blob = bytes(c.slave.serializeFMUstate(state))
        c.slave.freeFMUstate(state)
        before = c.outputs()
        saved = decode_state(blob, identity, len(unpacked.vr))
        fields = (saved.phase, saved.message, saved.time)
        values, model = list(saved.values), list(saved.model_state)
        nan_weight = [*model[:2], math.nan, *model[3:]]  # W1[1,1], after x̂ (n = 2)
        bad = [
            encode_state(identity, *fields, values, nan_weight),
            encode_state("another FMU", *fields, values, model),
            encode_state(identity, *fields, values[:-1], model),
        ]
        for forged in bad:
            restored = c.slave.deSerializeFMUstate(forged)
            assert c.status(c.slave.setFMUstate, restored) == ERROR
            c.slave.freeFMUstate(restored)
            assert c.outputs() == before
        assert len([e for e in c.errors() if "state unchanged" in e]) == 3
        restored = c.slave.deSerializeFMUstate(encode_state(identity, *fields, values, model))
        assert c.status(c.slave.setFMUstate, restored) == 0
        c.slave.freeFMUstate(restored)


@pytest.mark.parametrize("direction", ["pythonfmu to native", "native to pythonfmu"])
def test_a_state_of_one_controller_fmu_restores_into_the_other(
    unpacked: Unpacked, unpacked_native: Unpacked, direction: str
):
    """Both controller FMUs write one format with one identity: a snapshot of one, restored
    into the other, continues bit-identically, and both then save the same bytes."""
    source, target = (unpacked, unpacked_native)
    if direction == "native to pythonfmu":
        source, target = target, source
    with controller(source, logging=False) as a, controller(target, name="b", logging=False) as b:
        for c in (a, b):
            assert c.initialize({"mode": 0}, open_loop_inputs(0.0)) == 0
        run_steps(a, open_loop_inputs, 30)
        run_steps(b, open_loop_inputs, 7)  # elsewhere, to be overwritten
        state = a.slave.getFMUstate()
        blob = bytes(a.slave.serializeFMUstate(state))
        a.slave.freeFMUstate(state)
        restored = b.slave.deSerializeFMUstate(blob)
        assert b.status(b.slave.setFMUstate, restored) == 0, b.errors()
        b.slave.freeFMUstate(restored)
        b.time = a.time
        assert b.outputs() == a.outputs()
        assert run_steps(b, open_loop_inputs, 20) == run_steps(a, open_loop_inputs, 20)
        saved = [c.slave.getFMUstate() for c in (a, b)]
        blobs = [bytes(c.slave.serializeFMUstate(s)) for c, s in zip((a, b), saved, strict=True)]
        assert blobs[0] == blobs[1]


def test_reset_returns_to_the_initial_state(unpacked: Unpacked):
    with controller(unpacked, logging=False) as c:
        c.initialize({"mode": 0, "eta": 0.01}, open_loop_inputs(0.0))
        first = run_steps(c, open_loop_inputs, 200)
        c.slave.reset()
        start = table_starts()
        assert c.get(["eta"]) == [start["eta"]]  # parameters back to start values
        assert c.get(["u[1]"]) == [start["u[1]"]]  # outputs back to their values before init
        c.initialize({"mode": 0, "eta": 0.01}, open_loop_inputs(0.0))
        second = run_steps(c, open_loop_inputs, 200)
    assert first == second


def test_instances_in_one_process_are_independent(unpacked: Unpacked):
    configs = [
        {"compensator": SLIDING, "k_sliding": 5.0, "torque_limit": 20.0},
        {"compensator": APPROXIMATE, "torque_limit": 20.0, "eta": 0.05},
    ]
    alone = []
    for params in configs:
        with controller(unpacked, logging=False) as c:
            c.initialize(params, open_loop_inputs(0.0))
            alone.append(run_steps(c, open_loop_inputs, 100))
    a = Controller(unpacked, name="a", logging=False)
    b = Controller(unpacked, name="b", logging=False)
    try:
        a.initialize(configs[0], open_loop_inputs(0.0))
        b.initialize(configs[1], open_loop_inputs(0.0))
        together: dict[str, list] = {"a": [], "b": []}
        for k in range(100):
            for key, c in (("a", a), ("b", b)) if k % 2 else (("b", b), ("a", a)):
                c.set(open_loop_inputs(0.01 * k))
                assert c.step(0.01) == 0
                together[key].append(c.outputs())
    finally:
        a.free()
        b.free()
    assert together["a"] == alone[0]
    assert together["b"] == alone[1]
    assert alone[0] != alone[1]


MEMORY_SCRIPT = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {harness!r})
    from controller_fmu_harness import Unpacked, Controller
    from pathlib import Path

    def rss_kib():
        for line in open("/proc/self/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1])

    unpacked = Unpacked.of(Path({fmu!r}))
    def cycle():
        c = Controller(unpacked, logging=False)
        c.initialize({{"mode": 0}})
        c.step(0.01)
        c.free()
    for _ in range({warmup}):
        cycle()
    before = rss_kib()
    for _ in range({cycles}):
        cycle()
    print(before, rss_kib(), len(sys.path))
    """
)


def test_instantiate_free_cycles_do_not_grow_memory(controller_fmu: Path):
    script = MEMORY_SCRIPT.format(
        harness=str(Path(__file__).parent), fmu=str(controller_fmu), warmup=100, cycles=1000
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=False
    )
    assert done.returncode == 0, done.stderr[-2000:]
    before, after, path_entries = map(int, done.stdout.split())
    assert after - before < 5 * 1024, f"RSS grew by {(after - before) / 1024:.1f} MiB"
    assert path_entries < 50  # one sys.path entry per FMU, not one per instantiation


# ----------------------------------------------------------------------------------------
# errors: the host always survives
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(("name", "value"), [("x[2]", math.nan), ("dx_ref[1]", math.inf)])
def test_non_finite_input_rejects_the_step_naming_the_input(unpacked: Unpacked, name, value):
    with controller(unpacked) as c:
        c.initialize({"mode": 0}, open_loop_inputs(0.0))
        reference = run_steps(c, open_loop_inputs, 3)
        before = c.outputs()
        c.set({name: value})
        assert c.step(0.01) == ERROR
        assert c.outputs() == before  # nothing committed
        [record_] = [r for r in c.log if r.status == "error"]
        assert record_.category == "logStatusError"
        assert f"input {name} is not finite" in record_.message
        c.set({**open_loop_inputs(0.03), name: 0.0})  # the instance goes on working
        assert c.step(0.01) == 0, c.errors()
    assert reference


INVALID_PARAMETERS = [
    ({"A[1,1]": 1.0}, "A", "Hurwitz"),
    ({"eta": -1.0}, "eta", ">= 0"),
    ({"r": 100.0}, "r", "W2"),
    ({"act_b[2]": -1.0}, "act_b", ""),
    ({"Q0[1,2]": 0.5}, "Q0", "symmetric"),
    ({"substeps": 0}, "substeps", "integer"),
    ({"compensator": 9}, "compensator", "9"),
    ({"kp[1,1]": -1.0}, "kp", "definite"),
    ({"torque_limit": -1.0}, "torque_limit", ">= 0"),
    ({"inverse_threshold": 0.0}, "inverse_threshold", "> 0"),
]


@pytest.mark.parametrize(
    ("values", "parameter", "rule"), INVALID_PARAMETERS, ids=[p for _, p, _ in INVALID_PARAMETERS]
)
def test_invalid_parameter_fails_at_exit_initialization_naming_it(
    unpacked: Unpacked, values, parameter, rule
):
    with controller(unpacked) as c:
        assert c.initialize(values) == ERROR
        errors = c.errors()
        assert len(errors) == 1
        assert errors[0].startswith(f"invalid parameter {parameter}: ")
        assert rule in errors[0]
        assert c.step(0.01) == ERROR
        assert c.errors()[-1].startswith("doStep rejected: invalid parameter")
    with controller(unpacked) as fine:  # the process and the FMU are still usable
        fine.initialize({"mode": 0})
        assert fine.step(0.01) == 0


def test_infeasible_riccati_design_says_so(unpacked: Unpacked):
    """(D) with the LQ gain and the minimal Λ4 (76): (70) needs −A⁻ᵀQ4 symmetric > 0."""
    values = {"compensator": LOCAL_OPTIMAL, "k_local_optimal": -1.0}
    values.update(matrix_values("A", [[-1.0, 5.0], [0.0, -1.0]]))
    with controller(unpacked) as c:
        assert c.initialize(values) == ERROR
        [error] = c.errors()
        assert error.startswith("infeasible design: Riccati (70)")
        assert c.step(0.01) == ERROR


def test_lq_gain_of_a_feasible_design_is_used(unpacked: Unpacked):
    """k_local_optimal < 0 selects K = R4⁻¹P4 with P4 = −A⁻ᵀQ4 (76): U2 = −K Δ*."""
    with controller(unpacked) as c:
        c.initialize({"compensator": LOCAL_OPTIMAL, "k_local_optimal": -1.0}, initial_inputs())
        a, q4, r4 = PAPER_DEFAULTS["A"], PAPER_DEFAULTS["q4"], PAPER_DEFAULTS["r4"]
        gain = np.linalg.solve(r4, -np.linalg.solve(a.T, q4))
        np.testing.assert_allclose(c.vector("u2"), -gain @ (X0 - XREF), rtol=1e-12)


def test_singular_w2phi_gives_finite_outputs(unpacked: Unpacked):
    """W2⁰ of rank 1 (‖W2⁰‖_F = 6 > r = 5 is allowed): the robust inverse keeps u finite."""
    values = matrix_values("W2_0", [[3.0, 3.0], [3.0, 3.0]])
    with controller(unpacked) as c:
        c.initialize(values, initial_inputs())
        assert c.get(["w2phi_condition"]) == [math.inf]
        assert np.all(np.isfinite(c.vector("u")))
        assert any("σmin" in r.message for r in c.log if r.status == "warning")
        for k in range(20):
            c.set(initial_inputs())
            assert c.step(0.01) == 0, c.errors()
            for name, value in zip(unpacked.names("output"), c.outputs(), strict=True):
                if name == "w2phi_condition":  # inf documents the singularity; never NaN
                    assert not math.isnan(value)
                elif not isinstance(value, bool):
                    assert math.isfinite(value), (name, k)


def test_parameters_cannot_change_after_initialization(unpacked: Unpacked):
    with controller(unpacked) as c:
        c.initialize({"mode": 0}, open_loop_inputs(0.0))
        assert c.set({"eta": 0.5}) == ERROR
        assert c.get(["eta"]) == [0.1]
        assert "parameter eta is fixed" in c.errors()[-1]
        c.set(open_loop_inputs(0.0))
        assert c.step(0.01) == 0


def test_quiet_by_default_no_messages_while_stepping(unpacked: Unpacked):
    with controller(unpacked) as c:
        c.initialize({"mode": 0}, open_loop_inputs(0.0))
        at_init = len(c.log)
        run_steps(c, open_loop_inputs, 300, h=0.005)  # the design step: no coarse-step warning
        assert len(c.log) == at_init
        assert {r.category for r in c.log} <= {"logEvents", "logStatusWarning"}


def test_debug_logging_categories_filter_messages(unpacked: Unpacked):
    with controller(unpacked) as c:
        c.slave.setDebugLogging(True, ["logStatusError"])
        assert c.initialize({"mode": 0, "eta": -1.0}) == ERROR
        assert {r.category for r in c.log} == {"logStatusError"}
    with controller(unpacked) as c:  # the paper's defaults: a warning and the summary
        c.slave.setDebugLogging(True, ["logAll"])
        assert c.initialize() == OK
        assert {r.category for r in c.log} == {"logStatusWarning", "logEvents"}
    with controller(unpacked) as c:
        c.slave.setDebugLogging(False, [])
        assert c.initialize({"eta": -1.0}) == ERROR
        assert c.log == []


# ----------------------------------------------------------------------------------------
# structure: n and the QP constraint rows are build options
# ----------------------------------------------------------------------------------------


def test_n3_variant_validates_and_has_the_structural_names(controller_fmu_n3: Path, unpacked_n3):
    assert validate_fmu(str(controller_fmu_n3)) == []
    causality = {v.name: v.causality for v in unpacked_n3.md.modelVariables}
    for kind, expected in expected_interface(3, 2).items():
        for name in expected:
            assert causality.get(name) == kind, name
    assert "x[4]" not in causality
    assert "b0[3]" not in causality


def test_n3_constrained_local_optimal_respects_77(unpacked_n3: Unpacked):
    """A0 (U1 + U2) ≤ B0 of (77) holds for the applied compensation (rows: U_1, U_2 ≤ 0.5)."""
    a0 = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    b0 = np.array([0.5, 0.5])
    values = {"compensator": LOCAL_OPTIMAL, **matrix_values("a0", a0), **matrix_values("b0", b0)}

    def inputs(t: float) -> dict[str, float]:
        out = {f"x[{i}]": 0.3 * math.sin(t + i) for i in (1, 2, 3)}
        out.update({f"x_ref[{i}]": 1.0 for i in (1, 2, 3)})
        return out

    with controller(unpacked_n3) as c:
        c.initialize(values, inputs(0.0))
        for k in range(20):
            c.set(inputs(0.01 * k))
            assert c.step(0.01) == 0, c.errors()
            u1, u2 = c.vector("u1", 3), c.vector("u2", 3)
            assert np.all(a0 @ (u1 + u2) <= b0 + 1e-9)


def test_fmus_of_different_n_share_one_process(unpacked: Unpacked, unpacked_n3: Unpacked):
    with controller(unpacked) as two, controller(unpacked_n3) as three:
        two.initialize({"mode": 0}, open_loop_inputs(0.0))
        three.initialize({"mode": 0})
        for _ in range(5):
            assert two.step(0.01) == 0
            assert three.step(0.01) == 0
        assert two.get(["n"]) == [2]
        assert three.get(["n"]) == [3]
        assert len(three.vector("x_hat", 3)) == 3


# ----------------------------------------------------------------------------------------
# misuse by the host and plain fmpy use
# ----------------------------------------------------------------------------------------


def test_unknown_value_references_are_logged_not_fatal(unpacked: Unpacked):
    with controller(unpacked) as c:
        c.initialize({"mode": 0})
        assert c.status(c.slave.getReal, [99999]) == ERROR
        assert c.status(c.slave.setReal, [99999], [1.0]) == ERROR
        assert c.status(c.slave.setInteger, [unpacked.vr["u[1]"]], [1]) == ERROR  # an output
        assert len(c.errors()) == 3
        assert c.step(0.01) == 0


def test_step_outside_step_mode_is_rejected(unpacked: Unpacked):
    with controller(unpacked) as c:
        assert c.step(0.01) == ERROR  # before initialization
        assert "phase 'instantiated'" in c.errors()[-1]
        c.initialize({"mode": 0})
        assert c.step(0.0) == ERROR  # no zero-length communication step
        c.slave.terminate()
        assert c.step(0.01) == ERROR
        c.slave.reset()  # back to instantiated; usable again
        c.initialize({"mode": 0})
        assert c.step(0.01) == 0


def test_build_rejects_non_structural_sizes(tmp_path: Path):
    from fmu_controller.build import build_controller_fmu

    with pytest.raises(ValueError, match="n: must be a positive integer"):
        build_controller_fmu(tmp_path, n=0)
    with pytest.raises(ValueError, match="n_constraints"):
        build_controller_fmu(tmp_path, n=2, n_constraints=-1)


def test_fmpy_simulate_fmu_records_u_of_the_previous_communication_point(controller_fmu: Path):
    """simulate_fmu stores the outputs after doStep(t, h) at t + h: there u = u(t)."""
    from fmpy import simulate_fmu

    times = np.linspace(0.0, 1.0, 101)
    signal = np.array(
        list(zip(times, 7.0 * np.sin(times), strict=True)),
        dtype=[("time", float), ("u_excitation[1]", float)],
    )
    result = simulate_fmu(
        str(controller_fmu),
        stop_time=1.0,
        output_interval=0.01,
        start_values={"mode": 0},
        input=signal,
        output=["u[1]", "x_hat[1]"],
    )
    np.testing.assert_allclose(result["u[1]"][1:], 7.0 * np.sin(result["time"][:-1]), atol=1e-12)


def test_learned_weights_carry_over_to_the_next_run(unpacked: Unpacked):
    """Remark 4 as a loop of co-simulations: final w1, w2 outputs → W1_0, W2_0 parameters."""
    w_names = names("w1", (N, N)) + names("w2", (N, N))
    with controller(unpacked, logging=False) as first:
        first.initialize({"mode": 0}, open_loop_inputs(0.0))
        run_steps(first, open_loop_inputs, 300)
        learned = first.get(w_names)
    assert learned[:4] != PAPER_DEFAULTS["W1_0"].ravel().tolist()  # it did learn
    carried = {
        name.replace("w1", "W1_0").replace("w2", "W2_0"): value
        for name, value in zip(w_names, learned, strict=True)
    }
    with controller(unpacked, logging=False) as second:
        second.initialize({"mode": 0, **carried}, open_loop_inputs(0.0))
        assert second.get(w_names) == learned  # exact through FMI doubles
        assert second.get(["w2_distance"]) == [0.0]


def test_velocity_level_routes_q_and_the_outer_loop(unpacked: Unpacked):
    """Velocity level: x = θ̇, q = θ. PD (87) on θ − θ*, θ̇ − θ̇*; Δ* = θ̇ − v*, v* = θ̇* − Λ(θ − θ*)."""
    theta, theta_ref = np.array([0.4, -0.1]), np.array([1.0, 0.3])
    rate, rate_ref = np.array([0.2, 0.5]), np.array([0.0, 0.1])
    inputs = {}
    for i in IDX:
        inputs.update({f"q[{i}]": theta[i - 1], f"q_ref[{i}]": theta_ref[i - 1]})
        inputs.update({f"x[{i}]": rate[i - 1], f"x_ref[{i}]": rate_ref[i - 1]})
    lam = 2.0 * np.eye(N)  # lambda_outer default (docs/fmu.md)
    with controller(unpacked) as c:
        c.initialize({"level": 1, "compensator": PD}, inputs)
        expected = -10.0 * (theta - theta_ref) - 5.0 * (rate - rate_ref)
        np.testing.assert_allclose(c.vector("u"), expected, rtol=1e-15)
        v_star = rate_ref - lam @ (theta - theta_ref)
        assert c.get(["tracking_error"])[0] == pytest.approx(np.linalg.norm(rate - v_star))


# ----------------------------------------------------------------------------------------
# the status shim (fmu_controller/fmu/neurofmu_status_shim.c)
# ----------------------------------------------------------------------------------------


def test_status_shim_is_the_linux_binary(controller_fmu: Path):
    import zipfile

    with zipfile.ZipFile(controller_fmu) as archive:
        files = set(archive.namelist())
        info = json.loads(archive.read("resources/neurofmu_controller_build.json"))
    assert info["status_shim"] is True
    assert "binaries/linux64/NeuroController.so" in files
    assert "binaries/linux64/neurofmu_pythonfmu_export.so" in files


def test_errors_are_fmi2error_even_with_logging_off(unpacked: Unpacked):
    with controller(unpacked, logging=False) as c:
        assert c.initialize({"mode": 0}, open_loop_inputs(0.0)) == OK
        c.set({"x[1]": math.nan})
        assert c.step(0.01) == ERROR
        assert c.log == []  # loggingOn = false: the host hears nothing
    with controller(unpacked, logging=False) as c:
        assert c.initialize({"eta": -1.0}) == ERROR


def test_without_a_compiler_the_fmu_falls_back_to_discard(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
):
    import fmu_controller.build as build

    monkeypatch.setattr(build.shutil, "which", lambda name: None)
    with pytest.warns(RuntimeWarning, match="without its status shim"):
        fmu = build.build_controller_fmu(tmp_path, n=N)
    plain = Unpacked.of(fmu, tmp_path / "unpacked")
    with controller(plain) as c:
        assert c.initialize({"mode": 0}, open_loop_inputs(0.0)) == OK
        c.set({"x[1]": math.nan})
        assert c.step(0.01) == 2  # pythonfmu's own mapping of do_step() -> False
        assert "input x[1] is not finite" in c.errors()[0]


def test_identifier_uses_dx_and_qp_on_input_default_false(unpacked: Unpacked):
    with controller(unpacked) as c:
        assert c.get(["identifier_uses_dx", "qp_on_input"]) == [False, False]


def test_identifier_uses_dx_changes_only_the_learning_error(unpacked: Unpacked):
    """identifier_uses_dx = true compares x̂ with x + τ·dx inside a step (first-order hold):
    with learning off the weights stay W⁰ and x̂ (2)/(84) does not depend on dx, so x̂ is the
    same; with learning on, the learning error (15) differs, hence the weights after the step."""
    inputs = {**initial_inputs(), "dx[1]": 3.0, "dx[2]": -2.0}
    results = {}
    for learning in (False, True):
        for uses_dx in (False, True):
            with controller(unpacked) as c:
                parameters = {
                    "identifier_uses_dx": uses_dx,
                    "learning": learning,
                    "compensator": PD,
                }
                assert c.initialize(parameters, inputs) == 0, c.errors()
                assert c.step(0.01) == 0, c.errors()
                results[learning, uses_dx] = (c.vector("x_hat"), c.outputs)
    np.testing.assert_array_equal(results[False, False][0], results[False, True][0])
    assert results[True, False][1] != results[True, True][1]


def test_qp_on_input_constrains_the_applied_input(unpacked_n3: Unpacked):
    """qp_on_input = true: (77) on the applied γ(u) = U1 + [W2φ]⁻¹U2 of (39); without
    saturation and torque limit u = γ(u), so A0 u ≤ B0 holds for the FMU's output u. As
    printed (false) the constraint is on U1 + U2 instead, which here lets u exceed B0."""
    a0 = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    b0 = np.array([0.2, 0.2])

    def inputs(t: float) -> dict[str, float]:
        out = {f"x[{i}]": 0.3 * math.sin(t + i) for i in (1, 2, 3)}
        out.update({f"x_ref[{i}]": 1.0 for i in (1, 2, 3)})
        return out

    worst = {}
    for on_input in (False, True):
        values = {
            "compensator": LOCAL_OPTIMAL,
            "qp_on_input": on_input,
            **matrix_values("a0", a0),
            **matrix_values("b0", b0),
        }
        with controller(unpacked_n3) as c:
            c.initialize(values, inputs(0.0))
            excess = []
            for k in range(20):
                c.set(inputs(0.01 * k))
                assert c.step(0.01) == 0, c.errors()
                excess.append(float(np.max(a0 @ c.vector("u", 3) - b0)))
            worst[on_input] = max(excess)
    assert worst[True] <= 1e-9
    assert worst[False] > 1e-3
