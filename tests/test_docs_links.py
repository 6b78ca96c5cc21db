"""The user docs hang together: every relative link and image in README.md and docs/
resolves to a file, every validation log says how to reproduce it, and the figures the
docs show exist. Deterministic; no false alarms."""
from __future__ import annotations

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
LINK = re.compile(r"!?\[[^\]]*\]\(([^)#\s]+)(?:#[^)]*)?\)")


def _markdown_files():
    return [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]


def test_every_relative_link_resolves():
    broken = []
    for md in _markdown_files():
        for target in LINK.findall(md.read_text()):
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            path = (md.parent / target).resolve()
            if not path.exists():
                broken.append(f"{md.relative_to(ROOT)} -> {target}")
    assert not broken, broken


def test_user_docs_exist_and_logs_live_under_validation():
    for name in ("index", "quickstart", "concepts", "cli", "choosing", "run-size"):
        assert (DOCS / f"{name}.md").is_file(), name
    logs = sorted((DOCS / "validation").glob("*.md"))
    assert len(logs) >= 5
    for log in logs:
        if log.name == "index.md":
            continue
        text = log.read_text()
        assert "Machine" in text or "machine" in text, log.name
        assert re.search(r"(python|pytest|oddmem) ", text), log.name


def test_every_figure_has_its_script():
    script = (DOCS / "figures" / "regenerate.py").read_text()
    for png in sorted((DOCS / "figures").glob("*.png")):
        assert f'"{png.stem}"' in script, png.name
