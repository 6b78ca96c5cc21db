"""The run file (HDF5 via h5py, DESIGN.md 4.2), written by both solvers, read by `compare`.

Layout:
    /                   attrs: scene, method, oddmem_version, seed, stream, created,
                        git_describe, versions (JSON), host, threads, thread_counts (JSON),
                        rng (JSON), status, wall_seconds, cpu_seconds, steps_done
    /spectra/qx, qy     wavevectors, numpy fftfreq order
    /spectra/i, j       in-plane component indices (0 = x, 1 = y)
    /spectra/ff         (ny, nx) <|f_q|^2> per co-dimension (running mean)
    /spectra/uu         (ny, nx, 2, 2) <u_i(q) u_j(q)^*>
    /spectra            attrs: n_samples, area, sample_interval_time, n_blocks,
                        pressure (mean of the sampled pressures -tr<sigma>/2; NaN: none)
    /spectra/blocks/ff, /spectra/blocks/uu   per-block means, first axis = block
    /spectra/blocks/pressure   (n_blocks,) per-block mean pressure (NaN: a block of a
                        run resumed from a file written before it was recorded); files
                        written before it have none (its error is then unknown)
    /spectra/blocks/block   (n_blocks,) block index, the block axis's dimension scale
                        qx, qy, i, j and blocks/block are HDF5 dimension scales attached
                        to every axis of the spectra and blocks (h5netcdf / xarray read
                        ff(qy, qx), blocks ff(block, qy, qx)); every dataset of
                        /spectra carries `units` and `description` attributes
    /checkpoint         the solver's state, accumulators and RNG state (attrs: step, ...,
                        sha256 of the state)
    /checkpoint_history (k, 5) rows [step, wall s, cpu s, unix time, reason code]
    /snapshots/...      optional field snapshots, first axis = snapshot

Atomic commits (docs/production.md): the file on disk is never modified in place. Each
flush reads it into memory (HDF5's core driver, no backing store), applies the changes
there, copies FILE to `FILE.tmp-PID` (in-kernel) and patches the copy with `os.pwrite`
where the new image differs (64 KiB pages), fsyncs, keeps the current file as
`FILE.prev` (a hard link, no copy) and renames the new version over FILE. A kill at any moment therefore leaves FILE either at the previous or at the new
commit, and `open_for_resume` falls back to FILE.prev if FILE itself is damaged. HDF5
never writes to disk itself, so a full disk or a file-size limit (EFBIG, ENOSPC) is a
clean `StorageError` (exit 4): the temporary file is removed, FILE and FILE.prev stay.

Integrity: every commit stores in the root attribute `checksums` a sha256 per object of
the file (each group's and dataset's attributes, each dataset's dtype, shape and data;
for chunked fletcher32 datasets the chunk table and each chunk's fletcher32, which HDF5
checks on every read), found by walking the file, so objects added later are covered
without a list to keep.
`open_for_resume` and `read_run` verify them and name the object that does not match.

Readability: files are written with `libver = LIBVER` (the HDF5 1.10 file format), which
HDF5 1.10, 1.12, 1.14 and 2.x read (ParaView, MATLAB, HDFView, older h5py).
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
import warnings
from dataclasses import dataclass

import h5py
import numpy as np

from . import __version__
from .errors import InputError, RunFileError, StorageError
from .scene import SceneError

HISTORY_COLUMNS = ("step", "wall_seconds", "cpu_seconds", "unix_time", "reason")
REASONS = {"start": 0, "periodic": 1, "signal": 2, "end": 3, "resume": 4, "failed": 5}
# Attributes that differ between two otherwise identical runs (same seed and threads);
# `checksums` covers the others and the history's clock columns.
VOLATILE_ATTRS = ("created", "updated", "host", "wall_seconds", "cpu_seconds",
                  "git_describe", "checksums")
# HDF5 format bounds of every file written (low, high): the 1.10 format. "latest" under
# HDF5 2.0 writes datatype/layout messages that HDF5 1.14 and older cannot read.
LIBVER = ("v110", "v110")
# [run] keys a resume (and a sweep rerun) may change: they cannot change the physics.
# `steps` may grow (extend a run) or shrink (finish it at once: a run never goes back).
RERUN_MAY_CHANGE = frozenset({"steps", "threads", "checkpoint_seconds", "checkpoint_steps",
                              "check_every"})
CHECKSUM_ATTR = "checksums"
# how `checksums` was computed (object_digest); a file with another scheme is not verified
CHECKSUM_SCHEME_ATTR, CHECKSUM_SCHEME = "checksum_scheme", "oddmem-sha256-1"
PATCH_PAGE = 1 << 16  # a commit rewrites the 64 KiB pages of the file that changed
UINT64_LIMIT = 2 ** 64
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMBA_NUM_THREADS")


class RunFileDamaged(RunFileError):
    """Neither the run file nor its previous commit can be read."""


class NoCheckpointYet(RunFileDamaged):
    """The file was created but killed before its first commit: nothing to resume."""


class RunLocked(RunFileError):
    """Another live process holds the run file's lock."""


