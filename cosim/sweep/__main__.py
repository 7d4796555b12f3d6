"""``python -m cosim.sweep CAMPAIGN.toml ...`` — same as ``neurofmu sweep``."""

import sys

from cosim.sweep.cli import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
