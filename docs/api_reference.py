"""Writes docs/api-reference.md, the reference of oddmem's public Python API, from the
code itself: the signature and docstring of every name in `oddmem.__all__`, and of the
public methods and properties of its classes (a dataclass's fields with their types).

    python docs/api_reference.py            # rewrite docs/api-reference.md
    python docs/api_reference.py --check    # exit 1 if the page differs from the code

`tests/test_api_reference.py` fails when the committed page and the code differ, so a
changed signature or docstring means rerunning this script.
"""
from __future__ import annotations

import dataclasses
import inspect
import sys
from pathlib import Path

import oddmem

PAGE = Path(__file__).resolve().parent / "api-reference.md"
HEADER = """# oddmem Python API reference

Generated from the docstrings by `python docs/api_reference.py`; do not edit by hand.
The guide to these calls, with examples, is [api.md](api.md); the scripts in
[`examples/`](../examples/README.md) use them end to end.
"""
UNDOCUMENTED = "(no docstring)"
WIDTH = 88  # longer signatures get one parameter a line


class _Text:
    """Shown as its text in a signature (annotations, and defaults that are functions)."""

    def __init__(self, text):
        self.text = text

    def __repr__(self):
        return self.text


def _shown(value):
    """A default as the reader should see it: a function by its name, not its address."""
    return _Text(value.__name__) if inspect.isfunction(value) else value


def signature(obj, name, bound=False) -> str:
    """`name(a, b: int = 1, *, log=_stderr) -> RunFile`, one parameter a line when longer
    than WIDTH: the annotations as written in the source (strings under `from __future__
    import annotations`), functions as defaults by name; bound: a method's, without its
    first parameter (self or cls)."""
    sig = inspect.signature(obj)
    params = list(sig.parameters.values())[1 if bound else 0:]
    shown, starred = [], False
    for p in params:
        if p.kind is p.KEYWORD_ONLY and not starred:
            shown.append("*")
        starred = starred or p.kind in (p.VAR_POSITIONAL, p.KEYWORD_ONLY)
        shown.append(str(p.replace(
            annotation=p.annotation if p.annotation is p.empty else _Text(str(p.annotation)),
            default=p.default if p.default is p.empty else _shown(p.default))))
    ret = "" if sig.return_annotation is sig.empty else f" -> {sig.return_annotation}"
    one_line = f"{name}({', '.join(shown)}){ret}"
    if len(one_line) <= WIDTH:
        return one_line
    return f"{name}(\n" + "".join(f"    {p},\n" for p in shown) + f"){ret}"


def docstring(obj) -> str:
    return inspect.getdoc(obj) or UNDOCUMENTED


def entry(title, code, doc) -> str:
    """One name: its heading, its signature as code and its docstring as text."""
    code_block = f"```python\n{code}\n```\n\n" if code else ""
    return f"{title}\n\n{code_block}{doc}\n"


def members(cls):
    """(kind, name, object) of the public methods and properties defined in `cls`, in
    source order."""
    for name, raw in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(raw, property):
            yield "property", name, raw
        elif isinstance(raw, (classmethod, staticmethod)):
            yield type(raw).__name__, name, raw.__func__
        elif inspect.isfunction(raw):
            yield "method", name, raw


def class_entry(name, cls) -> str:
    bases = ", ".join(b.__name__ for b in cls.__bases__ if b is not object)
    parts = [entry(f"## `oddmem.{name}`", f"class {name}({bases})" if bases else
                   f"class {name}", docstring(cls))]
    if dataclasses.is_dataclass(cls):
        fields = "\n".join(f"* `{f.name}: {f.type}`" for f in dataclasses.fields(cls))
        parts.append(f"Fields:\n\n{fields}\n")
    for kind, member, obj in members(cls):
        if kind == "property":
            parts.append(entry(f"### `{name}.{member}` (property)", "", docstring(obj)))
        else:
            decorator = "" if kind == "method" else f"@{kind}\n"
            code = decorator + signature(obj, f"{name}.{member}", kind != "staticmethod")
            parts.append(entry(f"### `{name}.{member}`", code, docstring(obj)))
    return "\n".join(parts)


def reference_text() -> str:
    """The whole page, in the order of `oddmem.__all__`."""
    parts = [HEADER]
    for name in oddmem.__all__:
        obj = getattr(oddmem, name)
        if name == "__version__":
            parts.append(entry("## `oddmem.__version__`", "", "The package version "
                               "(`oddmem --version`; recorded in every run file)."))
        elif inspect.isclass(obj):
            parts.append(class_entry(name, obj))
        else:
            parts.append(entry(f"## `oddmem.{name}`", signature(obj, f"oddmem.{name}"),
                               docstring(obj)))
    return "\n".join(parts)


def main(argv):
    text = reference_text()
    if "--check" in argv:
        same = PAGE.exists() and PAGE.read_text() == text
        print(f"{PAGE.name}: {'up to date' if same else 'differs; rerun without --check'}")
        return 0 if same else 1
    PAGE.write_text(text)
    print(f"wrote {PAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