class SceneMismatch(RunFileError):
    """`--resume` with a scene whose physics differs from the file's (exit 2)."""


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


# --- HDF5 files built in memory ----------------------------------------------------------
def _memory_fapl(image=None):
    """File access: HDF5's core driver without backing store (HDF5 never touches the
    disk), format bounds LIBVER, optionally starting from the bytes of an existing file."""
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_fapl_core(block_size=1 << 20, backing_store=False)
    fapl.set_libver_bounds(*(getattr(h5py.h5f, f"LIBVER_{v.upper()}") for v in LIBVER))
    if image is not None:
        fapl.set_file_image(image)
    return fapl


def _memory_name():
    return f"oddmem-in-memory-{os.getpid()}-{time.monotonic_ns()}".encode()


def new_memory_file():
    """An empty run file in memory, with persistent free-space tracking (space a commit
    frees can be reused by later ones)."""
    fcpl = h5py.h5p.create(h5py.h5p.FILE_CREATE)
    fcpl.set_file_space_strategy(h5py.h5f.FSPACE_STRATEGY_FSM_AGGR, True, 1)
    return h5py.File(h5py.h5f.create(_memory_name(), h5py.h5f.ACC_EXCL, fapl=_memory_fapl(),
                                     fcpl=fcpl))


def open_memory_copy(path):
    """(writable in-memory copy of the file at `path`, the bytes read). Read with plain
    os calls: no HDF5 lock, so readers of the file do not block a commit."""
    try:
        with open(path, "rb") as fh:
            image = fh.read()
    except OSError as err:
        raise RunFileDamaged(f"{path}: cannot read the run file ({err.strerror})") from None
    fid = h5py.h5f.open(_memory_name(), h5py.h5f.ACC_RDWR, fapl=_memory_fapl(image))
    return h5py.File(fid), image


def file_image(f):
    """The bytes of an in-memory file after flushing it."""
    f.flush()
    return f.id.get_file_image()


# --- checksums of everything the file holds ----------------------------------------------
def _stable(value, f):
    """A value with object references (dimension scales) replaced by the names of the
    objects they point to: stable across processes, unlike the references' bytes."""
    if isinstance(value, h5py.Reference):
        return f[value].name if value else None
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_stable(v, f) for v in value]
    return _attr(value)


def _attr_bytes(value, f):
    arr = np.asarray(value)
    if arr.dtype.hasobject or arr.dtype.kind in "OUS":
        return f"obj|{arr.dtype.str}|{_stable(value, f)!r}".encode()
    return f"{arr.dtype.str}|{arr.shape}|".encode() + arr.tobytes()


def object_digest(obj):
    """sha256 of one object: its attributes (but `checksums`) and, for a dataset, its
    dtype, shape and data."""
    h = hashlib.sha256()
    for key in sorted(obj.attrs):
        if key != CHECKSUM_ATTR:
            h.update(key.encode() + b"=" + _attr_bytes(obj.attrs[key], obj.file) + b";")
    if isinstance(obj, h5py.Dataset):
        h.update(f"data|{obj.dtype.str}|{obj.shape}|".encode())
        _hash_data(h, obj)
    return h.hexdigest()


def _hash_data(h, dataset):
    """The dataset's data. Chunked datasets with fletcher32 (blocks, snapshots): the chunk
    table and each chunk's stored fletcher32, not its bytes (a commit then costs O(chunks),
    not O(file)); HDF5 checks each chunk against its fletcher32 on every read and
    verify_checksums reads them all. Other chunked datasets: each chunk's stored bytes."""
    if dataset.chunks is None:
        h.update(memoryview(np.ascontiguousarray(dataset[...])).cast("B"))
        return
    dsid = dataset.id
    trailer_only = dataset.fletcher32
    for i in range(dsid.get_num_chunks()):
        info = dsid.get_chunk_info(i)
        mask, raw = dsid.read_direct_chunk(info.chunk_offset)
        h.update(f"{info.chunk_offset}|{mask}|{len(raw)}|".encode())
        h.update(raw[-4:] if trailer_only and not mask else raw)


