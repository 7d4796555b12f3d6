"""The FMU kit: what every FMU neurofmu builds shares.

- ``include/``: the FMI 2.0 standard headers, the one folder every C file compiles against
  (the plant and controller FMUs, the pythonfmu status shim, the test FMUs);
- ``csrc/``: the one FMI 2.0 co-simulation plumbing (``fmi2_cosim.c``) and the model
  interface it is written against (``fmu_model.h``): a C FMU is a model file on it;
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
#: The plumbing and its model interface.
CSRC_DIR = Path(__file__).resolve().parent / "csrc"
PLUMBING_SOURCES = ("fmi2_cosim.c", "fmu_model.h")


def common_sources() -> dict[str, bytes]:
    """What every C FMU ships and compiles besides its model: the FMI headers and the
    plumbing (file name → content)."""
    files = {name: (INCLUDE_DIR / name).read_bytes() for name in FMI_HEADERS}
    files |= {name: (CSRC_DIR / name).read_bytes() for name in PLUMBING_SOURCES}
    return files


__all__ = ["CSRC_DIR", "FMI_HEADERS", "INCLUDE_DIR", "PLUMBING_SOURCES", "common_sources"]
