"""``NeuroControllerNative.fmu`` in the project's minimal C host, with no environment at all.

The pythonfmu FMU needs libpython preloaded and PYTHONHOME/PYTHONPATH in a C host
(``test_c_host.py``); the native FMU needs nothing: the host runs with an empty environment and
prints the same numbers as fmpy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from c_host_harness import fmpy_reference, host_outputs, run_host
from controller_fmu_harness import Unpacked

pytestmark = pytest.mark.timeout(300)


def test_native_fmu_runs_in_the_c_host_with_an_empty_environment(
    host: Path, unpacked_native: Unpacked
):
    done = run_host(host, Path(unpacked_native.directory), unpacked_native, {})
    assert "exit 0" in done.stdout, done.stderr
    np.testing.assert_array_equal(host_outputs(done), fmpy_reference(unpacked_native))
