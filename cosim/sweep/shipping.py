"""Getting FMUs to workers without a shared file system, and per-process caches.

The client reads each FMU once and registers a :class:`FileShippingPlugin` holding the bytes.
Dask runs the plugin's ``setup`` on every worker, including workers that join or are restarted
later, which writes the files once into one folder of the worker's local directory (named by
the bundle's digest, so the files keep their names side by side, like a ``dist/`` folder) and
records each file's path in a per-process registry keyed by the SHA-256 digest of its content.
Runners then look files up by digest with :func:`shipped_path`, so tasks carry only digests,
never the bytes.

:func:`process_cache` keeps objects (extracted FMUs, instantiated slaves) alive between runs in
one worker process, which is what lets runners reuse FMU instances with ``reset``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

__all__ = [
    "FileShippingPlugin",
    "bundle_id",
    "clear_process_cache",
    "file_entry",
    "install_files",
    "process_cache",
    "shipped_path",
]

T = TypeVar("T")

_REGISTRY: dict[str, Path] = {}
_CACHE: dict[Any, Any] = {}


def file_entry(path: str | Path) -> tuple[str, tuple[str, bytes]]:
    """``(digest, (file name, bytes))`` of a file, for a runner's ``shipped_files``."""
    path = Path(path)
    data = path.read_bytes()
    return hashlib.sha256(data).hexdigest(), (path.name, data)


def bundle_id(files: Mapping[str, tuple[str, bytes]]) -> str:
    """Identifier of a set of files: digest over their names and content digests."""
    text = "".join(f"{digest}:{name}\n" for digest, (name, _) in sorted(files.items()))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def install_files(files: Mapping[str, tuple[str, bytes]], root: str | Path) -> dict[str, Path]:
    """Write ``files`` into ``root/<bundle id>/<name>`` (once) and register them here.

    Parameters
    ----------
    files : Mapping[str, tuple[str, bytes]]
        Digest -> (file name, content).
    root : str or Path
        Directory local to this process's machine.

    Returns
    -------
    dict
        Digest -> path of the written file.
    """
    written: dict[str, Path] = {}
    folder = Path(root) / bundle_id(files)
    for digest, (name, data) in files.items():
        if hashlib.sha256(data).hexdigest() != digest:
            raise ValueError(f"shipped file {name}: content does not match its digest")
        target = folder / Path(name).name
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
            tmp.write_bytes(data)
            os.replace(tmp, target)
        _REGISTRY[digest] = target
        written[digest] = target
    return written


def shipped_path(digest: str, fallback: str | Path | None = None) -> Path:
    """Local path of the shipped file with ``digest``.

    Parameters
    ----------
    digest : str
        SHA-256 hex digest of the file's content.
    fallback : str or Path, optional
        Path of the original file, used when nothing was shipped to this process (serial runs,
        or a shared file system) and its content has the same digest.

    Raises
    ------
    FileNotFoundError
        If the file was neither shipped here nor found at ``fallback``.
    """
    if digest in _REGISTRY and _REGISTRY[digest].exists():
        return _REGISTRY[digest]
    if fallback is not None and Path(fallback).exists():
        data = Path(fallback).read_bytes()
        if hashlib.sha256(data).hexdigest() == digest:
            _REGISTRY[digest] = Path(fallback)
            return Path(fallback)
    raise FileNotFoundError(f"file {digest[:12]}… was not shipped to this worker ({fallback})")


def process_cache(key: Any, factory: Callable[[], T]) -> T:
    """The object cached under ``key`` in this process, created by ``factory()`` on first use."""
    if key not in _CACHE:
        _CACHE[key] = factory()
    return _CACHE[key]


def clear_process_cache() -> None:
    """Drop every cached object (calling ``close()`` on those that have one)."""
    for value in list(_CACHE.values()):
        close = getattr(value, "close", None)
        if callable(close):
            with contextlib.suppress(Exception):  # best effort: discarded anyway
                close()
    _CACHE.clear()


try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # pragma: no cover - distributed is a runtime dependency
    WorkerPlugin = object  # type: ignore[assignment,misc]


class FileShippingPlugin(WorkerPlugin):  # type: ignore[misc,valid-type]
    """Worker plugin that installs files (FMUs) on each worker once.

    Parameters
    ----------
    files : Mapping[str, tuple[str, bytes]]
        Digest -> (file name, content), e.g. from :func:`file_entry`.
    """

    def __init__(self, files: Mapping[str, tuple[str, bytes]]) -> None:
        self.files = dict(files)
        self.name = f"neurofmu-files-{bundle_id(self.files)}"

    def setup(self, worker: Any) -> None:
        """Write the files into the worker's local directory and register them."""
        local = getattr(worker, "local_directory", None) or tempfile.gettempdir()
        install_files(self.files, Path(local) / "neurofmu-files")
