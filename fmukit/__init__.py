"""The FMU kit: what every FMU neurofmu builds shares.

- ``include/``: the FMI 2.0 standard headers, the one folder every C file compiles against
  (the plant and controller FMUs, the pythonfmu status shim, the test FMUs);
- :mod:`fmukit.text`: numbers and strings as C and XML literals;
- :mod:`fmukit.compiler`: the C compiler, its flags and how it is run;
- :mod:`fmukit.archive`: the platform folder and the deterministic FMU zip writer.

Nothing here knows a model: ``fmu_controller`` and ``plant_models`` both build on this package
and never import each other.
"""

from pathlib import Path

#: The FMI 2.0 standard headers (``fmi2Functions.h``, ``fmi2FunctionTypes.h``,
#: ``fmi2TypesPlatform.h``).
INCLUDE_DIR = Path(__file__).resolve().parent / "include"
#: File names of the FMI 2.0 standard headers in :data:`INCLUDE_DIR`.
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")

__all__ = ["FMI_HEADERS", "INCLUDE_DIR"]
