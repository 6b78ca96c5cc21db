"""Exact DFT on the triangular lattice (DESIGN 3.3).

f_q = (1/N) sum_r f(r) exp(-i q . r) over the reference sites r = (i + (j mod 2)/2,
j sqrt3/2): an FFT along each row, the phase exp(-i q_x (j mod 2)/2) with the signed row
frequency q_x, an FFT along the columns. qx, qy in numpy fftfreq order.
"""
from __future__ import annotations

import numpy as np

from .lattice import ROW_HEIGHT


class TriangularDFT:
    def __init__(self, nx, ny):
        self.nx, self.ny = nx, ny
        self.qx = 2 * np.pi * np.fft.fftfreq(nx, d=1.0)
        self.qy = 2 * np.pi * np.fft.fftfreq(ny, d=ROW_HEIGHT)
        odd_rows = (np.arange(ny) % 2)[:, None]
        self.row_phase = np.exp(-0.5j * self.qx[None, :] * odd_rows)

    def __call__(self, values):
        """(ny, nx) complex f_q of per-vertex values (N,) in vertex order v = j nx + i."""
        a = np.fft.fft(np.asarray(values, float).reshape(self.ny, self.nx), axis=1)
        a *= self.row_phase
        return np.fft.fft(a, axis=0) / (self.nx * self.ny)

    def naive(self, values, ref):
        """Direct sum over sites (tests only)."""
        qx, qy = np.meshgrid(self.qx, self.qy)
        phase = np.exp(-1j * (qx[..., None] * ref[:, 0] + qy[..., None] * ref[:, 1]))
        return phase @ np.asarray(values, float) / len(values)
