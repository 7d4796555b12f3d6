"""Pieces of the harness: bit-exact comparison, the progress file, phase descriptions."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

from cosim.validation.harness import RETURNED, CallTracker, Trajectory, first_difference
from cosim.validation.runner import describe_phase


def _trajectory(*rows: list[float]) -> Trajectory:
    return Trajectory(["a", "b"], [0.01 * k for k in range(len(rows))], [list(r) for r in rows])


def test_identical_runs_compare_equal_even_with_nan():
    run = _trajectory([1.0, math.nan], [2.0, math.nan])
    assert first_difference(run, _trajectory([1.0, math.nan], [2.0, math.nan])) is None


def test_one_ulp_and_signed_zero_are_differences():
    base = _trajectory([1.0, 0.0], [2.0, 0.0])
    ulp = _trajectory([1.0, 0.0], [math.nextafter(2.0, 3.0), 0.0])
    assert first_difference(base, ulp).startswith("a differs at t=0.01")
    signed = _trajectory([1.0, -0.0], [2.0, 0.0])
    difference = first_difference(base, signed)
    assert difference.startswith("b differs at t=0: 0.0 vs -0.0")
    assert difference.endswith("(1 of 2 samples differ)")


def test_different_lengths_are_a_difference():
    assert first_difference(_trajectory([1.0, 2.0]), _trajectory([1.0, 2.0], [1.0, 2.0])) == (
        "different lengths: 1 and 2 samples"
    )


def test_progress_file_holds_the_last_call_after_the_process_is_killed(tmp_path):
    # the writer dies by SIGKILL right after marking a call: the mark must be readable
    progress = tmp_path / "progress"
    code = (
        "import os, signal, sys\n"
        "from cosim.validation.harness import CallTracker\n"
        "t = CallTracker(sys.argv[1])\n"
        "t.mark('fmi2Instantiate'); t.mark('~fmi2Instantiate'); t.mark('fmi2DoStep')\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    process = subprocess.run([sys.executable, "-c", code, str(progress)], env=env, check=False)
    assert process.returncode == -signal.SIGKILL
    assert CallTracker.read(progress) == "fmi2DoStep"


def test_phases_read_as_during_after_or_before():
    assert describe_phase("fmi2DoStep") == "during fmi2DoStep"
    assert describe_phase(RETURNED + "fmi2GetReal") == "after fmi2GetReal returned"
    assert describe_phase("") == "before the first FMI call"
