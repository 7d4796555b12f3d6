"""Describe a Python interpreter for ``NeuroController.fmu``'s status shim (standard library only).

A host that is not a Python process (a C simulator, fmusim, a compliance checker) has no
interpreter for pythonfmu's library. The FMU's status shim then starts one itself, from the
facts this module records (docs/fmu.md, "Using the FMU from a non-Python host"):

- ``libpython``: the shared library to ``dlopen`` (None when the interpreter has none);
- ``base_prefix`` / ``base_exec_prefix``: the ``PYTHONHOME`` of that library's standard library;
- ``stdlib``: where that standard library is (checked before the interpreter starts);
- ``version``: ``major.minor`` (extension modules such as numpy's are built for one of them);
- ``site_packages``: the folders that hold the FMU's runtime dependencies ``modules``;
- ``missing``: those of ``modules`` this interpreter cannot import.

``build.py`` writes the build interpreter's record into the FMU's ``resources/`` as JSON (data,
never code). The FMU also bundles this file: with ``NEUROFMU_PYTHON=/path/to/python3`` the shim
runs that interpreter on it once and reads the record it prints. ``neurofmu fmu-python`` prints
the same record (:func:`record_of`, as the shim does). Run as a script, it prints the record
and exits with status 1 and a one-line reason on standard error when the interpreter cannot
serve the FMU.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import sysconfig
from pathlib import Path

__all__ = ["RECORD_FILE", "RUNTIME_MODULES", "describe", "problem", "record_of"]

#: The record's file name in the FMU's ``resources/``.
RECORD_FILE = "neurofmu_python.json"
#: Third-party modules the bundled controller imports (the FMU bundles pythonfmu itself).
RUNTIME_MODULES = ("numpy", "scipy", "daqp")


def _libpython() -> str | None:
    """The interpreter's shared libpython, or None when it is linked statically only."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    folder = Path(sysconfig.get_config_var("LIBDIR") or "")
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if name and ".so" in name and (folder / name).is_file():
            return str(folder / name)
    return None


def _module_folder(name: str) -> str | None:
    """The ``sys.path`` folder from which ``name`` is imported, or None if it is not found."""
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin in (None, "built-in", "frozen"):
        return None
    origin = Path(spec.origin)
    return str(origin.parent.parent if spec.submodule_search_locations else origin.parent)


def describe(modules: tuple[str, ...] = RUNTIME_MODULES) -> dict:
    """The record of the running interpreter (a JSON-ready dictionary, see the module doc)."""
    folders = {name: _module_folder(name) for name in modules}
    return {
        "implementation": sys.implementation.name,
        "version": f"{sys.version_info.major}.{sys.version_info.minor}",
        "executable": sys.executable,
        "libpython": _libpython(),
        "base_prefix": sys.base_prefix,
        "base_exec_prefix": sys.base_exec_prefix,
        "stdlib": sysconfig.get_paths()["stdlib"],
        "site_packages": list(dict.fromkeys(f for f in folders.values() if f is not None)),
        "modules": list(modules),
        "missing": [name for name, folder in folders.items() if folder is None],
    }


def problem(record: dict) -> str | None:
    """Why the interpreter of ``record`` cannot serve the FMU in a C host (None if it can)."""
    if record["missing"]:
        return f"{', '.join(record['missing'])} not importable by {record['executable']}"
    if record["libpython"] is None:
        return f"{record['executable']} has no shared libpython (needs --enable-shared)"
    return None


def record_of(python: str, timeout: float = 60.0) -> dict:
    """The record of the interpreter ``python``, which runs this file once (as the shim does).

    Raises
    ------
    OSError
        If ``python`` cannot be run.
    RuntimeError
        If it prints no record (not a Python 3, or a broken one).
    """
    done = subprocess.run(
        [python, __file__], capture_output=True, text=True, timeout=timeout, check=False
    )
    try:
        return json.loads(done.stdout)
    except json.JSONDecodeError:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(
            f"{python} printed no Python record (exit status {done.returncode}: {last})"
        ) from None


def main() -> int:
    """Print the running interpreter's record; exit status 1 if it cannot serve the FMU."""
    record = describe()
    print(json.dumps(record, indent=2))
    reason = problem(record)
    if reason is not None:
        print(reason, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
