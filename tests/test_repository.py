"""The repository stands on its own: self-contained docs, a licence, no system installs."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
#: references a reader of the repository cannot follow: the team's notes and one machine's paths
OUTSIDE = re.compile(r"FINDINGS|PAPER\.md|CONTRACT\.md|shared/|/work/|/root/|/home/\w|/Users/\w")


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_docs_name_no_team_notes_and_no_machine_paths(doc: Path):
    hits = [
        f"{doc.name}:{k}: {line.strip()}"
        for k, line in enumerate(doc.read_text().splitlines(), start=1)
        if OUTSIDE.search(line)
    ]
    assert not hits, "\n".join(hits)


def test_sources_name_no_team_notes():
    """Docstrings and comments of the packages follow the same rule as the docs."""
    hits = []
    for folder in ("cosim", "fmu_controller", "plant_models", "benchmarks"):
        for path in (ROOT / folder).rglob("*.py"):
            for k, line in enumerate(path.read_text().splitlines(), start=1):
                if OUTSIDE.search(line):
                    hits.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not hits, "\n".join(hits)


def test_license_file_matches_the_spdx_licence_of_the_project():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert isinstance(project["license"], str), "project.license must be an SPDX string"
    assert project["license"] == "MIT"
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License")
    assert "Permission is hereby granted, free of charge" in text


def test_make_test_installs_no_system_package():
    makefile = (ROOT / "Makefile").read_text()
    assert "apt-get" not in makefile
    assert "sudo" not in makefile
    dev = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(d.startswith("tbb") for d in dev["dev"]), "ecospy's libtbb comes from the tbb wheel"


def test_every_test_has_a_timeout():
    """A stalled test becomes a failure naming it (pytest-timeout, with a global default)."""
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    dev = pyproject["project"]["optional-dependencies"]["dev"]
    assert any(d.startswith("pytest-timeout") for d in dev)
    assert 0 < int(pyproject["tool"]["pytest"]["ini_options"]["timeout"]) <= 900


def test_the_readme_builds_other_sizes_elsewhere():
    """A README line that builds a non-default size must not replace dist/ (--dist)."""
    lines = [x for x in (ROOT / "README.md").read_text().splitlines() if "build_fmu.py --n" in x]
    assert lines
    assert all("--dist" in line for line in lines), lines


def test_readme_and_fmu_docs_show_the_robot_preset_and_its_wiring():
    for doc in ("README.md", "docs/fmu.md"):
        text = (ROOT / doc).read_text()
        assert "--preset velocity" in text, doc
        for symbol in ("θ̇*", "θ̈*", "θ*", "θ̈", "θ̇"):
            assert symbol in text, (doc, symbol)
    readme = (ROOT / "README.md").read_text()
    assert "components.plant.fmu=" in readme  # running it against your own plant FMU


def test_what_the_readme_commands_write_is_ignored_by_git():
    """`build_fmu.py --dist dist-velocity`, `--dist dist-n3` and `validate --junit report.xml`
    (the README's commands) leave nothing untracked."""
    import subprocess

    ignored = subprocess.run(
        ["git", "check-ignore", "--no-index", "dist-velocity/x.fmu", "dist-n3/x.fmu", "report.xml"],
        cwd=ROOT, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert ignored.stdout.split() == ["dist-velocity/x.fmu", "dist-n3/x.fmu", "report.xml"]
