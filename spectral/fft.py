"""FFTW plans through pyfftw: pre-allocated aligned buffers, wisdom reused.

Wisdom is cached per machine in ~/.cache/oddmem (ODDMEM_CACHE overrides) so FFTW_MEASURE
planning is paid once, and it is also stored in each run's checkpoint: `--resume`
imports it before planning, so a resumed run executes the very same plans (bitwise).

Wisdom is what `pyfftw.export_wisdom()` returns: a tuple of byte strings (double, single,
long double), FFTW's own text format. It is stored as those bytes, framed (WISDOM_MAGIC,
then per string its length as 8 little-endian bytes and the bytes), never as a
serialised Python object: a data file cannot run code. Anything else (older files held
Python-serialised wisdom) is ignored with a warning, never deserialised.
"""
from __future__ import annotations

import contextlib
import os
import struct
import warnings

import numpy as np

# Two OpenMP runtimes share the cores when [run] threads > 1: numba's (its "omp" threading
# layer, the system libgomp) and the one bundled with pyFFTW's wheel, both libgomp. With
# libgomp's default wait (a spin of 300000 before a worker sleeps) the idle threads of
# one runtime spin while the other works, and two threads run far slower than one (on a
# loaded 2-core machine the N = 64 step took hundreds of times longer). Sleeping at once
# (OMP_WAIT_POLICY=PASSIVE) cures that, but then every parallel region (a step has about
# 30: FFTW plans and numba passes) first wakes its sleeping workers, and two threads are
# again slower than one at N = 128. A short spin keeps a worker awake between its own
# runtime's back-to-back regions without starving the other's: GOMP_SPINCOUNT = 2000
# (measured on a quiet 2-core machine, 1 -> 2 threads, order-2 step: N = 128 0.98x ->
# 1.45x, N = 256 1.58x -> 1.72x; in a scan 2000-3000 spins were best, 30000 worse,
# 300000 5x slower; the mesh's 2-thread speed-up at 100 x 100 with PASSIVE, 0.93x,
# becomes 1.86x; docs/validation/spectral_step.md). Both runtimes read these when they
# load, hence before pyfftw and before numba's first parallel kernel; a user's own
# OMP_WAIT_POLICY or GOMP_SPINCOUNT wins (and a user's OMP_WAIT_POLICY alone gets no spin
# count from here).
if "OMP_WAIT_POLICY" not in os.environ:
    os.environ.setdefault("GOMP_SPINCOUNT", "2000")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import pyfftw  # noqa: E402  (after the wait policy)

FLAGS = {"estimate": "FFTW_ESTIMATE", "measure": "FFTW_MEASURE", "patient": "FFTW_PATIENT"}
WISDOM_MAGIC = b"oddmem-fftw-wisdom-1\n"
_LENGTH = struct.Struct("<Q")


def encode_wisdom(wisdom):
    """Tuple of byte strings -> one framed byte string."""
    parts = [WISDOM_MAGIC, _LENGTH.pack(len(wisdom))]
    for item in wisdom:
        parts += [_LENGTH.pack(len(item)), bytes(item)]
    return b"".join(parts)


def decode_wisdom(blob):
    """Framed byte string -> tuple of byte strings; ValueError if it is not one."""
    blob = bytes(blob)
    if not blob.startswith(WISDOM_MAGIC):
        raise ValueError("not oddmem's byte format (an older oddmem's Python-serialised wisdom is never loaded)")
    pos = len(WISDOM_MAGIC)

    def take(n):
        nonlocal pos
        if pos + n > len(blob):
            raise ValueError("truncated wisdom")
        pos += n
        return blob[pos - n:pos]

    count = _LENGTH.unpack(take(_LENGTH.size))[0]
    if count > 8:
        raise ValueError("malformed wisdom")
    wisdom = tuple(take(_LENGTH.unpack(take(_LENGTH.size))[0]) for _ in range(count))
    if pos != len(blob):
        raise ValueError("trailing bytes after wisdom")
    return wisdom


def import_wisdom_bytes(blob, source):
    """Import framed wisdom; anything else is ignored with a warning (plans are then
    made afresh, so a resumed measured run may differ in the last bits)."""
    try:
        pyfftw.import_wisdom(decode_wisdom(blob))
    except (ValueError, TypeError) as err:
        warnings.warn(f"oddmem: FFTW wisdom in {source} ignored ({err})", stacklevel=3)


def _cache_file():
    root = os.environ.get("ODDMEM_CACHE", os.path.join(os.path.expanduser("~"), ".cache",
                                                       "oddmem"))
    return os.path.join(root, "fftw_wisdom.bin")  # older versions' cache file is unread


def load_cached_wisdom():
    path = _cache_file()
    try:
        with open(path, "rb") as fh:
            blob = fh.read()
    except OSError:
        return
    import_wisdom_bytes(blob, path)


