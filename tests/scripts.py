"""Load one of the repository's scripts (docs/, its validation analyses) as a module, so a
test can call the same functions that regenerate a committed result."""
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_script(path, name=None):
    """The script at `path` (absolute, or relative to the repository root) as a module."""
    path = ROOT / path
    spec = importlib.util.spec_from_file_location(name or path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
