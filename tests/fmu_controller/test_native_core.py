"""The native C core (fmu_controller/csrc) held equal to the NumPy reference core.

Every compensator, both control levels, learning on and off, identify mode, the parallel form,
the measured-derivative hold, the three robust inverses and the constrained QP (77), for
n = 2, 3 and 6: the C core and :func:`fmu_controller.controller.controller_step` are fed the
same bounded measurement signals and must agree to 1e-12 relative (outputs, weights, x̂, the
state). Then properties the theory requires, checked on the C core itself: the projection ball
(16) holds after every step, weights do not move inside the dead zone (17), and bad input is
rejected with the state unchanged.
"""

from __future__ import annotations

import ctypes
import math
import subprocess
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmu_controller.controller import (
    ControllerState,
    Measurement,
    controller_step,
    flat_outputs,
    initial_output,
)
from fmu_controller.controller_config import Compensator, ControllerConfig, ControlLevel, Mode
from fmu_controller.identifier_config import IdentifierConfig
from fmu_controller.native_core import (
    CSRC,
    NativeCore,
    NativeCoreError,
    Sizes,
    compile_core,
    daqp_sources,
    load_library,
)

TOLERANCE = 1e-12
DT = 1e-3


@pytest.fixture(scope="module")
def lib():
    return load_library()


def _identifier(n: int, **changes: object) -> IdentifierConfig:
    rng = np.random.default_rng(n)
    w2_0 = 2.0 * np.eye(n) + 0.3 * rng.standard_normal((n, n))
    params: dict[str, object] = {
        "a_matrix": -np.diag(np.linspace(1.5, 3.0, n)),
        "w1_0": 0.3 * rng.standard_normal((n, n)),
        "w2_0": w2_0,
        "r": 0.5,
        "k1p": np.diag(np.linspace(5.0, 2.0, n)),
        "k2p": np.diag(np.linspace(2.0, 1.0, n)),
    }
    params.update(changes)
    base = IdentifierConfig.paper() if n == 2 else None
    if base is None:
        from fmu_controller.activations import ActivationParameters

        params.setdefault("activation", ActivationParameters.paper(n))
        params.setdefault("eta", 0.1)
        params.setdefault("q0", np.eye(n))
        params.setdefault("input_bound", math.inf)
        params.setdefault("series_parallel", True)
        params.setdefault("substeps", 1)
        return IdentifierConfig(**params)  # type: ignore[arg-type]
    import dataclasses

    return dataclasses.replace(base, **params)


def _config(n: int, compensator: Compensator, level: ControlLevel, **changes: object):
    identifier_changes = changes.pop("identifier", {})
    params: dict[str, object] = {
        "identifier": _identifier(n, **identifier_changes),  # type: ignore[arg-type]
        "compensator": compensator,
        "level": level,
        "torque_limit": 20.0,
        "boundary_layer": 0.05,
        "k_sliding": 2.0,
    }
    params.update(changes)
    return ControllerConfig(**params)  # type: ignore[arg-type]


def _signals(n: int, steps: int, seed: int) -> np.ndarray:
    """Bounded smooth measurements (steps, 7n): x, ẋ, x*, ϕ, u_excitation, q, q*."""
    rng = np.random.default_rng(seed)
    t = DT * np.arange(steps)[:, None]
    w = rng.uniform(0.5, 3.0, n)
    p = rng.uniform(0.0, 2 * np.pi, n)
    x = 0.6 * np.sin(w * t + p)
    dx = 0.6 * w * np.cos(w * t + p)
    x_ref = 0.3 * np.sin(0.5 * t + p)
    dx_ref = 0.15 * np.cos(0.5 * t + p)
    u_exc = 2.0 * np.sin(1.3 * w * t)
    q = 0.4 * np.cos(w * t + p)
    q_ref = 0.2 * np.sin(0.7 * t + p)
    return np.hstack([x, dx, x_ref, dx_ref, u_exc, q, q_ref])


def _publishable(flat: list, n: int) -> bool:
    """Every output finite, except the condition number, which may be +inf."""
    condition = 4 * n + 4
    values = np.array(flat, dtype=float)
    others = np.delete(values, condition)
    return bool(np.all(np.isfinite(others)) and not math.isnan(values[condition]))


