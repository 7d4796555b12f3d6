"""Run every ``benchmarks/bench_*.py`` module (or the ones named) and print their figures.

Each module exposes ``main() -> None`` and prints its measurements together with ratios against
a baseline measured in the same run, so figures from a noisy machine stay comparable.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    """Run the selected benchmark modules; returns the exit code."""
    available = sorted(
        p.stem.removeprefix("bench_") for p in Path(__file__).parent.glob("bench_*.py")
    )
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks",
        description="Speed measurements, each printed with ratios against a baseline measured "
        "in the same run (build the FMUs first: python build_fmu.py).",
    )
    parser.add_argument(
        "names",
        nargs="*",
        metavar="NAME",
        help=f"benchmarks to run (default: all): {', '.join(available)}",
    )
    selected = parser.parse_args(argv).names or available
    unknown = [name for name in selected if name not in available]
    if unknown:
        print(f"benchmarks: unknown benchmark {unknown[0]!r}; available: {', '.join(available)}")
        return 2
    for name in selected:
        print(f"== {name} ==", flush=True)
        importlib.import_module(f"benchmarks.bench_{name}").main()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
