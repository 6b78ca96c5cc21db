"""The package speaks to its users, not about its past.

Package code (oddmem, spectral, mesh, compare), its shipped data (scenes, sweep files),
the top-level user files and the user docs (docs/ except the dated measurement logs of
docs/validation/) carry no issue numbers, no names of work sessions, rounds or branches,
and no absolute paths of the machine they were written on. The tests name the property
they guard, not an issue number. The validation logs keep their dates and commands, but
their paths are relative. Deterministic text search; no false alarms.
"""
from __future__ import annotations

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]

PACKAGE_AND_DOCS = ("oddmem", "spectral", "mesh", "compare", "docs", "README.md",
                    "CHANGELOG.md", "CITATION.cff", "pyproject.toml")
EXCLUDED = ("docs/validation",)

ISSUE_NUMBER = re.compile(r"\bissues? ?#?\d+|\bissue-\d+|(?<![\w&/])#\d+\b",
                          re.IGNORECASE)
WORK_HISTORY = re.compile(
    r"\bsessions? ?\d+|\bsession i\d+|\bround \d+ of\b|\bwork round\b|\bbefore issue\b"
    r"|\bissue's\b|\bthe lead's\b|\b(?:i\d{1,2}-[a-z]+\d*|integ\d+)\b",
    re.IGNORECASE)
MACHINE_PATH = re.compile(r"(?<![\w.~$}])/(?:work|root|tmp|home)/")


def text_files(root, names, excluded=()):
    """Every text file under the given top-level names (files or folders) of `root`,
    without __pycache__, numba caches, binary files and the `excluded` files and folders."""
    for name in names:
        top = root / name
        for path in sorted([top] if top.is_file() else top.rglob("*")):
            rel = path.relative_to(root).as_posix()
            if (not path.is_file() or "__pycache__" in path.parts
                    or any(rel == e or rel.startswith(e + "/") for e in excluded)):
                continue
            data = path.read_bytes()
            if b"\0" in data:
                continue
            try:
                yield rel, data.decode("utf-8")
            except UnicodeDecodeError:
                continue


def findings(root, names, patterns, excluded=()):
    """`path:line: text` for every line of those files that one of `patterns` matches."""
    hits = []
    for rel, text in text_files(root, names, excluded):
        for number, line in enumerate(text.splitlines(), 1):
            if any(p.search(line) for p in patterns):
                hits.append(f"{rel}:{number}: {line.strip()[:120]}")
    return hits


def history_in_package_and_docs(root=ROOT):
    return findings(root, PACKAGE_AND_DOCS, (ISSUE_NUMBER, WORK_HISTORY, MACHINE_PATH),
                    EXCLUDED)


def issue_numbers_in_tests(root=ROOT):
    # this file spells the patterns out
    return findings(root, ("tests",), (ISSUE_NUMBER,), ("tests/test_no_history.py",))


def machine_paths_in_validation_logs(root=ROOT):
    return findings(root, ("docs/validation",), (MACHINE_PATH,))


def test_the_patterns_catch_what_they_are_for():
    caught = ["see issue 14", "Issue #3", "pre-issue-14 draw", "fixes #12", "(session 7)",
              "session i15-oddstep", "branch i13-finish", "integ6's tree", "before issue",
              "the issue's target", "/work/runs/paper", "cd /tmp/base", "/root/x",
              "/home/user"]
    passed = ["mesh.md#folds", "colour #1f77b4", "a round trip", "one tissue 3",
              "~/.cache/oddmem", "$TMPDIR/base", "runs/paper", "docs/tmp/x", "# 3 passes",
              "i = 14", "tests/tmp_path"]
    patterns = (ISSUE_NUMBER, WORK_HISTORY, MACHINE_PATH)
    assert [s for s in caught if not any(p.search(s) for p in patterns)] == []
    assert [s for s in passed if any(p.search(s) for p in patterns)] == []


def test_package_data_and_user_docs_carry_no_work_history_or_machine_paths():
    hits = history_in_package_and_docs()
    assert hits == [], "\n".join(hits)


def test_tests_name_the_property_not_an_issue_number():
    hits = issue_numbers_in_tests()
    assert hits == [], "\n".join(hits)


def test_validation_logs_hold_no_absolute_machine_paths():
    hits = machine_paths_in_validation_logs()
    assert hits == [], "\n".join(hits)