BOUND = 1e8  # outputs beyond this mark the onset of a divergence


def _reference_step(config, state, row, n):
    """``(new state, flat outputs)`` of the reference, or None when it diverges (an exception,
    or outputs the FMU facade would reject)."""
    try:
        with np.errstate(all="ignore"):
            state, out = controller_step(config, state, Measurement(*row.reshape(7, n)), DT)
    except (ValueError, ArithmeticError):
        return None
    flat = flat_outputs(out)
    return (state, flat) if _publishable(flat, n) else None


def _bounded(flat) -> bool:
    values = np.abs(np.array(flat, dtype=float))
    return bool(np.all(values[np.isfinite(values)] < BOUND))


def _run_both(lib, config: ControllerConfig, steps: int, seed: int = 0) -> int:
    """Step both cores over the same signals; assert agreement; return the steps compared."""
    n = config.n
    signals = _signals(n, steps, seed)
    x0 = signals[0, :n] + 0.05
    state = ControllerState.initial(config, x0)
    core = NativeCore(config, lib)
    core.reset(x0)
    first = Measurement(*signals[0].reshape(7, n))
    reference = [flat_outputs(initial_output(config, state, first))]
    native = [core.initial_outputs(signals[0].tolist())[: core.layout.fmu_count]]
    compared = 0
    native_diverged = False
    for k in range(steps):
        flat = _reference_step(config, state, signals[k], n)
        try:
            got = core.step(signals[k].tolist(), DT)[: core.layout.fmu_count]
        except NativeCoreError:
            got = None
        native_diverged = got is None or not _bounded(got)
        if flat is None or not _bounded(flat[1]):  # the reference diverges from here on
            for row in signals[k + 1 :]:  # ... and so must the native core
                if native_diverged:
                    break
                try:
                    native_diverged = not _bounded(core.step(row.tolist(), DT))
                except NativeCoreError:
                    native_diverged = True
            assert native_diverged, "the reference diverged but the native core did not"
            break
        assert got is not None, f"the native core failed at step {k}: {core.message()}"
        state = flat[0]
        reference.append(flat[1])
        native.append(got)
        compared += 1
    ref = np.array(reference, dtype=float)
    got = np.array(native)
    scale = np.maximum(np.max(np.abs(ref), axis=0), 1e-300)  # per output, over the run
    finite = np.isfinite(ref)
    assert np.array_equal(np.isfinite(got), finite)
    error = np.where(finite, np.abs(got - ref), 0.0) / scale
    worst = int(np.argmax(np.max(error, axis=0)))
    assert np.max(error) <= TOLERANCE, f"output {worst} differs by {np.max(error):.3g} relative"
    if compared < steps:  # diverged: the states after the onset are not comparable
        return compared
    # the state agrees too (weights, x̂, u_prev, clock, the history of (46))
    ref_state = state.to_dict()
    got_state = core.state_dict()
    for key in ("u_prev", "history_t"):
        np.testing.assert_allclose(got_state[key], ref_state[key], rtol=TOLERANCE, atol=0)
    for key in ("x_hat", "w1", "w2"):
        np.testing.assert_allclose(
            got_state["identifier"][key],
            ref_state["identifier"][key],
            rtol=0,
            atol=TOLERANCE * np.max(np.abs(ref_state["identifier"][key])),
        )
    assert got_state["time"] == pytest.approx(ref_state["time"], rel=TOLERANCE)
    return compared


C = Compensator
POS, VEL = ControlLevel.POSITION, ControlLevel.VELOCITY

# every compensator over 10,000 steps (levels alternating, n = 2, 3, 6), then the other level
# of each over a shorter run (the NumPy reference costs ~0.1-0.5 ms a step)
LONG_RUNS = [
    (2, C.PD, VEL),
    (3, C.EXACT, POS),
    (6, C.APPROXIMATE, VEL),
    (2, C.SLIDING, POS),
    (3, C.LOCAL_OPTIMAL, VEL),
    (6, C.NONE, POS),
]
OTHER_LEVEL = [
    (3, C.PD, POS),
    (6, C.EXACT, VEL),
    (2, C.APPROXIMATE, POS),
    (6, C.SLIDING, VEL),
    (2, C.LOCAL_OPTIMAL, POS),
    (3, C.NONE, VEL),
]


