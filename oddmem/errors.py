"""Exit codes and the exceptions that carry them: the one home for both (DESIGN.md 4.3).

Every error a user can cause or meet derives from `OddmemError` and carries its exit
code. The command line prints `oddmem: <message>` (one line) and exits with
`exit_code_for(err)`; the Python API raises the same exceptions.

    0   success
    1   `compare`: the runs disagree; `sweep`: some points failed
    2   invalid input: a scene, a flag, a file that is not what it must be (nothing written)
    3   numerical failure: a detected blow-up (the run file keeps its last good commit)
    4   the output could not be written (disk full, file-size limit, I/O error); the
        run file keeps its last good commit and no temporary file is left behind
    130/143  interrupted by SIGINT/SIGTERM (checkpoint written; continue with --resume)
"""
from __future__ import annotations

import signal

EXIT_OK = 0
EXIT_DISAGREE = 1
EXIT_FAILED_POINTS = 1
EXIT_INPUT = 2
EXIT_NUMERIC = 3
EXIT_STORAGE = 4


class OddmemError(Exception):
    """Base of all errors with a user-facing one-line message and an exit code."""

    exit_code = 1


class InputError(OddmemError, ValueError):
    """Invalid input (exit 2). `key` names what is wrong: a scene key, a flag (`--out`)
    or a file; the message reads `<key>: <what is wrong>`."""

    exit_code = EXIT_INPUT
    prefix = ""

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(f"{self.prefix}{key}: {message}")


class SceneError(InputError):
    """Invalid scene (exit 2); `str(err)` is the one-line message shown to the user."""

    prefix = "scene: "


class NumericalFailure(OddmemError, RuntimeError):
    """Detected blow-up (exit 3)."""

    exit_code = EXIT_NUMERIC


class StorageError(OddmemError, OSError):
    """The run file (or another output) could not be written (exit 4)."""

    exit_code = EXIT_STORAGE


class Interrupted(OddmemError, RuntimeError):
    """SIGINT/SIGTERM (or a requested stop): checkpoint written, run can be resumed.
    `exit_code` is 128 + the signal number (130 SIGINT, 143 SIGTERM)."""

    def __init__(self, message, signum=signal.SIGINT):
        super().__init__(message)
        self.signum = int(signum)
        self.exit_code = 128 + self.signum


class RunFileError(OddmemError, RuntimeError):
    """A run file that cannot be used as asked (damaged, locked, not a run file): exit 2.
    The message names the file."""

    exit_code = EXIT_INPUT


class RunFileDamaged(RunFileError):
    """A run file whose data do not match its checksums (the message names the object),
    or that neither itself nor its previous commit can be read."""


class NoCheckpointYet(RunFileDamaged):
    """The file was created but killed before its first commit: nothing to resume."""


class RunLocked(RunFileError):
    """Another live process holds the run file's lock."""


class SceneMismatch(RunFileError):
    """`--resume` with a scene whose physics differs from the file's (exit 2)."""


def exit_code_for(err: BaseException) -> int:
    """The process exit code for an exception that reached the command line."""
    return getattr(err, "exit_code", 1) if isinstance(err, OddmemError) else 1
