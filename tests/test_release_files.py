"""One version everywhere a user or a citation reads it: pyproject.toml,
`oddmem.__version__`, CITATION.cff and the latest release in CHANGELOG.md; the licence
that pyproject.toml declares is the LICENSE file's. Deterministic; no false alarms."""
from __future__ import annotations

import pathlib
import re
import tomllib

import yaml

import oddmem

ROOT = pathlib.Path(__file__).resolve().parents[1]


def project():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def latest_changelog_release(text):
    """The first `## X.Y.Z` heading (after `## Unreleased`)."""
    return re.search(r"^## \[?(\d+\.\d+\.\d+)\]?", text, re.MULTILINE).group(1)


def test_one_version_in_pyproject_package_citation_and_changelog():
    version = project()["version"]
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert oddmem.__version__ == version
    assert str(citation["version"]) == version
    assert latest_changelog_release(changelog) == version
    assert re.search(r"^## Unreleased", changelog, re.MULTILINE)


def test_citation_names_the_package_and_the_paper():
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert citation["cff-version"] == "1.2.0" and citation["type"] == "software"
    paper = citation["preferred-citation"]
    assert paper["title"].startswith("A New Perspective on Thermally Fluctuating 2D")
    assert [a["family-names"] for a in paper["authors"]] == [
        "Bahri", "Sarkar", "Matoz-Fernandez", "Košmrlj"]


def test_declared_licence_is_the_license_file():
    assert project()["license"] == "BSD-3-Clause"
    assert (ROOT / "LICENSE").read_text().startswith("BSD 3-Clause License")
    assert project()["license-files"] == ["LICENSE"]
