"""Build ``NeuroController.fmu``: the pythonfmu facade over the controller core (issue 5).

The FMU bundles

- the slave module ``neurofmu_controller_slave_<hash>.py`` (from
  :mod:`fmu_controller.fmu.neurofmu_controller_slave`),
- a copy of the numerical core (every ``fmu_controller/*.py`` except this file) as the package
  ``neurofmu_core_<hash>``, with its ``fmu_controller`` imports rewritten,
- ``neurofmu_controller_build.json`` with the structural sizes ``n`` and ``n_constraints``.

``<hash>`` is a digest of the bundled sources. pythonfmu FMUs loaded into one process share one
interpreter and its module cache (``/work/shared/FINDINGS.md``), so bundled modules must not be
called ``fmu_controller`` (that would silently serve the host's or another FMU's copy): two FMUs
built from the same sources share identical modules harmlessly, two built from different sources
cannot collide. The dimension ``n`` is read from the JSON file at instantiation, so the same
module serves FMUs of any ``n`` in one process.

The build is reproducible: the GUID is derived from the content, the generation date is omitted
and the zip entries carry a fixed timestamp, so re-running gives a byte-identical FMU.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import re
import shutil
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path

__all__ = ["BUILD_INFO_FILE", "FMU_NAME", "build_controller_fmu", "source_digest"]

FMU_NAME = "NeuroController"
BUILD_INFO_FILE = "neurofmu_controller_build.json"

_PACKAGE_DIR = Path(__file__).resolve().parent
_SLAVE_SOURCE = _PACKAGE_DIR / "fmu" / "neurofmu_controller_slave.py"
_CORE_EXCLUDE = {"build.py"}
_CORE_PLACEHOLDER = '_CORE_PACKAGE = "fmu_controller"'
_IMPORT_RE = re.compile(r"^(\s*)(from|import)\s+fmu_controller(?=[\s.])", re.MULTILINE)
_GUID_NAMESPACE = uuid.UUID("6b1f7d0e-3c55-4d8a-9a55-1f0e5d2c7a10")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def _core_sources() -> list[Path]:
    """The core modules bundled into the FMU (sorted for a stable digest)."""
    return sorted(p for p in _PACKAGE_DIR.glob("*.py") if p.name not in _CORE_EXCLUDE)


def source_digest() -> str:
    """Digest of the slave and core sources; names the bundled modules.

    Returns
    -------
    str
        12 hexadecimal digits of the SHA-256 of every bundled source file.
    """
    digest = hashlib.sha256()
    for path in [_SLAVE_SOURCE, *_core_sources()]:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def _rewrite_imports(text: str, package: str) -> str:
    """Point ``from fmu_controller...``/``import fmu_controller...`` at ``package``."""
    return _IMPORT_RE.sub(lambda m: f"{m.group(1)}{m.group(2)} {package}", text)


def _stage(staging: Path, n: int, n_constraints: int | None) -> tuple[Path, list[Path], dict]:
    """Write the slave, the renamed core package and the build info into ``staging``."""
    digest = source_digest()
    core_package = f"neurofmu_core_{digest}"
    core_dir = staging / core_package
    core_dir.mkdir()
    for path in _core_sources():
        (core_dir / path.name).write_text(_rewrite_imports(path.read_text(), core_package))
    slave_text = _SLAVE_SOURCE.read_text()
    if _CORE_PLACEHOLDER not in slave_text:
        raise RuntimeError(f"{_SLAVE_SOURCE.name} lacks the line {_CORE_PLACEHOLDER!r}")
    slave_text = slave_text.replace(_CORE_PLACEHOLDER, f'_CORE_PACKAGE = "{core_package}"', 1)
    script = staging / f"neurofmu_controller_slave_{digest}.py"
    script.write_text(slave_text)
    info = {
        "n": n,
        "n_constraints": n_constraints,
        "core_package": core_package,
        "source_digest": digest,
    }
    info_file = staging / BUILD_INFO_FILE
    info_file.write_text(json.dumps(info, indent=2, sort_keys=True) + "\n")
    return script, [core_dir, info_file], info


def _forget_modules(prefixes: tuple[str, ...], path_entry: str) -> None:
    """Drop the build's imports of the staged modules so FMUs load their own bundled copy."""
    for name in [m for m in sys.modules if m.startswith(prefixes)]:
        del sys.modules[name]
    while path_entry in sys.path:
        sys.path.remove(path_entry)
    importlib.invalidate_caches()


def _make_reproducible(fmu: Path, guid: str) -> None:
    """Rewrite ``fmu`` with a content-derived GUID, no generation date and fixed zip times."""
    with zipfile.ZipFile(fmu) as archive:
        entries = {info.filename: archive.read(info) for info in archive.infolist()}
    xml = entries["modelDescription.xml"].decode("utf-8")
    xml = re.sub(r'guid="[^"]*"', f'guid="{guid}"', xml, count=1)
    xml = re.sub(r'\s+generationDateAndTime="[^"]*"', "", xml, count=1)
    entries["modelDescription.xml"] = xml.encode("utf-8")
    tmp = fmu.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, entries[name])
    tmp.replace(fmu)


def build_controller_fmu(dist: Path, n: int = 2, n_constraints: int | None = None) -> Path:
    """Build ``NeuroController.fmu`` for an ``n``-dimensional neural state into ``dist``.

    Parameters
    ----------
    dist : Path
        Output folder, created if missing.
    n : int
        Dimension of x, x̂, u (structural: the variables ``x[1..n]``, ``w1[i,j]``, ... exist for
        this ``n`` only).
    n_constraints : int, optional
        Number ``m`` of rows of the QP constraint ``A0 (U1 + U) ≤ B0`` of (77) (structural:
        parameters ``a0[k,j]``, ``b0[k]``). Default: the row count of the paper configuration.

    Returns
    -------
    Path
        ``dist / "NeuroController.fmu"``.

    Raises
    ------
    ValueError
        If ``n < 1`` or ``n_constraints < 0``.
    """
    from pythonfmu import FmuBuilder

    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n: must be a positive integer, got {n!r}")
    if n_constraints is not None and (
        isinstance(n_constraints, bool) or not isinstance(n_constraints, int) or n_constraints < 0
    ):
        raise ValueError(f"n_constraints: must be a non-negative integer, got {n_constraints!r}")
    dist = Path(dist)
    dist.mkdir(parents=True, exist_ok=True)
    target = dist / f"{FMU_NAME}.fmu"
    with tempfile.TemporaryDirectory(prefix="neurofmu_controller_build_") as tmp:
        staging = Path(tmp)
        script, project_files, info = _stage(staging, n, n_constraints)
        try:
            built = FmuBuilder.build_FMU(
                script,
                dest=target,
                project_files=project_files,
                canGetAndSetFMUstate=True,
                canSerializeFMUstate=True,
            )
        finally:
            _forget_modules((script.stem, info["core_package"]), str(staging))
    guid = uuid.uuid5(_GUID_NAMESPACE, json.dumps(info, sort_keys=True))
    _make_reproducible(Path(built), f"{{{guid}}}")
    if Path(built).resolve() != target.resolve():  # pythonfmu names the file after the class
        shutil.move(str(built), target)
    return target
