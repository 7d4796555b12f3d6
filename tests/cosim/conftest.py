"""Fixtures of the co-simulation tests: tiny pythonfmu FMUs with known exact behaviour."""

from __future__ import annotations

from pathlib import Path

import pytest

FMU_SOURCES = Path(__file__).parent / "fmus"


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``lag`` (y' = a·y + b·u, exact under zero-order hold) and ``gain`` (u = k·(r − y)).

    Both carry the project's status shim: plain pythonfmu 0.7.0 FMUs can abort the process that
    loaded them at its exit (a double destruction), which fails the tests that run ``neurofmu``
    in a subprocess and check its exit code.
    """
    from pythonfmu import FmuBuilder

    from fmu_controller.build import add_status_shim

    dest = tmp_path_factory.mktemp("cosim-test-fmus")
    fmus = {}
    for name in ("lag", "gain"):
        fmus[name] = Path(FmuBuilder.build_FMU(FMU_SOURCES / f"cosim_test_{name}.py", dest=dest))
        assert add_status_shim(fmus[name]), "the status shim needs a C compiler (cc or $CC)"
    return fmus


@pytest.fixture
def lag_loop(test_fmus: dict[str, Path]):
    """A sampled-data loop: gain controller (k = 2) and lag plant (a = −1, b = 1.5, y0 = 0.5)."""
    from cosim.sources import Constant
    from cosim.system import Component, Connection, System

    def make(**overrides: float) -> System:
        plant = {"a": -1.0, "b": 1.5, "y0": 0.5}
        plant.update({k: v for k, v in overrides.items() if k in plant})
        gain = {"k": overrides.get("k", 2.0)}
        return System(
            components=[
                Component("ctrl", test_fmus["gain"], gain),
                Component("plant", test_fmus["lag"], plant),
            ],
            connections=[
                Connection("plant.y", "ctrl.y"),
                Connection("ref.value[1]", "ctrl.r"),
                Connection("ctrl.u", "plant.u"),
            ],
            sources={"ref": Constant((overrides.get("r", 1.0),))},
            bounds={"plant.y": overrides.get("bound", 1e6)},
        )

    return make


@pytest.fixture
def interrupt_after(monkeypatch: pytest.MonkeyPatch):
    """``interrupt_after(seconds)``: every run of the master from then on is "Ctrl-C'd" that many
    seconds after its stepping starts (the master's SIGINT flag set by a timer)."""
    import contextlib
    import threading

    import cosim.master

    def install(seconds: float) -> None:
        @contextlib.contextmanager
        def flag_set_later(flag: list[bool]):
            flag[0] = False
            timer = threading.Timer(seconds, flag.__setitem__, (0, True))
            timer.start()
            try:
                yield
            finally:
                timer.cancel()

        monkeypatch.setattr(cosim.master, "_sigint_flag", flag_set_later)

    return install
