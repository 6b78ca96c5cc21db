"""docs/api-reference.md is what docs/api_reference.py generates from the code, so the
published signatures and docstrings cannot drift from oddmem's; and the generator
covers every public name, with no object addresses in its text. Deterministic."""
from __future__ import annotations

import inspect
import re

import oddmem

from .scripts import load_script


def generator():
    return load_script("docs/api_reference.py")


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
