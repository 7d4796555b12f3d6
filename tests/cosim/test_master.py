"""The master's ordering, timing, batching, recording and divergence detection.

Expected values come from the exact zero-order-hold discretisation of the test loop
(y' = a·y + b·u, u = k·(r − y) sampled), never from the master itself.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from cosim.errors import ScenarioError
from cosim.master import DivergenceWarning, Master, run_system, simulate_system

H = 0.01


def _zoh(a: float, b: float, h: float) -> tuple[float, float]:
    e = math.exp(a * h)
    return e, (e - 1.0) / a * b


def test_gauss_seidel_is_a_zero_delay_sampled_data_loop(lag_loop):
    a, b, k, r, y0 = -1.0, 1.5, 2.0, 1.0, 0.5
    result = simulate_system(lag_loop(), stop_time=2.0, step_size=H)
    e, g = _zoh(a, b, H)
    y = [y0]
    for _ in range(200):
        y.append(e * y[-1] + g * k * (r - y[-1]))  # u_k = k(r − y(t_k)) held over the step
    np.testing.assert_allclose(result["plant.y"], y, rtol=0, atol=1e-13)
    # the control recorded at t_{k+1} is the one held over [t_k, t_{k+1}]
    np.testing.assert_allclose(result["ctrl.u"][1:], k * (r - np.array(y[:-1])), atol=1e-13)
    np.testing.assert_allclose(result["time"], np.arange(201) * H, atol=1e-15)


def test_jacobi_adds_one_step_of_delay(lag_loop):
    a, b, k, r, y0 = -1.0, 1.5, 2.0, 1.0, 0.5
    result = simulate_system(lag_loop(), stop_time=2.0, step_size=H, algorithm="jacobi")
    e, g = _zoh(a, b, H)
    y = [y0, e * y0 + g * k * (r - y0)]  # first step uses the control after initialization
    for _ in range(199):
        y.append(e * y[-1] + g * k * (r - y[-2]))  # u_k = k(r − y(t_{k−1}))
    np.testing.assert_allclose(result["plant.y"], y, rtol=0, atol=1e-13)


def test_steady_state_of_the_loop(lag_loop):
    # fixed point of y = e·y + g·k·(r − y): y = g k r / (1 − e + g k) = b k r / (−a + b k)
    result = simulate_system(lag_loop(), stop_time=30.0, step_size=H, output_interval=1.0)
    assert result["plant.y"][-1] == pytest.approx(1.5 * 2.0 / (1.0 + 3.0), abs=1e-12)
    assert len(result) == 31


def _count_python_calls(master: Master, counts: dict[str, int]) -> None:
    """Count the Python loop's FMI calls (it calls the slaves' ctypes functions)."""
    for slave in master.slaves.values():
        for key, attr in (("set", "set_real"), ("get", "get_real"), ("step", "do_step")):
            original = getattr(slave, attr)

            def counted(*args, _f=original, _k=key):
                counts[_k] += 1
                return _f(*args)

            setattr(slave, attr, counted)


def _count_c_calls(master: Master, counts: dict[str, int]) -> None:
    """Count the C loop's FMI calls: it calls the functions fmpy resolved by address, so each
    is replaced by a C-callable counting wrapper of the prototype fmpy gave it."""
    keep = []
    for slave in master.slaves.values():
        dll = slave.fmu.dll
        for key, name in (("set", "fmi2SetReal"), ("get", "fmi2GetReal"), ("step", "fmi2DoStep")):
            original = getattr(dll, name)

            def counted(*args, _f=original, _k=key):
                counts[_k] += 1
                return _f(*args)

            wrapper = ctypes.CFUNCTYPE(original.restype, *original.argtypes)(counted)
            keep.append(wrapper)
            setattr(dll, name, wrapper)
    master._count_wrappers = keep  # alive while the master runs


@pytest.mark.parametrize("loop", ["python", "fast"])
def test_one_batched_set_and_get_per_fmu_and_step(lag_loop, loop):
    with Master(lag_loop()) as master:
        counts = {"set": 0, "get": 0, "step": 0}
        (_count_python_calls if loop == "python" else _count_c_calls)(master, counts)
        outcome = master.run(1.0, H, progress=False, loop=loop)
    assert outcome.settings["loop"] == loop
    # 100 steps, 2 FMUs: one setReal (all connected inputs), one doStep, one getReal each,
    # plus one getReal per FMU after initialization (made through the slaves' own functions,
    # which only the Python loop's count sees)
    initial = 2 if loop == "python" else 0
    assert counts == {"set": 200, "get": 200 + initial, "step": 200}


def test_reused_master_reproduces_a_run_after_reset(lag_loop):
    with Master(lag_loop()) as master:
        first = master.run(1.0, H, progress=False).result
        master.run(0.5, H, progress=False, parameters={"ctrl": {"k": 5.0}})
        again = master.run(1.0, H, progress=False).result
    np.testing.assert_array_equal(first, again)


def test_divergence_stops_at_the_bound_and_keeps_the_record(lag_loop):
    # open loop (k = 0) unstable plant y = y0·e^{t}: crosses 10 at t* = ln(10 / 0.5)
    outcome = run_system(lag_loop(a=1.0, k=0.0, bound=10.0), 10.0, H, 0.1)
    t_star = math.log(10.0 / 0.5)
    assert outcome.diverged
    assert t_star <= outcome.diverged_at < t_star + H + 1e-12
    assert "plant.y" in outcome.reason
    assert "exceeds the bound 10" in outcome.reason
    result = outcome.result
    assert result["time"][-1] == pytest.approx(outcome.diverged_at)
    assert abs(result["plant.y"][-1]) > 10.0
    assert np.all(np.abs(result["plant.y"][:-1]) <= 10.0)
    assert len(result) == math.floor(t_star / 0.1) + 2


def test_non_finite_values_stop_the_run(lag_loop):
    outcome = run_system(lag_loop(a=2000.0, k=0.0, bound=math.inf), 5.0, H)  # e^{20} a step
    assert outcome.diverged
    assert "not finite" in outcome.reason
    with pytest.warns(DivergenceWarning):
        simulate_system(lag_loop(a=2000.0, k=0.0), 5.0, H)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"stop_time": 1.005, "step_size": 0.01}, "simulation.stop_time"),
        ({"stop_time": 1.0, "step_size": 0.01, "output_interval": 0.015}, "output_interval"),
        ({"stop_time": 1.0, "step_size": -0.01}, "simulation.step_size"),
    ],
)
def test_bad_timing_is_named(lag_loop, kwargs, field):
    with pytest.raises(ScenarioError, match=field):
        run_system(lag_loop(), **kwargs)


def test_unknown_variables_are_named(lag_loop, test_fmus):
    from cosim.system import Component, Connection, System

    system = lag_loop()
    bad = System(
        system.components,
        [*system.connections[:2], Connection("plant.nope", "plant.u")],
        system.sources,
    )
    with pytest.raises(ScenarioError, match="plant has no variable 'nope'"):
        Master(bad)
    with pytest.raises(ScenarioError, match=r"components\.plant\.parameters\.zz"):
        run_system(System([Component("plant", test_fmus["lag"], {"zz": 1.0})]), 1.0, H)


def test_one_value_for_a_vector_parameter_sets_every_element():
    """``torque_limit = 50.0`` in a scenario means the same limit on every joint; a list sets
    them one by one; one number for a square matrix is that number times the identity."""
    from cosim.master import _flatten_parameter

    matrix = ["A[1,1]", "A[1,2]", "A[2,1]", "A[2,2]"]
    names = ["torque_limit[1]", "torque_limit[2]", *matrix, "a0[1,1]", "a0[1,2]", "eta"]
    variables = dict.fromkeys(names)
    assert _flatten_parameter("torque_limit", 50.0, variables) == {
        "torque_limit[1]": 50.0,
        "torque_limit[2]": 50.0,
    }
    assert _flatten_parameter("torque_limit", [150.0, 28.0], variables) == {
        "torque_limit[1]": 150.0,
        "torque_limit[2]": 28.0,
    }
    assert _flatten_parameter("eta", 0.1, variables) == {"eta": 0.1}
    assert _flatten_parameter("A", -20.0, variables) == dict(
        zip(matrix, [-20.0, 0.0, 0.0, -20.0], strict=True)
    )
    assert _flatten_parameter("a0", 1.0, variables) == {"a0": 1.0}  # 1×2: not guessed
    assert _flatten_parameter("nope", 1.0, variables) == {"nope": 1.0}  # "has no variable"