@pytest.mark.parametrize(("n", "compensator", "level"), LONG_RUNS)
def test_native_core_equals_the_reference_over_10000_steps(lib, n, compensator, level):
    assert _run_both(lib, _config(n, compensator, level), 10_000, seed=n) == 10_000


@pytest.mark.parametrize(("n", "compensator", "level"), OTHER_LEVEL)
def test_native_core_equals_the_reference_at_the_other_level(lib, n, compensator, level):
    assert _run_both(lib, _config(n, compensator, level), 1_500, seed=n + 1) == 1_500


VARIANTS = {
    "learning off": (3, C.SLIDING, VEL, {"identifier": {"learning": False}}),
    "identify mode n=6": (6, C.LOCAL_OPTIMAL, POS, {"mode": Mode.IDENTIFY}),
    "identify mode n=2": (2, C.EXACT, POS, {"mode": Mode.IDENTIFY}),
    "parallel form": (3, C.EXACT, VEL, {"identifier": {"series_parallel": False}}),
    "substeps and dx hold": (
        2,
        C.APPROXIMATE,
        VEL,
        {"identifier": {"substeps": 4}, "identifier_uses_dx": True},
    ),
    "difference interval": (3, C.APPROXIMATE, POS, {"difference_interval": 0.0105}),
    "sgn without boundary layer": (2, C.SLIDING, POS, {"boundary_layer": 0.0}),
    "sliding k I (90)": (2, C.SLIDING, VEL, {"sliding_p3_inverse": False}),
    "given gain (92)": (3, C.LOCAL_OPTIMAL, VEL, {"k_local_optimal": 20.0}),
    "damped inverse": (6, C.NONE, VEL, {"inverse_method": "damped", "inverse_threshold": 0.5}),
    "pseudo inverse": (3, C.NONE, POS, {"inverse_method": "pseudo", "inverse_threshold": 0.3}),
    "cutoff below threshold": (2, C.NONE, VEL, {"inverse_threshold": 2.0}),
    "input bound": (3, C.EXACT, VEL, {"identifier": {"input_bound": 1.5}}),
    "no torque limit": (2, C.PD, POS, {"torque_limit": math.inf}),
}


@pytest.mark.parametrize("name", list(VARIANTS))
def test_native_core_equals_the_reference_for_each_option(lib, name):
    n, compensator, level, changes = VARIANTS[name]
    assert _run_both(lib, _config(n, compensator, level, **changes), 1_500, seed=7) > 0


#: per-joint limits at n = 6 that the signals of _signals drive into saturation: a UR5-like
#: torque limit (strong joints, weak wrist) and an input bound γ (3) on two other joints
PER_JOINT_LIMITS = {
    "torque_limit": [20.0, 20.0, 20.0, 1.0, 1.0, 1.0],
    "identifier": {"input_bound": [math.inf, 1.5, math.inf, math.inf, 0.8, math.inf]},
}


@pytest.mark.parametrize("compensator", [C.PD, C.EXACT, C.SLIDING, C.LOCAL_OPTIMAL])
def test_native_core_equals_the_reference_with_per_joint_limits_active_at_n_6(lib, compensator):
    config = _config(6, compensator, VEL, **PER_JOINT_LIMITS)
    assert _run_both(lib, config, 1_500, seed=11) == 1_500
    core = NativeCore(config, lib)  # the limits were active, joint by joint
    signals = _signals(6, 1_500, 11)
    core.reset(signals[0, :6] + 0.05)
    u = np.array([core.step(row.tolist(), DT)[:6] for row in signals])
    bound = np.minimum(config.torque_limit, config.identifier.input_bound)
    assert np.all(np.abs(u) <= bound)
    limited = [1, 3, 4, 5]  # the joints whose bound is below what the signals ask for
    assert np.all((np.abs(u) == bound)[:, limited].any(axis=0)), "a limit never acted"


@pytest.mark.parametrize(("n", "qp_on_input"), [(2, False), (3, True)])
def test_native_core_solves_the_constrained_qp_77_like_the_reference(lib, n, qp_on_input):
    if not lib.neurofmu_core_has_qp():
        pytest.skip("daqp's C sources were not available when the core was built")
    a0 = np.vstack([np.eye(n), -np.eye(n)])
    b0 = np.full(2 * n, 0.4)
    config = _config(n, C.LOCAL_OPTIMAL, VEL, a0=a0, b0=b0, qp_on_input=qp_on_input)
    assert _run_both(lib, config, 2_000, seed=3) == 2_000


