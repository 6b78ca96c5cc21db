"""The run file (HDF5 via h5py, DESIGN.md 4.2), written by both solvers, read by `compare`.

Layout:
    /                   attrs: scene, method, oddmem_version, seed, stream, created,
                        git_describe, versions (JSON), host, threads, thread_counts (JSON),
                        rng (JSON), status, wall_seconds, cpu_seconds, steps_done
    /spectra/qx, qy     wavevectors, numpy fftfreq order
    /spectra/ff         (ny, nx) <|f_q|^2> per co-dimension (running mean)
    /spectra/uu         (ny, nx, 2, 2) <u_i(q) u_j(q)^*>
    /spectra            attrs: n_samples, area, sample_interval_time, n_blocks
    /spectra/blocks/ff, /spectra/blocks/uu   per-block means, first axis = block
    /checkpoint         the solver's state, accumulators and RNG state (attrs: step, ...,
                        sha256 of the state)
    /checkpoint_history (k, 5) rows [step, wall s, cpu s, unix time, reason code]
    /snapshots/...      optional field snapshots, first axis = snapshot

Atomic commits (docs/production.md): the file on disk is never modified in place. Each
flush copies it to `FILE.tmp-PID`, applies the changes there, fsyncs, keeps the current
file as `FILE.prev` (a hard link, no copy) and renames the new version over FILE. A kill
at any moment therefore leaves FILE either at the previous or at the new commit, and
`open_for_resume` falls back to FILE.prev if FILE itself is damaged.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import glob
import hashlib
import json
import os
import platform
import shutil
import socket
import subprocess
import time
from dataclasses import dataclass

import h5py
import numpy as np

from . import __version__
from .errors import RunFileError

HISTORY_COLUMNS = ("step", "wall_seconds", "cpu_seconds", "unix_time", "reason")
REASONS = {"start": 0, "periodic": 1, "signal": 2, "end": 3, "resume": 4, "failed": 5}
# Attributes that differ between two otherwise identical runs (same seed and threads).
VOLATILE_ATTRS = ("created", "updated", "host", "wall_seconds", "cpu_seconds",
                  "git_describe")
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMBA_NUM_THREADS")


class RunFileDamaged(RunFileError):
    """Neither the run file nor its previous commit can be read."""


class NoCheckpointYet(RunFileDamaged):
    """The file was created but killed before its first commit: nothing to resume."""


class RunLocked(RunFileError):
    """Another live process holds the run file's lock."""


# --- provenance --------------------------------------------------------------------------
def dependency_versions():
    """Versions of everything that can change a run's numbers."""
    import numba
    import pyfftw
    import scipy
    versions = {"numpy": np.__version__, "scipy": scipy.__version__,
                "numba": numba.__version__, "pyfftw": pyfftw.__version__,
                "fftw": getattr(pyfftw, "fftw_version", "unknown"),
                "h5py": h5py.__version__, "hdf5": h5py.version.hdf5_version,
                "python": platform.python_version()}
    return versions


def thread_counts(threads):
    """Thread settings in force: the scene's, numba's, FFTW's and the BLAS environment."""
    import numba
    counts = {"run_threads": int(threads), "fftw_threads": int(threads),
              "numba_threads": int(numba.get_num_threads()),
              "numba_max_threads": int(numba.config.NUMBA_NUM_THREADS),
              "cpu_count": os.cpu_count()}
    counts.update({k.lower(): os.environ[k] for k in THREAD_ENV if k in os.environ})
    return counts


def provenance(scene, threads):
    """Attributes that make a file reproducible: scene, versions, seed/stream, host,
    threads, git describe."""
    from .rng import describe_stream
    r = scene.run
    return {"scene": scene.text, "method": r.method, "oddmem_version": __version__,
            "seed": r.seed, "stream": r.stream,
            "rng": json.dumps(describe_stream(r.seed, (r.stream,))),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "git_describe": _git_describe(), "versions": json.dumps(dependency_versions()),
            "host": socket.gethostname(), "platform": platform.platform(),
            "threads": int(threads), "thread_counts": json.dumps(thread_counts(threads)),
            "status": "created", "steps_done": 0, "wall_seconds": 0.0, "cpu_seconds": 0.0}


def _git_describe():
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--tags"], cwd=here,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


