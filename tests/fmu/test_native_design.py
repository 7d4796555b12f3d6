"""The native FMU's design-time solvers (native_design.c) held against the Python core.

The C code runs in ``NeuroControllerNative.fmu`` at exitInitializationMode; here it is compiled
alone and called through ctypes on the same parameter sets that the Python configuration
(:func:`fmu_controller.variables.configuration`) validates, so accept/reject decisions and the
derived quantities (P3 of (59), the gains of (61), (78), the weight of (72), the dead zone of
(17)) are compared directly (1e-10 relative).
"""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess

import numpy as np
import pytest

from fmu_controller import variables
from fmu_controller.errors import ConfigurationError, InfeasibleDesignError
from fmu_controller.native_fmu import SOURCE_DIR

_P = ctypes.POINTER(ctypes.c_double)


class _Parameters(ctypes.Structure):
    _fields_ = [
        ("n", ctypes.c_size_t),
        ("compensator", ctypes.c_int),
        ("sliding_p3_inverse", ctypes.c_int),
        ("pd_any_gains", ctypes.c_int),
        ("eta", ctypes.c_double),
        ("r", ctypes.c_double),
        ("k_sliding", ctypes.c_double),
        ("disturbance_bound", ctypes.c_double),
        ("k_local_optimal", ctypes.c_double),
        *[
            (name, _P)
            for name in ("a_matrix", "k1p", "k2p", "q0", "w2_0", "q4", "r4", "kp", "kd", "lo")
        ],
    ]


class _Derived(ctypes.Structure):
    _fields_ = [
        ("dead_zone_threshold", ctypes.c_double),
        ("sigma_min_w2_0", ctypes.c_double),
        ("singular_weight_warning", ctypes.c_int),
        ("has_p4", ctypes.c_int),
        *[(name, _P) for name in ("p3", "sliding_gain", "p4", "gain", "weight")],
    ]


