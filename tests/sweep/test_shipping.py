"""Files reach workers as bytes (worker plugin), keyed by content digest."""

from __future__ import annotations

import hashlib
import pickle
from pathlib import Path
from types import SimpleNamespace

import pytest

from cosim.sweep.shipping import (
    FileShippingPlugin,
    bundle_id,
    file_entry,
    install_files,
    process_cache,
    shipped_path,
)


def test_the_plugin_writes_each_file_once_side_by_side_and_registers_it(tmp_path: Path) -> None:
    source = tmp_path / "src"
    source.mkdir()
    (source / "A.fmu").write_bytes(b"first fmu")
    (source / "B.fmu").write_bytes(b"second fmu")
    files = dict(file_entry(source / name) for name in ("A.fmu", "B.fmu"))
    expected = {hashlib.sha256(content).hexdigest() for content in (b"first fmu", b"second fmu")}
    assert set(files) == expected
    plugin = pickle.loads(pickle.dumps(FileShippingPlugin(files)))  # as the scheduler sends it
    worker = SimpleNamespace(local_directory=str(tmp_path / "worker"))
    plugin.setup(worker)
    paths = [shipped_path(digest) for digest in files]
    assert {p.name for p in paths} == {"A.fmu", "B.fmu"}
    assert len({p.parent for p in paths}) == 1  # one folder: usable as a dist/ folder
    assert paths[0].parent.name == bundle_id(files)
    assert {p.read_bytes() for p in paths} == {b"first fmu", b"second fmu"}
    assert plugin.name == FileShippingPlugin(files).name  # registering twice replaces


def test_a_file_whose_bytes_do_not_match_its_digest_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="does not match"):
        install_files({"0" * 64: ("X.fmu", b"content")}, tmp_path)


def test_unshipped_files_fall_back_to_the_original_only_if_the_content_matches(
    tmp_path: Path,
) -> None:
    path = tmp_path / "C.fmu"
    path.write_bytes(b"third")
    digest, _ = file_entry(path)
    assert shipped_path(digest, path) == path
    with pytest.raises(FileNotFoundError):
        shipped_path(hashlib.sha256(b"other").hexdigest(), path)


def test_process_cache_builds_once() -> None:
    calls = []
    first = process_cache(("test", 1), lambda: calls.append(1) or object())
    assert process_cache(("test", 1), lambda: calls.append(1) or object()) is first
    assert calls == [1]