# --- atomic file replacement -------------------------------------------------------------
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
            pass
    os.replace(tmp, path)
    _fsync_path(os.path.dirname(os.path.abspath(path)), directory=True)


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


# --- one writer per run file -------------------------------------------------------------
@contextlib.contextmanager
def run_lock(path, wait=False):
    """Exclusive lock on `path.lock` (flock: released by the OS when the holder dies).
    wait=False raises RunLocked when another process holds it."""
    lock_path = f"{path}.lock"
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
        os.write(fd, f"{socket.gethostname()} {os.getpid()}\n".encode())
        yield
    finally:
        with contextlib.suppress(OSError):
            os.remove(lock_path)
        os.close(fd)


class RunWriter:
    """Owns one run file. Create with `create`, reopen for `--resume` with
    `open_for_resume`. Every change goes through one atomic commit (`flush`, `mark`)."""

    def __init__(self, path):
        self.path = str(path)
        self._snapshots = []

    @classmethod
    def create(cls, path, scene, qx, qy, area, sample_interval_time, threads):
        tmp = temp_name(path)
        ny, nx = len(qy), len(qx)
        with h5py.File(tmp, "w", libver="latest", fs_strategy="fsm",
                       fs_persist=True) as f:
            for k, v in provenance(scene, threads).items():
                f.attrs[k] = v
            sp = f.create_group("spectra")
            sp.create_dataset("qx", data=np.asarray(qx, float))
            sp.create_dataset("qy", data=np.asarray(qy, float))
            sp.create_dataset("ff", data=np.zeros((ny, nx)))
            sp.create_dataset("uu", data=np.zeros((ny, nx, 2, 2), complex))
            sp.attrs.update(n_samples=0, n_blocks=0, area=float(area),
                            sample_interval_time=float(sample_interval_time))
            bl = sp.create_group("blocks")
            # fletcher32: a damaged block row fails to read instead of returning garbage
            bl.create_dataset("ff", shape=(0, ny, nx), maxshape=(None, ny, nx), dtype=float,
                              chunks=(1, ny, nx), fletcher32=True)
            bl.create_dataset("uu", shape=(0, ny, nx, 2, 2), maxshape=(None, ny, nx, 2, 2),
                              dtype=complex, chunks=(1, ny, nx, 2, 2), fletcher32=True)
            hist = f.create_dataset("checkpoint_history", shape=(0, len(HISTORY_COLUMNS)),
                                    maxshape=(None, len(HISTORY_COLUMNS)), dtype=float)
            hist.attrs["columns"] = json.dumps(HISTORY_COLUMNS)
            hist.attrs["reasons"] = json.dumps(REASONS)
        with contextlib.suppress(FileNotFoundError):
            os.remove(prev_name(path))  # a previous run's generation is not ours
        publish(tmp, path, keep_previous=False)  # a half-created file never has the name
        return cls(path)

    @classmethod
    def open_for_resume(cls, path, log=None):
        """(writer, checkpoint) of the last good commit: FILE, or FILE.prev if FILE is
        damaged (then FILE.prev is restored as FILE). Raises RunFileDamaged."""
        remove_stale_temporaries(path)
        errors = []
        for candidate in (str(path), prev_name(path)):
            if not os.path.exists(candidate):
                continue
            try:
                checkpoint = read_verified_checkpoint(candidate)
            except NoCheckpointYet:
                if not os.path.exists(prev_name(path)):
                    raise
                errors.append(f"{candidate}: no checkpoint")
                continue
            except Exception as err:  # any read error means: this copy is damaged
                errors.append(f"{candidate}: {err}")
                continue
            if candidate != str(path):
                tmp = temp_name(path)
                shutil.copyfile(candidate, tmp)
                publish(tmp, path, keep_previous=False)
                if log:
                    log(f"oddmem: {path} was damaged ({errors[-1] if errors else 'missing'});"
                        f" resumed from the previous commit {candidate}")
            return cls(path), checkpoint
        raise RunFileDamaged(f"{path}: no readable checkpoint ({'; '.join(errors) or 'no file'})")

    @contextlib.contextmanager
    def _commit(self, keep_previous=True):
        """Copy the file, let the caller change the copy, then atomically publish it."""
        tmp = temp_name(self.path)
        shutil.copyfile(self.path, tmp)
        try:
            with h5py.File(tmp, "a", libver="latest") as f:
                yield f
            publish(tmp, self.path, keep_previous=keep_previous)
        except BaseException:
            with contextlib.suppress(OSError):
                os.remove(tmp)
            raise

    def flush(self, mean_ff, mean_uu, n_samples, new_blocks, checkpoint, wall_time,
              cpu_time=None, reason="periodic", status="running", event=None,
              datasets=None):
        """One atomic commit: running means, finished blocks, buffered snapshots, the
        checkpoint, its history row, the run's status, an optional event (resume,
        signal) for the file's `events` log and the solver's extra `datasets`
        {path: array} (replaced at each commit)."""
        keep = status != "done"
        with self._commit(keep_previous=keep) as f:
            sp = f["spectra"]
            sp["ff"][...] = mean_ff
            sp["uu"][...] = mean_uu
            _append_rows(sp["blocks/ff"], [b[0] for b in new_blocks])
            _append_rows(sp["blocks/uu"], [b[1] for b in new_blocks])
            sp.attrs["n_samples"] = int(n_samples)
            sp.attrs["n_blocks"] = int(sp["blocks/ff"].shape[0])
            self._write_snapshots(f)
            for name, data in (datasets or {}).items():
                if name in f:
                    del f[name]
                f.create_dataset(name, data=data)
            _write_checkpoint(f, checkpoint)
            step = int(checkpoint["attrs"]["step"])
            cpu = float(time.process_time() if cpu_time is None else cpu_time)
            _append_rows(f["checkpoint_history"],
                         [(step, wall_time, cpu, time.time(), REASONS[reason])])
            f.attrs.update(wall_seconds=float(wall_time), cpu_seconds=cpu, steps_done=step,
                           status=status, updated=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
            _log_event(f, event)
        if not keep:
            with contextlib.suppress(FileNotFoundError):
                os.remove(prev_name(self.path))

    def mark(self, status, message="", event=None):
        """Commit only the status (e.g. 'failed' after a blow-up), keeping the last good
        checkpoint."""
        with self._commit() as f:
            f.attrs.update(status=status, message=message)
            _log_event(f, event)

    def append_snapshot(self, fields, step):
        """Buffer a field snapshot; it is written with the next flush (so a resumed run
        never holds a snapshot twice)."""
        self._snapshots.append(({k: np.asarray(v).copy() for k, v in fields.items()}, step))

    def discard_snapshots(self):
        self._snapshots.clear()

    def _write_snapshots(self, f):
        for fields, step in self._snapshots:
            g = f.require_group("snapshots")
            if "step" not in g:
                g.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64)
                for name, arr in fields.items():
                    g.create_dataset(name, shape=(0,) + arr.shape,
                                     maxshape=(None,) + arr.shape, dtype=arr.dtype,
                                     chunks=(1,) + arr.shape, fletcher32=True)
            for name, arr in list(fields.items()) + [("step", step)]:
                _append_rows(g[name], [arr])
        self._snapshots.clear()

    def read_checkpoint(self):
        """The checkpoint of the file (None if it has none); verified against its hash."""
        return read_verified_checkpoint(self.path, required=False)


