"""One writer per run file: an exclusive flock on `FILE.lock`."""
from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import socket

from ..errors import RunLocked
from .atomic import run_file_path


@contextlib.contextmanager
def run_lock(path, wait=False):
    """Exclusive lock on `path.lock` (flock: released by the OS when the holder dies),
    `path` resolved by run_file_path (a link to a file takes the file's lock).
    wait=False raises RunLocked when another process holds it."""
    lock_path = f"{run_file_path(path)}.lock"
    while True:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except OSError as err:
            os.close(fd)
            if err.errno in (errno.EAGAIN, errno.EACCES):
                raise RunLocked(f"{path} is being written by another process "
                                f"(lock {lock_path})") from None
            raise
        # the holder before us may have removed the lock file: lock the current one
        try:
            same = os.fstat(fd).st_ino == os.stat(lock_path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        with contextlib.suppress(OSError):  # who holds it: information only (disk full)
            os.write(fd, f"{socket.gethostname()} {os.getpid()}\n".encode())
        yield
    finally:
        with contextlib.suppress(OSError):
            os.remove(lock_path)
        os.close(fd)