def file_digests(f):
    """{object name: sha256} for the root and every group and dataset of the file."""
    digests = {"/": object_digest(f)}
    f.visititems(lambda name, obj: digests.__setitem__(name, object_digest(obj)))
    return digests


def store_checksums(f):
    f.attrs[CHECKSUM_SCHEME_ATTR] = CHECKSUM_SCHEME
    f.attrs[CHECKSUM_ATTR] = json.dumps(file_digests(f), sort_keys=True)


def verify_checksums(f, path, warn=None):
    """Raise RunFileDamaged naming the first object whose data or attributes do not match
    the stored checksums (or that is missing or extra). A file without checksums (older
    oddmem) is accepted with a warning."""
    scheme = _attr(f.attrs.get(CHECKSUM_SCHEME_ATTR, ""))
    if CHECKSUM_ATTR not in f.attrs or scheme != CHECKSUM_SCHEME:
        why = ("no checksums" if CHECKSUM_ATTR not in f.attrs
               else f"checksums of scheme {scheme or 'none'!r}")
        message = f"oddmem: {path}: {why} (another oddmem version); not verified"
        warn(message) if warn else warnings.warn(message, stacklevel=3)
        return
    stored = json.loads(_attr(f.attrs[CHECKSUM_ATTR]))
    try:
        actual = file_digests(f)
    except Exception as err:  # an unreadable dataset (truncated chunk)
        raise RunFileDamaged(f"{path}: unreadable data ({err})") from None
    checked = []
    f.visititems(lambda name, obj: checked.append(name) if isinstance(obj, h5py.Dataset)
                 and obj.fletcher32 else None)
    for name in checked:
        dataset = f[name]
        try:
            for chunk in dataset.iter_chunks() if dataset.size else ():
                dataset[chunk]  # noqa: B018 - each chunk against its fletcher32
        except Exception:
            raise RunFileDamaged(f"{path}: {name}: checksum mismatch (fletcher32 of a "
                                 "chunk; the file was changed or damaged)") from None
    for name in sorted(set(stored) | set(actual)):
        if stored.get(name) != actual.get(name):
            what = ("missing" if name not in actual else
                    "not in the checksums" if name not in stored else "checksum mismatch")
            raise RunFileDamaged(f"{path}: {name}: {what} (the file was changed or damaged)")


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


# name -> (units, description) of the datasets of /spectra (lengths in the scene's
# units: lattice spacing 1 for the mesh, the grid's length unit for spectral)
SPECTRA_LABELS = {
    "qx": ("1/length", "wavevector x component, numpy fftfreq order"),
    "qy": ("1/length", "wavevector y component, numpy fftfreq order"),
    "i": ("1", "in-plane component index of u (0 = x, 1 = y)"),
    "j": ("1", "in-plane component index of u (0 = x, 1 = y)"),
    "ff": ("length^2", "<|f_q|^2> per co-dimension, f_q = (1/N) sum_r f(r) e^{-i q.r}, "
           "mean over all samples"),
    "uu": ("length^2", "<u_i(q) u_j(q)^*>, mean over all samples"),
    "blocks/ff": ("length^2", "<|f_q|^2> per block of [run] block_samples samples"),
    "blocks/uu": ("length^2", "<u_i(q) u_j(q)^*> per block of [run] block_samples samples"),
    "blocks/pressure": ("energy/length^2", "mean pressure -tr<sigma>/2 per block of [run] "
                        "block_samples samples"),
    "blocks/block": ("1", "block index (0 = the first block of production samples)"),
}
# every axis of every dataset of /spectra and /spectra/blocks has a dimension scale
# (netCDF-4 readers such as h5netcdf refuse a variable with an unlabelled axis)
SPECTRA_DIMS = {"ff": ("qy", "qx"), "uu": ("qy", "qx", "i", "j"),
                "blocks/ff": ("blocks/block", "qy", "qx"),
                "blocks/uu": ("blocks/block", "qy", "qx", "i", "j"),
                "blocks/pressure": ("blocks/block",)}
