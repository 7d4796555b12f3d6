"""``python -m cosim.validation FMU ...`` — the same as ``neurofmu validate FMU ...``."""

import sys

from .command import main

sys.exit(main())
