"""The FMI platform folder of this machine and the deterministic FMU zip writer."""

from __future__ import annotations

import os
import sys
import zipfile
from pathlib import Path

__all__ = ["platform_folder", "write_fmu_zip"]

_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def platform_folder() -> tuple[str, str]:
    """The FMI platform folder and shared-library suffix of this machine.

    Raises
    ------
    RuntimeError
        On a platform other than Linux or macOS (no C build recipe).
    """
    if sys.platform.startswith("linux"):
        return "linux64", ".so"
    if sys.platform == "darwin":
        return "darwin64", ".dylib"
    raise RuntimeError(f"no C build recipe for platform {sys.platform!r} (Linux and macOS only)")


def write_fmu_zip(target: Path, files: dict[str, bytes]) -> None:
    """Zip ``files`` (archive name → content) into ``target``: sorted names, fixed timestamps,
    binaries executable, written to a temporary file first so a failed write leaves no torn FMU.
    """
    target = Path(target)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    with zipfile.ZipFile(tmp, "w") as archive:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
            info.create_system = 3
            archive.writestr(info, files[name])
    os.replace(tmp, target)