SPECTRA_SCALES = ("qx", "qy", "i", "j", "blocks/block")


def _block_index_dataset(sp):
    """/spectra/blocks/block: the block axis's dimension scale, 0 .. n_blocks - 1 (grown
    with the blocks at each commit, `_append_block_indices`)."""
    n = sp["blocks/ff"].shape[0]
    return sp.create_dataset("blocks/block", data=np.arange(n, dtype=np.int64),
                             maxshape=(None,), chunks=(256,))


def label_spectra(sp):
    """Units, descriptions and HDF5 dimension scales of the groups /spectra and
    /spectra/blocks; writes only what is missing (a commit calls it: a file written
    before the block scale existed, or whose block pressures a resume added, gets
    them)."""
    if "blocks/block" not in sp:
        _block_index_dataset(sp)
    for name, (units, description) in SPECTRA_LABELS.items():
        if name in sp and _attr(sp[name].attrs.get("units")) != units:
            sp[name].attrs.update(units=units, description=description)
    for name in SPECTRA_SCALES:
        if not sp[name].is_scale:
            sp[name].make_scale(name.rpartition("/")[2])
    for name, dims in SPECTRA_DIMS.items():
        for axis, scale in enumerate(dims if name in sp else ()):
            if sp[scale] not in sp[name].dims[axis].values():
                sp[name].dims[axis].attach_scale(sp[scale])


def _append_block_indices(sp):
    """Grow /spectra/blocks/block to the stored blocks (0 .. n_blocks - 1)."""
    d, n = sp["blocks/block"], sp["blocks/ff"].shape[0]
    if d.shape[0] < n:
        k = d.shape[0]
        d.resize(n, axis=0)
        d[k:] = np.arange(k, n)


class RunWriter:
    """Owns one run file. Create with `create`, reopen for `--resume` with
    `open_for_resume`. Every change goes through one atomic commit (`flush`, `mark`)."""

    def __init__(self, path):
        self.path = str(path)
        self._snapshots = []

    @classmethod
    def create(cls, path, scene, qx, qy, area, sample_interval_time, threads):
        """Write the new, empty run file (spectra zero, no checkpoint) in one commit."""
        check_storable(scene)
        ny, nx = len(qy), len(qx)
        with new_memory_file() as f:
            for k, v in provenance(scene, threads).items():
                f.attrs[k] = v
            sp = f.create_group("spectra")
            sp.create_dataset("qx", data=np.asarray(qx, float))
            sp.create_dataset("qy", data=np.asarray(qy, float))
            sp.create_dataset("i", data=np.arange(2))
            sp.create_dataset("j", data=np.arange(2))
            sp.create_dataset("ff", data=np.zeros((ny, nx)))
            sp.create_dataset("uu", data=np.zeros((ny, nx, 2, 2), complex))
            sp.attrs.update(n_samples=0, n_blocks=0, area=float(area),
                            sample_interval_time=float(sample_interval_time),
                            pressure=float("nan"))
            bl = sp.create_group("blocks")
            # fletcher32: a damaged block row fails to read instead of returning garbage
            bl.create_dataset("ff", shape=(0, ny, nx), maxshape=(None, ny, nx), dtype=float,
                              chunks=(1, ny, nx), fletcher32=True)
            bl.create_dataset("uu", shape=(0, ny, nx, 2, 2), maxshape=(None, ny, nx, 2, 2),
                              dtype=complex, chunks=(1, ny, nx, 2, 2), fletcher32=True)
            _block_pressure_dataset(sp)
            label_spectra(sp)
            hist = f.create_dataset("checkpoint_history", shape=(0, len(HISTORY_COLUMNS)),
                                    maxshape=(None, len(HISTORY_COLUMNS)), dtype=float)
            hist.attrs["columns"] = json.dumps(HISTORY_COLUMNS)
            hist.attrs["reasons"] = json.dumps(REASONS)
            store_checksums(f)
            image = file_image(f)
        with contextlib.suppress(FileNotFoundError):
            os.remove(prev_name(path))  # a previous run's generation is not ours
        # a half-created file never has the name
        write_bytes_atomic(path, image, keep_previous=False)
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
                checkpoint = read_verified_checkpoint(candidate, log=log)
            except NoCheckpointYet:
                if not os.path.exists(prev_name(path)):
                    raise
                errors.append(f"{candidate}: no checkpoint")
                continue
            except Exception as err:  # any read error means: this copy is damaged
                errors.append(str(err) if str(err).startswith(candidate)
                              else f"{candidate}: {err}")
                continue
            if candidate != str(path):
                with open(candidate, "rb") as fh:
                    write_bytes_atomic(path, fh.read(), keep_previous=False)
                if log:
                    log(f"oddmem: {path} was damaged ({errors[-1] if errors else 'missing'});"
                        f" resumed from the previous commit {candidate}")
            return cls(path), checkpoint
        raise RunFileDamaged(f"{path}: no readable checkpoint ({'; '.join(errors) or 'no file'})")

    @contextlib.contextmanager
    def _commit(self, keep_previous=True):
        """Let the caller change an in-memory copy of the file, checksum it, then publish
        it atomically (write_bytes_atomic: StorageError if the disk refuses it)."""
        f, base = open_memory_copy(self.path)
        with f:
            yield f
            store_checksums(f)
            image = file_image(f)
        write_bytes_atomic(self.path, image, keep_previous=keep_previous, base=base)

    def flush(self, mean_ff, mean_uu, n_samples, new_blocks, checkpoint, wall_time,
              cpu_time=None, reason="periodic", status="running", event=None,
              pressure=float("nan"), datasets=None, scene_text=None):
        """One atomic commit: running means (spectra and the mean pressure), finished
        blocks, buffered snapshots, the checkpoint, its history row, the run's status, an
        optional event (resume, signal) for the file's `events` log, the solver's extra
        `datasets` {path: array} (replaced at each commit) and, if given, a new `scene`
        text (a resume with another target [run] steps)."""
        keep = status != "done"
        with self._commit(keep_previous=keep) as f:
            if scene_text is not None:
                f.attrs["scene"] = scene_text
            sp = f["spectra"]
            sp["ff"][...] = mean_ff
            sp["uu"][...] = mean_uu
            _append_rows(sp["blocks/ff"], [b[0] for b in new_blocks])
            _append_rows(sp["blocks/uu"], [b[1] for b in new_blocks])
            _append_block_pressures(sp, new_blocks)
            label_spectra(sp)
            _append_block_indices(sp)
            sp.attrs["n_samples"] = int(n_samples)
            sp.attrs["n_blocks"] = int(sp["blocks/ff"].shape[0])
            sp.attrs["pressure"] = float(pressure)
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