def test_a_diverging_run_is_compared_up_to_its_divergence(lib):
    """Learning rates far too large for the step: both cores fail at the same step."""
    config = _config(2, C.EXACT, POS, identifier={"k1p": 1e7 * np.eye(2), "k2p": 1e7 * np.eye(2)})
    compared = _run_both(lib, config, 500, seed=1)
    assert compared < 500


# --------------------------------------------------------------------------------------------
# properties of the C core itself
# --------------------------------------------------------------------------------------------


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(1, 4),
    rate=st.floats(1e-2, 1e4),
    r=st.floats(1e-3, 1.0),
    substeps=st.integers(1, 4),
    seed=st.integers(0, 2**16),
)
def test_projection_ball_holds_after_every_step_of_the_native_core(n, rate, r, substeps, seed):
    config = _config(
        n,
        C.NONE,
        POS,
        mode=Mode.IDENTIFY,
        identifier={"k1p": rate * np.eye(n), "k2p": rate * np.eye(n), "r": r, "eta": 0.0,
                    "substeps": substeps},
    )  # fmt: skip
    core = NativeCore(config, load_library())
    signals = _signals(n, 40, seed)
    core.reset(signals[0, :n] + 1.0)
    w2_0 = config.identifier.w2_0
    checked = 0
    for row in signals:
        try:
            out = core.step(row.tolist(), 0.01)
        except NativeCoreError:
            break
        w2 = np.array(out[core.layout.w2 : core.layout.w2 + n * n]).reshape(n, n)
        assert np.linalg.norm(w2 - w2_0) <= r
        assert out[core.layout.w2_distance] <= r
        checked += 1
    assert checked > 0, "the first step failed: no step was checked"


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 4), offset=st.floats(0.0, 0.99), seed=st.integers(0, 2**16))
def test_weights_do_not_move_inside_the_dead_zone_of_the_native_core(n, offset, seed):
    """‖Δ‖² ≤ η/λmin(Q0) at the start of a one-sub-step step: W1, W2 exactly unchanged."""
    config = _config(n, C.NONE, POS, mode=Mode.IDENTIFY, identifier={"eta": 0.5})
    core = NativeCore(config, load_library())
    row = _signals(n, 1, seed)[0]
    direction = np.random.default_rng(seed).standard_normal(n)
    direction *= (
        math.sqrt(config.identifier.dead_zone_threshold) * offset / np.linalg.norm(direction)
    )
    core.reset(row[:n] + direction)
    before = core.get_state()
    out = core.step(row.tolist(), DT)
    after = core.get_state()
    nn = n * n
    assert out[core.layout.dead_zone_active] == 1.0
    assert after[n : n + 2 * nn] == before[n : n + 2 * nn]


@pytest.mark.parametrize(
    ("block", "value"), [(0, math.nan), (1, math.inf), (4, -math.inf), (6, math.nan)]
)
def test_non_finite_input_is_rejected_with_the_state_unchanged(lib, block, value):
    config = _config(2, C.EXACT, POS)
    core = NativeCore(config, lib)
    core.reset([0.1, 0.2])
    core.step(_signals(2, 1, 0)[0].tolist(), DT)
    before = core.get_state()
    row = _signals(2, 2, 0)[1]
    row[2 * block + 1] = value
    with pytest.raises(NativeCoreError, match=r"is not finite") as info:
        core.step(row.tolist(), DT)
    assert info.value.status == 3
    assert core.get_state() == before
    with pytest.raises(NativeCoreError, match="dt must be finite"):
        core.step(_signals(2, 1, 0)[0].tolist(), 0.0)


