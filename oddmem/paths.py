"""Checks on the paths a command will write, made before any work (exit 2, one line
naming the flag or key): the folder exists and is writable, a figure's suffix is a format
matplotlib can write, an output is none of the command's inputs."""
from __future__ import annotations

import os
import tempfile

from .errors import InputError

# listed by matplotlib but needing an external program (LaTeX) to write
FIGURE_FORMATS_NEEDING_TOOLS = {"pgf"}


def check_writable_folder(folder, key, create=False):
    """InputError(key) unless `folder` exists (or, with create, can be made) and a file
    can be created in it (a probe file, removed at once: catches read-only file systems,
    which permission bits do not show)."""
    folder = folder or "."
    try:
        if create:
            os.makedirs(folder, exist_ok=True)
        elif not os.path.isdir(folder):
            raise InputError(key, f"folder {folder} does not exist")
        fd, probe = tempfile.mkstemp(prefix=".oddmem-write-test-", dir=folder)
    except OSError as err:
        raise InputError(key, f"cannot write in {folder} ({err.strerror or err})") from None
    os.close(fd)
    os.unlink(probe)


def same_file(a, b):
    """Whether paths a and b name one file (through links, or hard links of one inode)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def figure_formats():
    """Suffixes (no dot) that matplotlib's savefig writes without external programs."""
    from matplotlib.backend_bases import FigureCanvasBase
    return sorted(set(FigureCanvasBase.get_supported_filetypes())
                  - FIGURE_FORMATS_NEEDING_TOOLS)


def check_figure_path(path, key, inputs=()):
    """A figure file `path` can be written: a known suffix, a writable folder, and none
    of the command's `inputs` (run files) by that name."""
    for source in inputs:
        if same_file(path, source):
            raise InputError(key, f"{path} would overwrite the input {source}")
    suffix = os.path.splitext(path)[1].lstrip(".").lower()
    formats = figure_formats()
    if suffix not in formats:
        got = f"suffix '.{suffix}' is not a format matplotlib can write" if suffix else \
            "no suffix (the suffix chooses the format)"
        raise InputError(key, f"{path}: {got}; use one of {', '.join(formats)}")
    check_writable_folder(os.path.dirname(path), key)