def _block_pressure_dataset(sp):
    """/spectra/blocks/pressure, NaN for the blocks already stored (a file written before
    block pressures were recorded, resumed)."""
    n = sp["blocks/ff"].shape[0]
    d = sp.create_dataset("blocks/pressure", data=np.full(n, np.nan), maxshape=(None,),
                          chunks=(256,))
    d.attrs.update(units=SPECTRA_LABELS["blocks/pressure"][0],
                   description=SPECTRA_LABELS["blocks/pressure"][1])
    return d


def _append_block_pressures(sp, new_blocks):
    """Append each new block's mean pressure (its third entry; NaN where absent)."""
    if not len(new_blocks):
        return
    d = sp["blocks/pressure"] if "blocks/pressure" in sp else _block_pressure_dataset(sp)
    _append_rows(d, [float(b[2]) if len(b) > 2 else float("nan") for b in new_blocks])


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


def read_verified_checkpoint(path, required=True, log=None):
    """{'arrays', 'attrs', 'run_attrs', 'scene'} of the file's checkpoint after verifying
    the file's checksums and the checkpoint's sha256; raises RunFileDamaged if damaged
    (or NoCheckpointYet if, with required, there is none)."""
    with h5py.File(path, "r") as f:
        verify_checksums(f, path, warn=log)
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
        scene_text = str(_attr(f.attrs.get("scene", "")))
    stored = attrs.pop("sha256", None)
    if stored is not None and stored != checkpoint_digest(arrays, attrs):
        raise RunFileDamaged(f"{path}: checkpoint checksum mismatch")
    return {"arrays": arrays, "attrs": attrs, "run_attrs": run_attrs, "scene": scene_text}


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


# --- what a resume may change ------------------------------------------------------------
def check_storable(scene):
    """Refuse, before anything is written, scene values a run file cannot hold."""
    for key in ("seed", "stream"):
        value = getattr(scene.run, key)
        if not 0 <= value < UINT64_LIMIT:
            raise SceneError(f"[run] {key}", f"must be < 2**64 (got {value})")


