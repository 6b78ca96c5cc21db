"""The run file (HDF5 via h5py, DESIGN 4.2), written by both solvers, read by `compare`.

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
`FILE.prev` (a hard link, no copy) and renames the new version over FILE. A kill at any
moment therefore leaves FILE either at the previous or at the new commit, and
`open_for_resume` falls back to FILE.prev if FILE itself is damaged. HDF5 never writes
to disk itself, so a full disk or a file-size limit (EFBIG, ENOSPC) is a clean
`StorageError` (exit 4): the temporary file is removed, FILE and FILE.prev stay.

One module per concern: `provenance` (the root attributes that make a file
reproducible), `atomic` (atomic replacement, companion names, output paths), `memory`
(HDF5 files built in memory, the 1.10 format), `checksums` (integrity of every object),
`lock` (one writer per file), `labels` (units and dimension scales of /spectra),
`writer` (RunWriter, checkpoints), `resume` (what a resume or sweep rerun may change),
`reader` (the one reader: open, verify, read).
"""
from ..errors import NoCheckpointYet, RunFileDamaged, RunLocked, SceneMismatch
from .atomic import (check_output_path, prev_name, remove_stale_temporaries, run_file_path,
                     temp_name, write_bytes_atomic, write_text_atomic)
from .attrs import _attr
from .checksums import store_checksums, verify_checksums
from .labels import SPECTRA_LABELS, label_spectra
from .lock import run_lock
from .memory import LIBVER, file_image, new_memory_file, open_memory_copy
from .provenance import THREAD_ENV, VOLATILE_ATTRS, provenance
from .reader import RunFile, open_run_file, open_verified, read_run
from .resume import (RERUN_MAY_CHANGE, check_resume_scene, check_storable, rerun_invariant,
                     run_status, scene_differences)
from .writer import (HISTORY_COLUMNS, REASONS, RunWriter, checkpoint_digest,
                     read_verified_checkpoint)

__all__ = [
    "NoCheckpointYet", "RunFileDamaged", "RunLocked", "SceneMismatch",
    "check_output_path", "prev_name", "remove_stale_temporaries", "run_file_path",
    "temp_name", "write_bytes_atomic", "write_text_atomic", "_attr",
    "store_checksums", "verify_checksums", "SPECTRA_LABELS", "label_spectra", "run_lock",
    "LIBVER", "file_image", "new_memory_file", "open_memory_copy",
    "THREAD_ENV", "VOLATILE_ATTRS", "provenance",
    "RunFile", "open_run_file", "open_verified", "read_run",
    "RERUN_MAY_CHANGE", "check_resume_scene", "check_storable", "rerun_invariant",
    "run_status", "scene_differences",
    "HISTORY_COLUMNS", "REASONS", "RunWriter", "checkpoint_digest",
    "read_verified_checkpoint",
]