def _log_event(f, event):
    """Append to the root attribute `events` (JSON list: resumes, signals, failures)."""
    if event is None:
        return
    events = json.loads(_attr(f.attrs.get("events", "[]")))
    f.attrs["events"] = json.dumps(events + [event])


def _append_rows(dataset, rows):
    if not len(rows):
        return
    k = dataset.shape[0]
    dataset.resize(k + len(rows), axis=0)
    for i, row in enumerate(rows):
        dataset[k + i] = row


def _attr(v):
    if isinstance(v, (bytes, np.bytes_)):
        v = v.decode()
    if isinstance(v, str) and v.startswith("json:"):
        return json.loads(v[5:])
    if isinstance(v, np.generic):
        return v.item()
    return v


def _encode_attr(v):
    return v if isinstance(v, (int, float, str, bool)) else "json:" + json.dumps(v)


def checkpoint_digest(arrays, attrs):
    """sha256 over the checkpoint's arrays (name, dtype, shape, bytes) and attributes."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        arr = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{arr.dtype.str}|{arr.shape}|".encode())
        h.update(arr.tobytes())
    plain = {k: _attr(_encode_attr(v)) for k, v in attrs.items() if k != "sha256"}
    h.update(json.dumps(plain, sort_keys=True, default=str).encode())
    return h.hexdigest()


def _write_checkpoint(f, checkpoint):
    arrays, attrs = checkpoint["arrays"], dict(checkpoint["attrs"])
    g = f.require_group("checkpoint")
    for name in list(g):
        if name not in arrays:
            del g[name]
    for name, arr in arrays.items():
        arr = np.asarray(arr)
        if name in g and g[name].shape == arr.shape and g[name].dtype == arr.dtype:
            g[name][...] = arr
        else:
            if name in g:
                del g[name]
            g.create_dataset(name, data=arr)
    for k in list(g.attrs):
        if k not in attrs:
            del g.attrs[k]
    for k, v in attrs.items():
        g.attrs[k] = _encode_attr(v)
    g.attrs["sha256"] = checkpoint_digest(arrays, attrs)


def read_verified_checkpoint(path, required=True):
    """{'arrays', 'attrs'} of the file's checkpoint after checking its sha256 and the
    file's structure; raises if damaged (or, with required, if there is none)."""
    with h5py.File(path, "r") as f:
        for name in ("spectra/ff", "spectra/uu", "spectra/blocks/ff", "spectra/blocks/uu",
                     "checkpoint_history"):
            f[name][...]  # noqa: B018 - readable (block rows pass their fletcher32)
        if "checkpoint" not in f:
            if required:
                raise NoCheckpointYet(f"{path} has no checkpoint")
            return None
        g = f["checkpoint"]
        arrays = {k: g[k][...] for k in g}
        attrs = {k: _attr(v) for k, v in g.attrs.items()}
        run_attrs = {k: _attr(f.attrs[k]) for k in ("wall_seconds", "cpu_seconds",
                                                    "steps_done", "status") if k in f.attrs}
    stored = attrs.pop("sha256", None)
    if stored is not None and stored != checkpoint_digest(arrays, attrs):
        raise RunFileDamaged(f"{path}: checkpoint checksum mismatch")
    return {"arrays": arrays, "attrs": attrs, "run_attrs": run_attrs}


