"""``NeuroControllerNative.fmu``: the FMI 2.0 C plumbing, the model code and their build.

The C sources in this folder (the FMI functions, the model's variable access and the
design-time solvers) are compiled together with the native core of ``fmu_controller/csrc``;
:mod:`fmu_controller.native_fmu.build` generates the model description and the value-reference
table from :mod:`fmu_controller.variables`.
"""

from pathlib import Path

#: Folder of the native FMU's C sources.
SOURCE_DIR = Path(__file__).resolve().parent