@pytest.fixture(scope="module")
def design_library(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler")
    out = tmp_path_factory.mktemp("design") / "native_design.so"
    command = [compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared"]
    command += ["-o", str(out), str(SOURCE_DIR / "native_design.c"), "-lm"]
    subprocess.run(command, check=True, timeout=120)
    lib = ctypes.CDLL(str(out))
    lib.neurofmu_design_workspace_size.restype = ctypes.c_size_t
    lib.neurofmu_design_workspace_size.argtypes = [ctypes.c_size_t]
    lib.neurofmu_design_derive.restype = ctypes.c_int
    lib.neurofmu_eigenvalues.restype = ctypes.c_int
    return lib


def _array(matrix: np.ndarray) -> ctypes.Array:
    flat = np.ascontiguousarray(matrix, dtype=float).ravel()
    return (ctypes.c_double * flat.size)(*flat)


def derive(lib: ctypes.CDLL, values: dict, compensator: int) -> tuple[int, str, dict]:
    """Run the C design on FMU parameter values; (status, message, derived matrices)."""
    n = values["A"].shape[0]
    keep = {k: _array(values[k]) for k in ("A", "K1P", "K2P", "Q0", "W2_0", "q4", "r4", "kp")}
    keep["kd"], keep["lambda_outer"] = _array(values["kd"]), _array(values["lambda_outer"])
    p = _Parameters(n, compensator, int(values["sliding_p3_inverse"]), int(values["pd_any_gains"]))
    p.eta, p.r = values["eta"], values["r"]
    p.k_sliding, p.disturbance_bound = values["k_sliding"], values["disturbance_bound"]
    p.k_local_optimal = values["k_local_optimal"]
    for field, key in zip(
        ("a_matrix", "k1p", "k2p", "q0", "w2_0", "q4", "r4", "kp", "kd", "lo"),
        ("A", "K1P", "K2P", "Q0", "W2_0", "q4", "r4", "kp", "kd", "lambda_outer"),
        strict=True,
    ):
        setattr(p, field, ctypes.cast(keep[key], _P))
    buffers = {
        k: (ctypes.c_double * (n * n))() for k in ("p3", "sliding_gain", "p4", "gain", "weight")
    }
    d = _Derived(0.0, 0.0, 0, 0, *[ctypes.cast(buffers[k], _P) for k in buffers])
    work = (ctypes.c_double * lib.neurofmu_design_workspace_size(n))()
    message = ctypes.create_string_buffer(512)
    status = lib.neurofmu_design_derive(
        ctypes.byref(p), work, ctypes.byref(d), message, ctypes.c_size_t(512)
    )
    out = {k: np.array(buffers[k][:]).reshape(n, n) for k in buffers}
    out["dead_zone_threshold"] = d.dead_zone_threshold
    out["warning"] = bool(d.singular_weight_warning)
    out["has_p4"] = bool(d.has_p4)
    return status, message.value.decode("utf-8"), out


def defaults(n: int) -> dict:
    table = variables.variable_table(n)
    out = {}
    for group in table.groups:
        if group.causality != "parameter":
            continue
        starts = [table.variables[vr].start for vr in table.group_range(group.name)]
        out[group.name] = np.array(starts).reshape(group.shape) if group.shape else starts[0]
    return out


def python_design(values: dict) -> tuple[object, Exception | None]:
    n = values["A"].shape[0]
    try:
        config, _ = variables.configuration(variables.variable_table(n).config, values)
    except (ConfigurationError, InfeasibleDesignError, variables.ParameterError) as exc:
        return None, exc
    return config, None


def _rng_hurwitz(rng: np.random.Generator, n: int, symmetric: bool) -> np.ndarray:
    m = rng.normal(size=(n, n))
    if symmetric:
        return -(m @ m.T) - 0.5 * np.eye(n)
    return m - (np.max(np.linalg.eigvals(m).real) + 0.7) * np.eye(n)


CASES = [
    # (n, compensator, changes); compensators: 1 exact, 3 sliding, 4 local optimal
    (2, 4, {}),
    (2, 4, {"k_local_optimal": -1.0}),
    (2, 3, {"sliding_p3_inverse": True, "disturbance_bound": 0.5, "k_sliding": 10.0}),
    (3, 4, {"k_local_optimal": math.nan}),
    (6, 3, {"sliding_p3_inverse": True}),
    (6, 4, {"k_local_optimal": -1.0}),
    (1, 4, {"k_local_optimal": -1.0}),
]


@pytest.mark.parametrize(("n", "compensator", "changes"), CASES)
@pytest.mark.parametrize("seed", [0, 1])
def test_derived_quantities_equal_the_python_design(design_library, n, compensator, changes, seed):
    rng = np.random.default_rng(seed)
    values = defaults(n) | {"compensator": compensator} | changes
    if seed:
        values["A"] = _rng_hurwitz(rng, n, symmetric=compensator == 4)
        # Q4 commuting with A keeps −Q4A⁻¹ of (70) symmetric (else (70) has no SPD solution)
        q4 = values["A"].T @ values["A"] + np.eye(n)  # = A² + I for a symmetric A
        values["q4"] = 0.5 * (q4 + q4.T)
        values["r4"] = np.diag(rng.uniform(0.05, 1.0, n))
    config, error = python_design(values)
    assert error is None, error
    status, message, c = derive(design_library, values, compensator)
    assert status == 0, message
    rel = {"rtol": 1e-10, "atol": 1e-12}
    np.testing.assert_allclose(c["p3"], config.p3, **rel)
    np.testing.assert_allclose(c["sliding_gain"], config.sliding_gain_matrix, **rel)
    np.testing.assert_allclose(c["gain"], config.local_optimal_gain, **rel)
    np.testing.assert_allclose(c["weight"], config.local_optimal_weight, **rel)
    assert c["has_p4"] == (config.p4 is not None)
    if config.p4 is not None:
        np.testing.assert_allclose(c["p4"], config.p4, **rel)
    assert c["dead_zone_threshold"] == pytest.approx(config.identifier.dead_zone_threshold, 1e-12)
    # theory, not only agreement: P3 solves (59)
    a = values["A"]
    np.testing.assert_allclose(a.T @ c["p3"] + c["p3"] @ a, -np.eye(n), atol=1e-10)


def _unstable(v):
    v["A"] = np.array([[0.1, 0.0], [0.0, -1.0]])


def _complex_rate(v):
    v["K1P"] = np.array([[1.0, -2.0], [2.0, 1.0]])


def _asymmetric_q4(v):
    v["q4"] = np.array([[1.0, 0.2], [0.0, 1.0]])


def _sliding_gain_too_small(v):
    v.update(compensator=3, sliding_p3_inverse=True, disturbance_bound=100.0, k_sliding=1.0)


def _infeasible_p4(v):  # −Q4A⁻¹ is not symmetric for this A: (70) has no SPD solution
    v.update(k_local_optimal=-1.0, A=np.array([[-1.0, 2.0], [0.0, -1.5]]))


def _radius_too_large(v):
    v["r"] = 100.0


def _indefinite_q0(v):
    v["Q0"] = np.diag([1.0, -1.0])


def _nan_kp(v):
    v["kp"] = np.array([[math.nan, 0.0], [0.0, 1.0]])


def _zero_k_local_optimal(v):
    v["k_local_optimal"] = 0.0


def _indefinite_pd_gain(v):
    v["kd"] = np.diag([1.0, -1.0])


def _nonpositive_lambda(v):
    v["lambda_outer"] = np.diag([1.0, -1.0])


@pytest.mark.parametrize(
    ("change", "parameter"),
    [
        (_unstable, "parameter A"),
        (_complex_rate, "parameter K1P"),
        (_asymmetric_q4, "parameter q4"),
        (_sliding_gain_too_small, "parameter k_sliding"),
        (_infeasible_p4, "Riccati (70)"),
        (_radius_too_large, "parameter r"),
        (_indefinite_q0, "parameter Q0"),
        (_nan_kp, "parameter kp"),
        (_zero_k_local_optimal, "parameter k_local_optimal"),
        (_nonpositive_lambda, "parameter lambda_outer"),
        (_indefinite_pd_gain, "parameter kd"),
    ],
)
def test_a_design_the_python_core_rejects_is_rejected_with_its_reason(
    design_library, change, parameter
):
    values = defaults(2)
    change(values)
    _, error = python_design(values)
    assert error is not None  # the reference rejects it ...
    status, message, _ = derive(design_library, values, int(values["compensator"]))
    assert status != 0  # ... and so does the C design, naming the same rule
    assert message.startswith(parameter), message


def test_pd_any_gains_accepts_an_indefinite_linear_law(design_library):
    values = defaults(2) | {"pd_any_gains": True}
    _indefinite_pd_gain(values)
    assert python_design(values)[1] is None
    status, message, _ = derive(design_library, values, int(values["compensator"]))
    assert status == 0, message


def test_paper_defaults_warn_of_a_possibly_singular_w2(design_library):
    values = defaults(2)  # r = 5 >= σmin(W2⁰) ≈ 0.35 (IdentifierConfig.paper)
    status, _, c = derive(design_library, values, int(values["compensator"]))
    assert status == 0
    assert c["warning"]


@pytest.mark.parametrize("seed", range(4))
def test_eigenvalues_equal_numpy(design_library, seed):
    rng = np.random.default_rng(seed)
    n = 1 + seed * 2
    a = rng.normal(size=(n, n))
    re, im, work = (ctypes.c_double * n)(), (ctypes.c_double * n)(), (ctypes.c_double * (n * n))()
    assert design_library.neurofmu_eigenvalues(_array(a), re, im, ctypes.c_size_t(n), work) == 0
    ours = np.sort_complex(np.array(re[:]) + 1j * np.array(im[:]))
    np.testing.assert_allclose(ours, np.sort_complex(np.linalg.eigvals(a)), rtol=1e-10, atol=1e-12)
