"""The periodic grid of the spectral solver: wavevectors in rfft layout, Nyquist lines,
and the padded grid used to dealias the nonlinear terms.

State arrays hold paper-normalised amplitudes `x_q = (1/N) sum_r x(r) exp(-i q.r)`
(DESIGN 3.3) in numpy's rfft2 layout (ny, nx//2 + 1).

Nyquist lines (kx = nx/2 or ky = ny/2) carry cos(pi r/h) patterns whose first derivative
vanishes on the grid while the second does not. They therefore evolve with the linear
operator built from Q_ik = q_i q_k with Q_xy = 0 (see `q_tensor`) and are left out of the
nonlinear terms.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PADDING = {"2x": 2.0, "3/2": 1.5, "none": 1.0}


def padded_size(n, dealias):
    """Transform size for a dealiasing rule: 2x is exact for the cubic FvK term,
    3/2 for its quadratic part only, none aliases both."""
    m = int(np.ceil(n * PADDING[dealias]))
    return m + (m % 2)


@dataclass
class Grid:
    nx: int
    ny: int
    hx: float          # grid steps: box L_x = nx hx, L_y = ny hy
    hy: float
    dealias: str = "2x"

    def __post_init__(self):
        self.nxh = self.nx // 2 + 1
        self.area = self.nx * self.hx * self.ny * self.hy
        self.qx_full = 2 * np.pi * np.fft.fftfreq(self.nx, d=self.hx)  # store order
        self.qy_full = 2 * np.pi * np.fft.fftfreq(self.ny, d=self.hy)
        self.kx = 2 * np.pi * np.fft.rfftfreq(self.nx, d=self.hx)       # rfft columns (>= 0)
        self.ky = self.qy_full.copy()
        self.nyquist_x = np.arange(self.nxh) == self.nx // 2
        self.nyquist_y = np.arange(self.ny) == self.ny // 2
        self.mx = padded_size(self.nx, self.dealias)
        self.my = padded_size(self.ny, self.dealias)

    @property
    def shape_half(self):
        return (self.ny, self.nxh)

    def q2(self):
        """|q|^2 on the rfft half plane (full values on Nyquist lines)."""
        return self.ky[:, None] ** 2 + self.kx[None, :] ** 2

    def derivative_wavenumbers(self):
        """kx, ky for first derivatives: zero on Nyquist lines."""
        return np.where(self.nyquist_x, 0.0, self.kx), np.where(self.nyquist_y, 0.0, self.ky)

    def padded_wavenumbers(self):
        """kx (Mx/2 + 1,), ky (My,) of the padded grid in rfft layout (same box)."""
        kx = 2 * np.pi * np.fft.rfftfreq(self.mx, d=self.nx * self.hx / self.mx)
        ky = 2 * np.pi * np.fft.fftfreq(self.my, d=self.ny * self.hy / self.my)
        return kx, ky

    def q_tensor(self):
        """Q_ik = q_i q_k on the half plane, with Q_xy = 0 on Nyquist lines."""
        kx, ky = np.meshgrid(self.kx, self.ky)
        Q = np.empty(kx.shape + (2, 2))
        Q[..., 0, 0], Q[..., 1, 1] = kx * kx, ky * ky
        dx, dy = self.derivative_wavenumbers()
        Q[..., 0, 1] = Q[..., 1, 0] = dy[:, None] * dx[None, :]
        return Q

    def half_weights(self):
        """Multiplicity of each half-plane entry in the full spectrum (Parseval sums)."""
        w = np.full(self.shape_half, 2.0)
        w[:, 0] = 1.0
        if self.nx % 2 == 0:
            w[:, -1] = 1.0
        return w

    def full_from_half(self, half, conjugate):
        """Expand an rfft-layout array (ny, nxh, ...) to the full (ny, nx, ...) fftfreq
        layout using X(-q) = X(q) (ff) or X(-q) = conj X(q) (uu)."""
        full = np.empty((self.ny, self.nx) + half.shape[2:], dtype=half.dtype)
        full[:, : self.nxh] = half
        mirror_cols = np.arange(self.nxh, self.nx)
        src_cols = self.nx - mirror_cols
        src_rows = (-np.arange(self.ny)) % self.ny
        mirrored = half[src_rows][:, src_cols]
        full[:, self.nxh:] = np.conj(mirrored) if conjugate else mirrored
        return full