def save_cached_wisdom():
    path = _cache_file()
    tmp = f"{path}.{os.getpid()}"
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(tmp, "wb") as fh:
            fh.write(encode_wisdom(pyfftw.export_wisdom()))
        os.replace(tmp, path)
    except OSError:  # a cache only: a full or read-only disk costs planning time
        with contextlib.suppress(OSError):
            os.remove(tmp)


def forget_wisdom():
    pyfftw.forget_wisdom()


def wisdom_to_array(wisdom=None):
    """Wisdom (tuple of byte strings) as a uint8 array for an HDF5 dataset."""
    wisdom = pyfftw.export_wisdom() if wisdom is None else wisdom
    return np.frombuffer(encode_wisdom(wisdom), dtype=np.uint8).copy()


def import_wisdom_array(arr, source="the checkpoint"):
    import_wisdom_bytes(np.asarray(arr, dtype=np.uint8).tobytes(), source)


class FieldTransforms:
    """Batched in-place real <-> complex 2-D transforms of up to n_fields fields on an
    (My, Mx) grid.

    `spec` (n_fields, My, Mx/2 + 1) and `real` (n_fields, My, Mx) are two views of one
    aligned buffer, FFTW's in-place layout (each real row padded to 2 (Mx/2 + 1)
    doubles): half the memory of separate buffers, so the step's working set stays in
    cache longer. `padded` is the whole buffer as doubles, C-contiguous, for kernels
    that sweep the padding columns too (they hold garbage, never read back).
    `inverse()` : spec[:n_inverse] -> real[:n_inverse] (unnormalised, destroys spec),
    `forward()` : real[:n_forward] -> spec[:n_forward]; both default to all n_fields.
    Each overwrites the other view of the fields it transforms.

    `columns` < Mx/2 + 1 prunes the transforms to the first `columns` columns of the
    spectra: the inverse of spectra that are zero beyond them, the forward transform
    where only those columns are read (the slopes' and the fluxes' transforms: the
    band's columns). A pruned transform is done as the two passes that FFTW's own 2-D
    plan makes, 1-D transforms of the columns (only the first `columns`) and of the
    rows, one batched plan each (with estimate plans the bits of the 2-D plan); an
    unpruned one is one 2-D plan (fewer plan calls, each of which wakes FFTW's threads
    when threads > 1). Pruning the slopes' and the fluxes' transforms takes 7-11 % off
    the one-thread order-2 step at N = 128-512 (docs/validation/spectral_step.md).
    """

    def __init__(self, n_fields, my, mx, threads=1, planner="measure", n_forward=None,
                 n_inverse=None, columns=None):
        self.spec = pyfftw.empty_aligned((n_fields, my, mx // 2 + 1), dtype=np.complex128)
        self.spec[...] = 0.0
        self.padded = self.spec.view(np.float64)
        self.real = self.padded[..., :mx]
        self.n_forward = n_fields if n_forward is None else n_forward
        self.n_inverse = n_fields if n_inverse is None else n_inverse
        self.columns = mx // 2 + 1 if columns is None else columns
        flags, fwd, inv = (FLAGS[planner],), "FFTW_FORWARD", "FFTW_BACKWARD"
        nf, ni = self.n_forward, self.n_inverse
        if self.columns == mx // 2 + 1:
            self._fwd = _batch_plans(self.real, self.spec, nf, fwd, flags, threads)
            self._inv = _batch_plans(self.spec, self.real, ni, inv, flags, threads)
        else:  # forward: rows (real -> complex), then columns; inverse: the reverse
            cols = self.spec[..., :self.columns]
            self._fwd = (_batch_plans(self.real, self.spec, nf, fwd, flags, threads, (-1,))
                         + _batch_plans(cols, cols, nf, fwd, flags, threads, (-2,)))
            self._inv = (_batch_plans(cols, cols, ni, inv, flags, threads, (-2,))
                         + _batch_plans(self.spec, self.real, ni, inv, flags, threads,
                                        (-1,)))
        self.sites = my * mx

    def forward(self):
        for plan in self._fwd:
            plan.execute()

    def inverse(self):
        for plan in self._inv:
            plan.execute()


def _batch_plans(src, dst, n, direction, flags, threads, axes=(-2, -1)):
    """Plans that transform fields [0, n) of src into dst along `axes`: one batched plan,
    except for an odd batch of n > 1 fields on several threads, which is split into the
    first n - 1 fields and the last one. FFTW's threads split a batch across its fields
    first, so 3 fields on 2 threads ran 2 + 1 (measured at 512^2: 1.40x against
    1.85-1.91x for 2 or 4 fields; docs/validation/spectral_step.md)."""
    def plan(lo, hi):
        return pyfftw.FFTW(src[lo:hi], dst[lo:hi], axes=axes, direction=direction,
                           flags=flags, threads=threads)
    if threads > 1 and n > 1 and n % 2:
        return (plan(0, n - 1), plan(n - 1, n))
    return (plan(0, n),)
