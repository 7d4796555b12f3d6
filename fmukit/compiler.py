"""The C compiler every FMU build uses, its flags, and how it is run."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

__all__ = [
    "CFLAGS",
    "SANITIZE_FLAGS",
    "CompilerError",
    "cache_folder",
    "find_compiler",
    "run_compiler",
]

#: Flags of every C build: C99, no contraction into fused multiply-adds (results do not depend
#: on the target's instruction set), position-independent, only the declared API visible (the
#: FMI entry points are exported by ``fmi2Functions.h``), and every warning an error.
CFLAGS = (
    "-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-fvisibility=hidden",
    "-Wall", "-Wextra", "-Werror",
)  # fmt: skip
#: Extra flags of the AddressSanitizer/UndefinedBehaviorSanitizer builds of the tests.
SANITIZE_FLAGS = ("-g", "-O0", "-fsanitize=address,undefined", "-fno-omit-frame-pointer")
_TIMEOUT_S = 300


class CompilerError(RuntimeError):
    """No C compiler was found, or a compilation failed (the compiler's message included)."""


def cache_folder() -> Path:
    """Where compiled libraries are kept between runs: ``$NEUROFMU_CACHE``, else
    ``$XDG_CACHE_HOME/neurofmu``, else ``~/.cache/neurofmu`` (never the repository)."""
    base = os.environ.get("NEUROFMU_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "neurofmu"
    )
    return Path(base)


def find_compiler() -> str | None:
    """The C compiler: ``$CC`` (default ``cc``) on the PATH, else ``gcc``; None without one."""
    return shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")


def run_compiler(
    arguments: Sequence[str], what: str, *, cwd: Path | None = None, compiler: str | None = None
) -> None:
    """Run the C compiler (``compiler``, default :func:`find_compiler`) with ``arguments`` in
    ``cwd``, for at most 300 s.

    Raises
    ------
    CompilerError
        Without a compiler, or when compiling ``what`` fails or times out.
    """
    compiler = compiler or find_compiler()
    if compiler is None:
        raise CompilerError("no C compiler found (set $CC or install cc/gcc)")
    try:
        done = subprocess.run(
            [compiler, *arguments],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=_TIMEOUT_S,
            check=False,
        )
    except subprocess.TimeoutExpired as exc:
        raise CompilerError(f"compiling {what} took more than {_TIMEOUT_S} s") from exc
    if done.returncode != 0:
        raise CompilerError(f"compiling {what} failed:\n{done.stderr}")
