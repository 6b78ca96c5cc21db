"""Exponential in-plane step of the mesh ([mesh] inplane = "exponential").

The reference sheet is a Bravais lattice, so the lattice DFT of DESIGN 3.3 diagonalises
its harmonic in-plane drift: per wavevector q, u_q' = A(q) u_q with A(q) = -D H_xy(q)
(H the lattice symbol of `mesh.precondition.lattice_symbols`; odd moduli make A
non-normal, with eigenvalues -D (Re +- i K_odd-like) q^2 that oscillate). The step

    u_{n+1} = u_n + dt D Phi1(dt A) F_u(u_n) + xi_n,    Phi1(z) = (e^z - 1) / z,
    <xi_q xi_q^+> = Q(q) = int_0^dt e^{sA} (2 kT L N) e^{sA^+} ds = C - E C E^+,

E = e^{dt A}, C the stationary (Lyapunov) covariance A C + C A^+ + 2 kT L N = 0 (N
vertices, unnormalised DFT), is exact for the linear in-plane part at any dt: the
harmonic sheet's u_q evolves as e^{t A} and samples C (DESIGN 3.2) exactly. The
nonlinear remainder F_u - (-H u) stays explicit (Phi1 damps it). The flexural field,
the q = 0 / box motion (Phi1(0) = 1, Euler noise 2 kT L dt), the barostat (x, y of the
result times s'/s; A is that of the reference box) are those of the plain step.

Q(q) comes from Van Loan's block exponential (no cancellation when dt |A| << 1); the
noise is B(q) R_q with B B^+ = Q / N and R a real white field (unit variance), B(-q) =
conj B(q) (Cholesky of conj Q), so the increments are real. A real 2 x 2 symbol G(q)
acts on the packed field Z = X + i Y of two real fields as
    G Z = alpha(q) Z(q) + beta(q) conj Z(-q),
    alpha = (G11 + G22 + i (G21 - G12)) / 2,   beta = (G11 - G22 + i (G21 + G12)) / 2,
so one complex transform carries x and y, as in `mesh.precondition`.
"""
from __future__ import annotations

import numpy as np
import pyfftw
from numba import njit
from scipy.linalg import expm

from .precondition import U_FORCE, U_NOISE, wavevector_grid
from .probe import force_constants, static_solver, symbols

# force-constant probe amplitude: central differences at h and 2 h, Richardson-combined
# (truncation O(h^4), rounding ~1e-15 / h relative): the symbol, hence the step's
# linear part, is exact to ~1e-12 (mesh.precondition's h = 1e-6 gives ~1e-10)
PROBE_AMPLITUDE = 1e-3


def accurate_lattice_symbols(scene):
    """H(q) (n_y, n_x, 3, 3) on the scene's wavevectors, as
    `mesh.precondition.lattice_symbols` but Richardson-extrapolated in the probe
    amplitude: (4 H(h) - H(2 h)) / 3."""
    nx, ny = scene.domain.n
    QX, QY = wavevector_grid(nx, ny)
    probe = static_solver(scene, n=(8, 8))
    H1, H2 = (symbols(*force_constants(probe, amplitude=h), QX, QY)
              for h in (PROBE_AMPLITUDE, 2 * PROBE_AMPLITUDE))
    return (4.0 * H1 - H2) / 3.0


