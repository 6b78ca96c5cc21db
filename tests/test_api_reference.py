"""docs/api-reference.md is what docs/api_reference.py generates from the code, so the
published signatures and docstrings cannot drift from oddmem's; and the generator
covers every public name, with no object addresses in its text. Deterministic."""
from __future__ import annotations

import importlib.util
import inspect
import re
from pathlib import Path

import oddmem

ROOT = Path(__file__).resolve().parents[1]


def generator():
    spec = importlib.util.spec_from_file_location("api_reference",
                                                  ROOT / "docs" / "api_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_committed_reference_equals_the_generated_one():
    gen = generator()
    assert gen.PAGE.read_text() == gen.reference_text(), (
        "docs/api-reference.md is stale: run python docs/api_reference.py")


def test_reference_has_every_public_name_with_its_signature_and_docstring():
    text = generator().reference_text()
    for name in oddmem.__all__:
        assert f"## `oddmem.{name}`" in text, name
        obj = getattr(oddmem, name)
        if inspect.isfunction(obj):
            assert inspect.getdoc(obj).splitlines()[0] in text, name
            for param in inspect.signature(obj).parameters:
                assert re.search(rf"\b{param}\b[:=,)]", text), (name, param)
    for member in ("to_xarray", "status", "steps_done"):
        assert f"### `RunFile.{member}`" in text, member
    assert " at 0x" not in text and "<function" not in text