def _resolved(scene):
    """{(section, key): value} of every section the scene has, defaults filled in (an
    optional section that is absent is absent: a [barostat] changes the ensemble)."""
    from .scene import SCHEMA
    values = {}
    for name in SCHEMA:
        section = getattr(scene, name, None)
        if section is None:
            continue
        values[(name, None)] = "present"
        for key, value in section.as_dict().items():
            values[(name, key)] = value
    return values


def rerun_invariant(scene):
    """{(section, key): value} of the scene (defaults filled in) without the [run] keys
    in RERUN_MAY_CHANGE: what a resume and a sweep rerun must find unchanged."""
    return {(section, key): value for (section, key), value in _resolved(scene).items()
            if not (section == "run" and key in RERUN_MAY_CHANGE)}


def scene_differences(stored_text, scene):
    """The keys (as '[section] key' with both values) in which `scene` differs from the
    scene text stored in a run file, ignoring RERUN_MAY_CHANGE. Parsed scenes are
    compared, not text."""
    from .scene import parse_scene
    try:
        old = rerun_invariant(parse_scene(stored_text))
    except SceneError as err:
        return [f"the file's scene is not valid now ({err})"]
    new = rerun_invariant(scene)
    diffs = []
    for section, key in sorted(set(old) | set(new), key=lambda k: (k[0], k[1] or "")):
        a, b = old.get((section, key), "absent"), new.get((section, key), "absent")
        if a == b:
            continue
        diffs.append(f"[{section}]" + (f" {key}" if key else "") + f" {a!r} -> {b!r}")
    return diffs


def check_resume_scene(path, stored_text, scene):
    """Raise SceneMismatch (exit 2) naming the keys if `scene` cannot continue the file."""
    diffs = scene_differences(stored_text, scene)
    if diffs:
        raise SceneMismatch(f"{path}: --resume with another scene: {'; '.join(diffs)} "
                            "(run it to a new --out, or use the file's scene)")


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


def open_run_file(path):
    """The run file at `path` open for reading (an h5py.File), or InputError (exit 2)
    naming the file in plain words, never HDF5's internals: no such file, a folder, not
    an HDF5 file, an HDF5 file that cannot be read (truncated or damaged), or one that
    is not an oddmem run file (no /spectra group or no valid `scene` attribute)."""
    from .scene import parse_scene
    path = os.fspath(path)
    if not os.path.lexists(path):
        raise InputError(path, "no such file")
    if os.path.isdir(path):
        raise InputError(path, "is a folder, not a run file")
    try:
        if not h5py.is_hdf5(path):
            raise InputError(path, "not an HDF5 file (an oddmem run file is HDF5)")
        f = h5py.File(path, "r")
    except OSError as err:
        reason = err.strerror if isinstance(err.errno, int) and err.strerror else (
            "truncated or damaged")
        raise InputError(path, f"cannot read the HDF5 file ({reason})") from None
    try:
        if "spectra" not in f or "scene" not in f.attrs:
            raise InputError(path, "not a complete oddmem run file (no /spectra group or "
                             "no scene attribute): another HDF5 file")
        try:
            parse_scene(str(_attr(f.attrs["scene"])))
        except (SceneError, TypeError):
            raise InputError(path, "not an oddmem run file (its scene attribute is no "
                             "scene this oddmem reads)") from None
    except BaseException:
        f.close()
        raise
    return f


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


def read_run(path, warn=None) -> RunData:
    """The spectra of a run file, after verifying its checksums (RunFileDamaged names
    the object that does not match)."""
    with h5py.File(path, "r") as f:
        verify_checksums(f, path, warn=warn)
        sp = f["spectra"]
        return RunData(path=str(path), attrs={k: _attr(v) for k, v in f.attrs.items()
                                              if k != CHECKSUM_ATTR},
                       qx=sp["qx"][...], qy=sp["qy"][...], ff=sp["ff"][...],
                       uu=sp["uu"][...], blocks_ff=sp["blocks/ff"][...],
                       blocks_uu=sp["blocks/uu"][...], n_samples=int(sp.attrs["n_samples"]),
                       area=float(sp.attrs["area"]),
                       sample_interval_time=float(sp.attrs["sample_interval_time"]))