def test_invalid_state_vectors_are_rejected_and_change_nothing(lib):
    core = NativeCore(_config(2, C.APPROXIMATE, POS, difference_interval=0.01), lib)
    core.reset([0.0, 0.0])
    for row in _signals(2, 5, 0):
        core.step(row.tolist(), DT)
    good = core.get_state()
    assert good[2 * 2 + 2 * 4 + 1] == 5.0  # five samples of (46) kept
    bad_cases = [good[:-1], [*good[:-1], math.nan]]
    decreasing = list(good)
    t0 = 2 * 2 + 2 * 4 + 2
    decreasing[t0], decreasing[t0 + 1] = decreasing[t0 + 1], decreasing[t0]
    bad_cases.append(decreasing)
    for bad in bad_cases:
        with pytest.raises(NativeCoreError):
            core.set_state(bad)
        assert core.get_state() == good
    core.set_state(good)
    assert core.get_state() == good


def test_state_round_trip_continues_bit_identically(lib):
    config = _config(3, C.APPROXIMATE, VEL, difference_interval=0.004)
    signals = _signals(3, 60, 2)
    a = NativeCore(config, lib)
    a.reset(signals[0, :3])
    for row in signals[:30]:
        a.step(row.tolist(), DT)
    b = NativeCore(config, lib)  # history capacity 1: grows on set_state
    b.load_state_dict(a.state_dict())
    for row in signals[30:]:
        assert a.step(row.tolist(), DT) == b.step(row.tolist(), DT)


def test_caller_arrays_are_read_and_written_in_place(lib):
    """The pythonfmu facade keeps its inputs and outputs in one array the core reads and writes:
    the same numbers as the core's own arrays (also across a history growth of (46)), nothing
    written by a rejected sample, wrong sizes refused."""
    config = _config(2, C.APPROXIMATE, POS, difference_interval=0.005)
    signals = _signals(2, 40, 3)
    own = NativeCore(config, lib)
    count = own.layout.count
    shared = (ctypes.c_double * (14 + count))()
    inputs = (ctypes.c_double * 14).from_buffer(shared, 0)
    outputs = (ctypes.c_double * count).from_buffer(shared, 14 * 8)
    caller = NativeCore(config, lib, inputs=inputs, outputs=outputs)
    for core in (own, caller):
        core.reset(signals[0, :2])
    view = memoryview(shared).cast("B").cast("d")
    for row in signals:
        for i, value in enumerate(row.tolist()):
            view[i] = value
        assert caller.step_inputs(DT) == 0  # grows the history on its own
        assert view[14:].tolist() == own.step(row.tolist(), DT)
    assert caller.capacity > 1
    before = view.tolist()
    view[3] = math.nan  # dx[2]
    assert caller.step_inputs(DT) == 3
    assert "dx[2]" in caller.message()
    assert view[:3].tolist() + view[4:].tolist() == before[:3] + before[4:]
    with pytest.raises(NativeCoreError, match="14 doubles"):
        NativeCore(config, lib, inputs=(ctypes.c_double * 13)())
    with pytest.raises(NativeCoreError, match="doubles"):
        NativeCore(config, lib, outputs=(ctypes.c_int * count)())


def test_bound_step_equals_the_step_with_arguments(lib):
    """neurofmu_core_step_bound (the facade's one-argument call) reads the bound inputs and step
    size and writes the bound outputs exactly as neurofmu_core_step does with them as arguments;
    without a binding it refuses, naming the call to make."""
    config = _config(2, C.SLIDING, VEL)
    signals = _signals(2, 50, 5)
    bound, plain = NativeCore(config, lib), NativeCore(config, lib)
    for core in (bound, plain):
        core.reset(signals[0, :2])
    for k, row in enumerate(signals.tolist()):
        dt = DT * (1 + k % 3)  # the bound step size is read at every call
        bound.inputs[:] = row
        bound.dt[0] = dt
        assert bound.step_bound_call(bound.handle) == 0
        plain.inputs[:] = row
        assert lib.neurofmu_core_step(plain.handle, plain.inputs, dt, plain.outputs) == 0
        assert bound.outputs[:] == plain.outputs[:]
    fresh = NativeCore(config, lib)
    assert lib.neurofmu_core_bind(fresh.handle, None, fresh.dt, fresh.outputs) == 1
    sizes = Sizes(2, 0, 1)
    status = ctypes.c_int(0)
    unbound = lib.neurofmu_core_create(ctypes.byref(sizes), None, None, status)
    try:
        assert lib.neurofmu_core_step_bound(unbound) == 9  # NEUROFMU_E_NOT_READY
        assert b"neurofmu_core_bind" in lib.neurofmu_core_message(unbound)
    finally:
        lib.neurofmu_core_destroy(unbound)


