"""HDF5 files built in memory (the core driver, no backing store): HDF5 never writes to
disk itself, every byte of a commit goes through `atomic.write_bytes_atomic`. Files are
written with `libver = LIBVER` (the HDF5 1.10 file format), which HDF5 1.10, 1.12, 1.14
and 2.x read (ParaView, MATLAB, HDFView, older h5py)."""
from __future__ import annotations

import os
import time

import h5py

from ..errors import RunFileDamaged

# HDF5 format bounds of every file written (low, high): the 1.10 format. "latest" under
# HDF5 2.0 writes datatype/layout messages that HDF5 1.14 and older cannot read.
LIBVER = ("v110", "v110")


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