def partner_index(nx, ny):
    """(iy', ix') flat index (n_y n_x,) of -q for every lattice DFT index (mod the
    reciprocal lattice): (-iy, -ix), except on the column qx = -pi, where -q is
    (n_y / 2 - iy, ix) ((pi, -qy) - b_1, b_1 = 2 pi (1, -1 / sqrt 3))."""
    iy, ix = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    py, px = (-iy) % ny, (-ix) % nx
    nyq = 2 * ix == nx
    py[nyq] = (ny // 2 - iy[nyq]) % ny
    px[nyq] = ix[nyq]
    return (py * nx + px).ravel()


def phi1(Z):
    """Phi1(Z) = Z^-1 (e^Z - 1) of a square matrix (also at Z = 0): the top right block
    of exp([[Z, 1], [0, 0]])."""
    n = Z.shape[0]
    M = np.zeros((2 * n, 2 * n), complex)
    M[:n, :n], M[:n, n:] = Z, np.eye(n)
    return expm(M)[:n, n:]


def van_loan_noise(A, diffusion, dt):
    """Q = int_0^dt e^{sA} diffusion e^{sA^+} ds (Van Loan 1978): with
    exp(dt [[-A, diffusion], [0, A^+]]) = [[., F12], [0, F22]], Q = F22^+ F12."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n), complex)
    M[:n, :n], M[:n, n:], M[n:, n:] = -A, diffusion, A.conj().T
    F = expm(dt * M)
    Q = F[n:, n:].conj().T @ F[:n, n:]
    return 0.5 * (Q + Q.conj().T)


def packed_symbol(G):
    """(alpha, beta) of real 2 x 2 symbols G (..., 2, 2) acting on Z = X + i Y."""
    alpha = 0.5 * (G[..., 0, 0] + G[..., 1, 1] + 1j * (G[..., 1, 0] - G[..., 0, 1]))
    beta = 0.5 * (G[..., 0, 0] - G[..., 1, 1] + 1j * (G[..., 1, 0] + G[..., 0, 1]))
    return alpha, beta


def inplane_symbols(H, dt, D, kT, L):
    """(G, B) (n_y, n_x, 2, 2): the drift G = dt D Phi1(-dt D H_xy) and the noise factor
    B (B B^+ = Q / N, lower Cholesky) of every lattice mode; q = 0: G = dt D, B =
    sqrt(2 kT L dt)."""
    ny, nx = H.shape[:2]
    n = nx * ny
    G = np.zeros((ny, nx, 2, 2), complex)
    B = np.zeros((ny, nx, 2, 2), complex)
    diffusion = 2.0 * kT * L * n * np.eye(2)
    for iy in range(ny):
        for ix in range(nx):
            A = -D * H[iy, ix, :2, :2]
            if (iy, ix) == (0, 0):
                A = np.zeros((2, 2))  # translation: H(0) is zero up to rounding
            G[iy, ix] = dt * D * phi1(dt * A)
            if kT > 0.0:
                B[iy, ix] = np.linalg.cholesky(van_loan_noise(A, diffusion, dt) / n)
    return G, B


@njit(cache=True, error_model="numpy")
def apply_packed(buf, row, alpha, beta, partner, scratch):
    """buf[row] <- alpha Z + beta conj Z(-q), Z = buf[row] (flat views; scratch (N,))."""
    z = buf[row].reshape(scratch.size)
    scratch[:] = z
    for i in range(z.size):
        z[i] = alpha[i] * scratch[i] + beta[i] * np.conj(scratch[partner[i]])


class InplanePropagator:
    """The exponential in-plane step's transforms on the buffer of
    `mesh.timestep.accelerated_forces` (4, n_y, n_x): buf[U_FORCE] = F_x + i F_y ->
    G F, buf[U_NOISE] = R_x + i R_y -> B R (the in-plane increments, in real space);
    the flexural rows are left alone. Pre-planned FFTW_ESTIMATE transforms on one
    thread of the two in-plane rows (bitwise the same in every process: resume)."""

    def __init__(self, scene, H=None):
        nx, ny = scene.domain.n
        nz = scene.noise
        H = accurate_lattice_symbols(scene) if H is None else H
        self.nx, self.ny = nx, ny
        self.buf = pyfftw.empty_aligned((4, ny, nx), dtype=complex)
        self.buf[...] = 0.0
        inplane = self.buf[:2]
        kw = dict(flags=("FFTW_ESTIMATE",), threads=1)
        self._rows = pyfftw.FFTW(inplane, inplane, axes=(2,), **kw)
        self._cols = pyfftw.FFTW(inplane, inplane, axes=(1,), **kw)
        self._cols_inv = pyfftw.FFTW(inplane, inplane, axes=(1,),
                                     direction="FFTW_BACKWARD", **kw)
        self._rows_inv = pyfftw.FFTW(inplane, inplane, axes=(2,),
                                     direction="FFTW_BACKWARD", **kw)
        QX, _ = wavevector_grid(nx, ny)
        odd_rows = (np.arange(ny) % 2)[:, None]
        self.phase = np.exp(-0.5j * QX * odd_rows)
        self.phase_inv = self.phase.conj()
        self.partner = partner_index(nx, ny)
        self.scratch = np.zeros(nx * ny, complex)
        self.G, self.B = inplane_symbols(H, scene.run.dt, nz.D, nz.kT, scene.L)
        norm = 1.0 / (nx * ny)  # the unnormalised inverse
        self.alpha_f, self.beta_f = (np.ascontiguousarray(c.ravel() * norm)
                                     for c in packed_symbol(self.G))
        self.alpha_r, self.beta_r = (np.ascontiguousarray(c.ravel() * norm)
                                     for c in packed_symbol(self.B))

    def apply(self):
        """buf[U_FORCE] <- G F, buf[U_NOISE] <- B R, in place (no allocation)."""
        inplane = self.buf[:2]
        self._rows.execute()
        np.multiply(inplane, self.phase, out=inplane)
        self._cols.execute()
        apply_packed(self.buf, U_FORCE, self.alpha_f, self.beta_f, self.partner,
                     self.scratch)
        apply_packed(self.buf, U_NOISE, self.alpha_r, self.beta_r, self.partner,
                     self.scratch)
        self._cols_inv.execute()
        np.multiply(inplane, self.phase_inv, out=inplane)
        self._rows_inv.execute()


def exponential_dt_limit(H, D_f):
    """Largest dt of the exponential step's linear stability about the flat sheet: the
    in-plane part is exact (no limit), the flexural one explicit, dt D_f H_zz(q) < 2."""
    flex = H[..., 2, 2].real.ravel()[1:]
    return 0.0 if flex.min() <= 0 else float(np.min(2.0 / (D_f * flex)))