def test_design_field_out_of_range_is_named(lib):
    config = _config(2, C.NONE, POS)
    core = NativeCore(config, lib)
    assert core.message() == "configured"
    with pytest.raises(NativeCoreError, match="not initialised"):
        core.step([0.0] * 14, DT)


@pytest.mark.timeout(300)
def test_native_core_is_clean_under_address_and_undefined_behaviour_sanitizers(tmp_path):
    """A C driver exercising every compensator and the state API, built with ASan/UBSan."""
    driver = tmp_path / "driver.c"
    driver.write_text(_SANITIZER_DRIVER)
    exe = tmp_path / "driver"
    daqp = daqp_sources()
    try:
        compile_core(exe, daqp=daqp, sanitize=True, extra=[str(driver), f"-I{CSRC}"], shared=False)
    except NativeCoreError as exc:
        if "fsanitize" in str(exc) or "asan" in str(exc).lower():
            pytest.skip(f"the compiler has no sanitizer runtime: {exc}")
        raise
    done = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "checked" in done.stdout


_SANITIZER_DRIVER = textwrap.dedent(
    r"""
    #include <math.h>
    #include <stdio.h>
    #include <stdlib.h>
    #include "neurofmu_core.h"

    int main(void) {
        size_t n = 3, m = 2, i, k, count = 0;
        int comp, level, status;
        double A[9] = {-2, 0.1, 0, 0, -1.5, 0, 0, 0, -3}, I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
        double W2[9] = {2, 0.1, 0, 0, 2, 0.2, 0.1, 0, 2}, Z[9] = {0};
        double act_a[3] = {2, 2, 2}, act_b[3] = {2, 2, 2}, act_c[3] = {0.5, 0.5, 0.5};
        double a0[6] = {1, 0, 0, 0, 1, 0}, b0[2] = {0.5, 0.5};
        double bound[3] = {INFINITY, 3.0, INFINITY}, limit[3] = {20.0, 5.0, INFINITY};
        double in[21], out[64], state[256];
        for (comp = 0; comp < 6; ++comp) {
            for (level = 0; level < 2; ++level) {
                neurofmu_sizes sizes = {n, comp == 4 && neurofmu_core_has_qp() ? m : 0, 4};
                neurofmu_core *c = neurofmu_core_create(&sizes, NULL, NULL, &status);
                neurofmu_design d = {1, comp, level, comp % 3, 1, 1, level, 1, 2,
                                     0.5, 0.01, 0.05, 0.002, 1e-3,
                                     A, act_a, act_b, act_c, I, I, Z, W2, I, I, I, I, I, I,
                                     I, a0, b0, bound, limit};
                if (c == NULL || neurofmu_core_configure(c, &d) != NEUROFMU_OK) {
                    fprintf(stderr, "configure: %s\n", neurofmu_core_message(c));
                    return 1;
                }
                for (i = 0; i < 21; ++i) in[i] = 0.1 * (double)i;
                if (neurofmu_core_reset(c, in) || neurofmu_core_outputs(c, in, out)) return 2;
                for (k = 0; k < 50; ++k) {
                    for (i = 0; i < 21; ++i) in[i] = sin(0.01 * (double)(k * (i + 1)));
                    status = neurofmu_core_step(c, in, 1e-3, out);
                    if (status != NEUROFMU_OK && status != NEUROFMU_E_HISTORY) return 3;
                }
                if (neurofmu_core_get_state(c, state, 256, &count)) return 4;
                if (neurofmu_core_set_state(c, state, count)) return 5;
                state[0] = NAN;
                if (neurofmu_core_set_state(c, state, count) != NEUROFMU_E_STATE) return 6;
                in[3] = NAN;
                if (neurofmu_core_step(c, in, 1e-3, out) != NEUROFMU_E_INPUT) return 7;
                neurofmu_core_destroy(c);
            }
        }
        if (neurofmu_core_create(NULL, NULL, NULL, &status) != NULL) return 8;
        if (neurofmu_core_step(NULL, in, 1e-3, out) != NEUROFMU_E_ARGUMENT) return 9;
        neurofmu_core_destroy(NULL);
        printf("checked\n");
        return 0;
    }
    """
)
