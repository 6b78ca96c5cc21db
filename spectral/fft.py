"""FFTW plans through pyfftw: pre-allocated aligned buffers, wisdom reused.

Wisdom is cached per machine in ~/.cache/oddmem (ODDMEM_CACHE overrides) so FFTW_MEASURE
planning is paid once, and it is also stored in each run's checkpoint: `--resume`
imports it before planning, so a resumed run executes the very same plans (bitwise).
"""
from __future__ import annotations

import os
import pickle

import numpy as np

# Two OpenMP runtimes share the cores when [run] threads > 1: numba's (its "omp" threading
# layer, the system libgomp) and the one bundled with pyFFTW's wheel. With OpenMP's
# default wait policy the idle threads of one runtime spin while the other works, and
# two threads run slower than one: measured on 2 cores (load ~20), the N = 64 step took
# 522 ms with 2 threads against 1.1 ms with one, and 1.1 ms with 2 threads once idle
# threads sleep. Both runtimes read the policy when they load, hence before pyfftw and
# before numba's first parallel kernel; a user's own setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import pyfftw  # noqa: E402  (after the wait policy)

FLAGS = {"estimate": "FFTW_ESTIMATE", "measure": "FFTW_MEASURE", "patient": "FFTW_PATIENT"}


def _cache_file():
    root = os.environ.get("ODDMEM_CACHE", os.path.join(os.path.expanduser("~"), ".cache",
                                                       "oddmem"))
    return os.path.join(root, "fftw_wisdom.pkl")


def load_cached_wisdom():
    try:
        with open(_cache_file(), "rb") as fh:
            pyfftw.import_wisdom(pickle.load(fh))
    except (OSError, EOFError, pickle.UnpicklingError, ValueError, TypeError):
        pass


def save_cached_wisdom():
    path = _cache_file()
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        tmp = f"{path}.{os.getpid()}"
        with open(tmp, "wb") as fh:
            pickle.dump(pyfftw.export_wisdom(), fh)
        os.replace(tmp, path)
    except OSError:
        pass


def forget_wisdom():
    pyfftw.forget_wisdom()


def wisdom_to_array(wisdom=None):
    """Wisdom (tuple of 3 bytes objects) as a uint8 array for an HDF5 dataset."""
    wisdom = pyfftw.export_wisdom() if wisdom is None else wisdom
    blob = pickle.dumps(wisdom)
    return np.frombuffer(blob, dtype=np.uint8).copy()


def import_wisdom_array(arr):
    pyfftw.import_wisdom(pickle.loads(np.asarray(arr, dtype=np.uint8).tobytes()))


class FieldTransforms:
    """Batched real <-> complex 2-D transforms of up to n_fields fields on an (My, Mx) grid,
    one FFTW plan per direction (the fields go through it as one batch).

    `inverse()` : spec[:n_inverse] -> real[:n_inverse] (unnormalised, destroys spec),
    `forward()` : real[:n_forward] -> spec[:n_forward]; both default to all n_fields.
    """

    def __init__(self, n_fields, my, mx, threads=1, planner="measure", n_forward=None,
                 n_inverse=None):
        self.real = pyfftw.empty_aligned((n_fields, my, mx), dtype=np.float64)
        self.spec = pyfftw.empty_aligned((n_fields, my, mx // 2 + 1), dtype=np.complex128)
        self.real[...] = 0.0
        self.spec[...] = 0.0
        self.n_forward = n_fields if n_forward is None else n_forward
        self.n_inverse = n_fields if n_inverse is None else n_inverse
        flags = (FLAGS[planner],)
        nf, ni = self.n_forward, self.n_inverse
        self._fwd = pyfftw.FFTW(self.real[:nf], self.spec[:nf], axes=(-2, -1),
                                direction="FFTW_FORWARD", flags=flags, threads=threads)
        self._inv = pyfftw.FFTW(self.spec[:ni], self.real[:ni], axes=(-2, -1),
                                direction="FFTW_BACKWARD", flags=flags, threads=threads)
        self.sites = my * mx

    def forward(self):
        self._fwd.execute()

    def inverse(self):
        self._inv.execute()
