"""The scene-key reference cannot drift from the schema: every key the scene parser knows
is documented (units, method, meaning) and nothing else is, the allowed values are read
from the parser's own checks, and docs/scene-keys.md is the generated text.
Deterministic; no false alarms."""
from __future__ import annotations

import pathlib

import pytest

from oddmem import scene as sc
from oddmem import scene_keys as sk

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "scene-keys.md"


def test_every_schema_key_is_documented_and_only_those():
    missing, stale = sk.undocumented_keys()
    assert missing == [] and stale == []
    assert set(sk.SECTION_DOCS) == set(sc.SCHEMA)


def test_a_new_schema_key_without_documentation_is_found(monkeypatch):
    schema = {s: dict(keys) for s, keys in sc.SCHEMA.items()}
    schema["run"]["new_key"] = (sc.INT, 0, None)
    del schema["mesh"]["C2"]
    monkeypatch.setattr(sk, "SCHEMA", schema)
    assert sk.undocumented_keys() == ([("run", "new_key")], [("mesh", "C2")])


def test_allowed_values_are_those_the_parser_checks():
    run, spectral, domain = sc.SCHEMA["run"], sc.SCHEMA["spectral"], sc.SCHEMA["domain"]
    assert sk.allowed_values(run["method"][2]) == '`"spectral"`, `"mesh"`'
    assert sk.allowed_values(spectral["order"][2]) == "`1`, `2`"
    assert sk.allowed_values(run["sample_every"][2]) == ">= 1"
    assert sk.allowed_values(run["dt"][2]) == "> 0"
    assert sk.allowed_values(domain["n"][2]) == "two even integers >= 4"
    with pytest.raises(ValueError, match="no description"):
        sk.allowed_values(lambda v: None)


def test_the_reference_lists_every_key_with_its_default():
    text = sk.reference_markdown()
    for section, keys in sc.SCHEMA.items():
        assert f"## [{section}]" in text
        for key, (_, default, _) in keys.items():
            row = next(line for line in text.splitlines() if line.startswith(f"| `{key}` |")
                       and sk.KEY_DOCS[section][key][2] in line)
            assert sk.default_text(default) in row
    assert "| `dt` | float | required | > 0 | time | both |" in text


def test_committed_reference_is_the_generated_one():
    assert DOC.read_text() == sk.reference_markdown(), (
        "docs/scene-keys.md is stale: regenerate it with "
        "`python -m oddmem.scene_keys > docs/scene-keys.md`")