def run_status(path):
    """'missing', 'damaged', or the file's status attribute ('running', 'done', ...)
    with steps_done, for deciding what a sweep must (re)run."""
    if not os.path.exists(path) and not os.path.exists(prev_name(path)):
        return {"status": "missing", "steps_done": 0}
    for candidate in (str(path), prev_name(path)):
        try:
            with h5py.File(candidate, "r") as f:
                return {"status": str(_attr(f.attrs.get("status", "running"))),
                        "steps_done": int(f.attrs.get("steps_done", 0)),
                        "scene": str(_attr(f.attrs["scene"])),
                        "wall_seconds": float(f.attrs.get("wall_seconds", 0.0)),
                        "message": str(_attr(f.attrs.get("message", ""))),
                        "file": candidate}
        except Exception:  # unreadable: try the previous commit
            continue
    return {"status": "damaged", "steps_done": 0}


@dataclass
class RunData:
    """A run file as `compare` sees it (either method)."""
    path: str
    attrs: dict
    qx: np.ndarray
    qy: np.ndarray
    ff: np.ndarray
    uu: np.ndarray
    blocks_ff: np.ndarray
    blocks_uu: np.ndarray
    n_samples: int
    area: float
    sample_interval_time: float

    @property
    def scene_text(self):
        return self.attrs["scene"]


def read_run(path) -> RunData:
    with h5py.File(path, "r") as f:
        sp = f["spectra"]
        return RunData(path=str(path), attrs={k: _attr(v) for k, v in f.attrs.items()},
                       qx=sp["qx"][...], qy=sp["qy"][...], ff=sp["ff"][...],
                       uu=sp["uu"][...], blocks_ff=sp["blocks/ff"][...],
                       blocks_uu=sp["blocks/uu"][...], n_samples=int(sp.attrs["n_samples"]),
                       area=float(sp.attrs["area"]),
                       sample_interval_time=float(sp.attrs["sample_interval_time"]))
