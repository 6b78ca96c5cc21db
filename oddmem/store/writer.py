"""The run file's writer (DESIGN 4.2): `RunWriter` owns one run file, creates it, reopens
it for `--resume` and changes it only through atomic commits (each flush reads the file
into memory, applies the changes there, checksums it and publishes it with
`atomic.write_bytes_atomic`); the checkpoint it holds (the solver's state, accumulators
and RNG state, with its own sha256) and the history of checkpoints."""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import time

import h5py
import numpy as np

from ..errors import NoCheckpointYet, RunFileDamaged
from .atomic import prev_name, remove_stale_temporaries, write_bytes_atomic
from .attrs import _attr, _encode_attr
from .checksums import store_checksums, verify_checksums
from .labels import SPECTRA_LABELS, _append_block_indices, label_spectra
from .memory import file_image, new_memory_file, open_memory_copy
from .provenance import provenance
from .resume import check_storable

HISTORY_COLUMNS = ("step", "wall_seconds", "cpu_seconds", "unix_time", "reason")
REASONS = {"start": 0, "periodic": 1, "signal": 2, "end": 3, "resume": 4, "failed": 5}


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
