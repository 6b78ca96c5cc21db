"""Atomic replacement of files (docs/production.md): a new version is written under
`FILE.tmp-PID`, fsynced and renamed over FILE, the old one kept as `FILE.prev` (a hard
link); a full disk or a file-size limit is a clean StorageError (exit 4) with FILE and
FILE.prev unchanged. Also the names of a run file's companions and the check of an output
path before anything is written."""
from __future__ import annotations

import contextlib
import glob
import os
import shutil

import numpy as np

from ..errors import InputError, StorageError

PATCH_PAGE = 1 << 16  # a commit rewrites the 64 KiB pages of the file that changed


def _fsync_path(path, directory=False):
    flags = os.O_RDONLY | (os.O_DIRECTORY if directory else 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def run_file_path(path):
    """The file a run file's name stands for: `path` itself, or where a symbolic link (of
    the name or of a folder on its way) leads, a dangling link's target included. The
    lock, the temporary file of a commit, `.prev` and the rename that publishes it all
    act on this path, so a link stays a link and its target is the file written, and
    a file and the symbolic links to it share one lock."""
    path = os.fspath(path)
    real = os.path.realpath(path)
    return path if real == os.path.abspath(path) else real


def temp_name(path):
    return f"{path}.tmp-{os.getpid()}"


def prev_name(path):
    """The previous commit of a run file (kept until the run is done)."""
    return f"{path}.prev"


def publish(tmp, path, keep_previous=True):
    """Make the finished file `tmp` the new `path` atomically (after an fsync); with
    keep_previous, the old `path` stays reachable as `path.prev` (hard link, no copy)."""
    _fsync_path(tmp)
    if keep_previous and os.path.exists(path):
        link = f"{prev_name(path)}.tmp-{os.getpid()}"
        with contextlib.suppress(FileNotFoundError):
            os.remove(link)
        try:
            os.link(path, link)
            os.replace(link, prev_name(path))
        except OSError:  # a file system without hard links: no previous generation
            with contextlib.suppress(OSError):
                os.remove(link)
    os.replace(tmp, path)
    _fsync_path(os.path.dirname(os.path.abspath(path)), directory=True)


def _storage_error(path, err):
    reason = err.strerror or str(err)
    return StorageError(f"{path}: cannot write the run file ({reason}); it keeps its last "
                        "commit")


def _write_all(fd, data, offset):
    view = memoryview(data)
    while view:
        done = os.pwrite(fd, view, offset)
        view, offset = view[done:], offset + done


def changed_ranges(old, new, page=PATCH_PAGE):
    """[start, stop) byte ranges, whole pages merged, in which `new` differs from `old`,
    plus everything of `new` beyond the last whole page of both."""
    whole = min(len(old), len(new)) // page * page
    a = np.frombuffer(old, np.uint64, whole // 8).reshape(-1, page // 8)
    b = np.frombuffer(new, np.uint64, whole // 8).reshape(-1, page // 8)
    ranges = []
    for p in np.flatnonzero((a != b).any(axis=1)).tolist() + (
            [whole // page] if len(new) > whole else []):
        start, stop = p * page, min((p + 1) * page, len(new)) if p * page < whole else len(new)
        if ranges and ranges[-1][1] == start:
            ranges[-1][1] = stop
        else:
            ranges.append([start, stop])
    return ranges


def write_bytes_atomic(path, data, keep_previous=True, base=None):
    """Publish the file image `data` as `path` via `path.tmp-PID` (fsynced, atomic rename).
    With `base` (the bytes `path` holds now) the temporary file is a copy of `path`
    (in-kernel) patched with os.pwrite where `data` differs, else `data` written whole.
    Only plain os calls write, so a full disk or a file-size limit fails cleanly: any
    OSError removes the temporary file and raises StorageError; `path` (and `path.prev`)
    are unchanged."""
    tmp = temp_name(path)
    try:
        if base is not None:
            shutil.copyfile(path, tmp)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | (0 if base is not None else os.O_TRUNC),
                     0o644)
        try:
            if base is None:
                _write_all(fd, data, 0)
            else:
                for start, stop in changed_ranges(base, data):
                    _write_all(fd, memoryview(data)[start:stop], start)
                os.ftruncate(fd, len(data))
            os.fsync(fd)
        finally:
            os.close(fd)
        publish(tmp, path, keep_previous=keep_previous)
    except OSError as err:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise _storage_error(path, err) from None


def write_text_atomic(path, text):
    """Write a small text file (sweep index) so readers see the old or the new one."""
    tmp = temp_name(path)
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
    publish(tmp, path, keep_previous=False)


def remove_stale_temporaries(path):
    """Temporary files of commits that a killed process never finished."""
    for stale in glob.glob(glob.escape(str(path)) + ".tmp-*") + glob.glob(
            glob.escape(prev_name(path)) + ".tmp-*"):
        with contextlib.suppress(OSError):
            os.remove(stale)


def check_output_path(path, key="--out", exists_ok=False):
    """Refuse (InputError, exit 2) an output file that cannot be written, before anything
    is created: a directory, a missing folder, a folder that refuses a new file (no
    permission, read-only file system). exists_ok=False also refuses an existing file."""
    path = os.fspath(path)
    if os.path.isdir(path):
        raise InputError(key, f"{path} is a directory; give a file name, e.g. "
                         f"{os.path.join(path, 'run.h5')}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise InputError(key, f"{path}: folder {folder} does not exist")
    if not exists_ok and os.path.lexists(path):
        raise InputError(key, f"{path} exists")
    probe = f"{path}.probe-{os.getpid()}"
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
        os.remove(probe)
    except OSError as err:
        raise InputError(key, f"{path}: cannot create files in {folder} "
                         f"({err.strerror})") from None
