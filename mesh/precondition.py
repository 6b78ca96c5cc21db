"""Fourier acceleration of the mesh dynamics (Batrouni et al. 1985).

The reference sheet is a Bravais lattice, so the lattice DFT F of DESIGN 3.3 (FFT along
rows, phase exp(-i q_x (j mod 2) / 2) with the signed row frequency, FFT along columns)
diagonalises its harmonic dynamical matrix H(q) (`mesh.probe.symbols`). With a mobility
factor a(q) >= 1 per wavevector, a(q) = a(-q),

    P = F^-1 diag(a(q)) F

is real, symmetric and positive on the vertex displacements, and P^(1/2) =
F^-1 diag(sqrt a(q)) F. The accelerated BAOAB-limit step is

    x_{n+1} = x_n + dt Gamma P F(x_n) + sqrt(kT dt L / 2) (P^(1/2) R_n + P^(1/2) R_{n+1}),

Gamma = diag(D, D, D_f); z uses a_f, x and y a_u. For even moduli any symmetric positive
mobility leaves the Boltzmann distribution stationary; for the harmonic sheet every mode
keeps its own equal-time covariance (its Lyapunov equation scales by a(q)).

Factors (the shared `[acceleration]` contract, docs/DESIGN.md 4.1): the bare rates are
r_f(q) = D_f H_zz(q) (the lattice bending symbol) and r_u(q) = D min Re eig H_xy(q) (the
lattice in-plane dynamical matrix), and a(q) = min(max_factor, max_q' r(q') / r(q)) over
q != 0, a(0) = 1 (translations and the box keep their dynamics).
"""
from __future__ import annotations

import numpy as np
import pyfftw

from .lattice import ROW_HEIGHT
from .probe import AREA_PER_VERTEX, force_constants, static_solver, symbols

U_FORCE, U_NOISE, F_FORCE, F_NOISE = range(4)  # rows of the transform buffer


def wavevector_grid(nx, ny):
    """(QX, QY) (n_y, n_x): the lattice DFT's wavevectors (fftfreq order, signed qx)."""
    qx = 2 * np.pi * np.fft.fftfreq(nx, d=1.0)
    qy = 2 * np.pi * np.fft.fftfreq(ny, d=ROW_HEIGHT)
    return np.meshgrid(qx, qy)


def lattice_symbols(scene):
    """H(q) (n_y, n_x, 3, 3) of the scene's flat sheet on its own wavevectors: force
    constants of an 8 x 8 probe sheet at T = 0 (range-2 stencil), summed with phases."""
    nx, ny = scene.domain.n
    QX, QY = wavevector_grid(nx, ny)
    return symbols(*force_constants(static_solver(scene, n=(8, 8))), QX, QY)


def bare_rates(H, D, D_f):
    """(r_u, r_f) (n_y, n_x): the slowest in-plane and the flexural harmonic relaxation
    rate of every lattice mode; q = 0 set to 0."""
    r_u = D * np.linalg.eigvals(H[..., :2, :2]).real.min(axis=-1)
    r_f = D_f * H[..., 2, 2].real
    r_u[0, 0] = r_f[0, 0] = 0.0
    return r_u, r_f


def mobility_factor(rate, max_factor=None):
    """a(q) = min(max_factor, max r / r(q)) on the modes q != 0 ([0, 0]), a(0) = 1."""
    r = np.asarray(rate, float)
    modes = r.ravel()[1:]
    if modes.min() <= 0.0:
        raise ValueError("a mode with a non-positive relaxation rate cannot be accelerated")
    a = np.ones_like(r)
    a.ravel()[1:] = modes.max() / modes
    if max_factor is not None:
        np.minimum(a, max_factor, out=a)
    return a


def factors_of_scene(scene, H=None):
    """(a_u, a_f) (n_y, n_x) of the scene's `[acceleration]` table from the bare lattice
    rates (ones where a field is not accelerated)."""
    acc = scene.acceleration
    H = lattice_symbols(scene) if H is None else H
    r_u, r_f = bare_rates(H, scene.noise.D, scene.noise.D_f)
    a_u = mobility_factor(r_u, acc.max_factor) if acc.inplane else np.ones_like(r_u)
    a_f = mobility_factor(r_f, acc.max_factor) if acc.flexural else np.ones_like(r_f)
    return a_u, a_f


MEASURED_WINDOWS = 8  # reference = "measured": factor updates during equilibration


class MeasuredFactors:
    """`[acceleration] reference = "measured"`: a(q) from the spectra of the run's own
    equilibration, frozen at its end (the renormalised modes are stiffer than the bare
    ones, kappa^R(q) >> kappa below q_th, and bare factors make them unstable).

    Rates r_f(q) = L_f kT / (area C_ff(q)), r_u(q) = L kT / (area c_max(q)) with c_max the
    largest eigenvalue of the Hermitian part of C_uu(q) (the slowest in-plane mode, as
    r_u is the smallest rate of M(q) in the bare reference); for the harmonic sheet these
    are the bare rates / a0. a(q) = min(a_bare(q), max(1, r_top / r(q))) with r_top the
    fastest bare rate / a0: the zone-boundary modes are harmonic and relax within a
    window, while a slow mode that has not relaxed yet looks fast (its C is small). The
    bound a_bare: the instantaneous stiffness of a mode is never below the bare one
    (measured, docs/validation/acceleration_mesh.md: the anharmonic in-plane spectrum is
    softer than the bare one, mu^R < mu, but the step's u-u stiffness is the bare mu, and
    a_u above a_bare is unstable), so measured factors only ever lower the bare ones.

    The equilibration starts plain (a = 1) and is cut into MEASURED_WINDOWS windows; at
    the end of each, the factors are recomputed from that window's spectra (sampled
    every [run] sample_every steps), so a grows window by window as the slow modes
    relax; the last window's factors are frozen. The window sums and the factors are
    part of the checkpoint (bitwise resume)."""

    def __init__(self, scene, H):
        acc, nz, r = scene.acceleration, scene.noise, scene.run
        r_u, r_f = bare_rates(H, nz.D, nz.D_f)
        self.top_u, self.top_f = r_u.max() / AREA_PER_VERTEX, r_f.max() / AREA_PER_VERTEX
        self.bare_u, self.bare_f = factors_of_scene(scene, H)
        self.inplane, self.flexural = acc.inplane, acc.flexural
        self.kT, self.L, self.L_f = nz.kT, scene.L, scene.L_f
        nx, ny = scene.domain.n
        self.area = nx * ny * AREA_PER_VERTEX
        self.every, self.end = r.sample_every, r.equilibrate
        self.window = max(1, r.equilibrate // MEASURED_WINDOWS)
        self.ff = np.zeros((ny, nx))
        self.uu = np.zeros((ny, nx, 2, 2), complex)
        self.count = 0

    def wants_sample(self, step):
        return step <= self.end and step % self.every == 0

    def window_ends(self, step):
        """Window ends: every `window` steps, the last window absorbing the remainder of
        `equilibrate` (a remainder window alone holds few or no samples: empty spectra
        froze a = 1, one sample froze its noise; docs/validation/acceleration_mesh.md 6)."""
        return step == self.end or (step % self.window == 0
                                    and step <= self.end - self.window)

    def add(self, fq, uq):
        """One sample: fq (n_y, n_x), uq (n_y, n_x, 2) of the lattice DFT."""
        self.ff += (fq * fq.conj()).real
        self.uu += uq[..., :, None] * uq[..., None, :].conj()
        self.count += 1

    def factors(self):
        """(a_u, a_f) from the window's spectra; the window is emptied."""
        one = np.ones(self.ff.shape)
        a_u, a_f = one, one.copy()
        if self.count:
            c_ff = self.ff / self.count
            herm = self.uu / self.count
            c_uu = np.linalg.eigvalsh(0.5 * (herm + np.conj(np.swapaxes(herm, -1, -2))))
            if self.flexural:
                a_f = self._factor(self.top_f, self.L_f * self.kT / self.area, c_ff,
                                   self.bare_f)
            if self.inplane:
                a_u = self._factor(self.top_u, self.L * self.kT / self.area,
                                   c_uu[..., -1], self.bare_u)
        self.ff[...] = 0.0
        self.uu[...] = 0.0
        self.count = 0
        return a_u, a_f

    @staticmethod
    def _factor(top, scale, c, bare):
        a = np.ones(c.shape)
        ok = c > 0
        a[ok] = top * c[ok] / scale  # r_top / r(q), r(q) = scale / c(q)
        np.maximum(a, 1.0, out=a)
        np.minimum(a, bare, out=a)  # bare carries the max_factor cap and a(0) = 1
        return a

    def state(self):
        return ({"acceleration_window_ff": self.ff.copy(),
                 "acceleration_window_uu": self.uu.copy()},
                {"acceleration_window_count": int(self.count)})

    def set_state(self, arrays, attrs):
        self.ff[...] = arrays["acceleration_window_ff"]
        self.uu[...] = arrays["acceleration_window_uu"]
        self.count = int(attrs["acceleration_window_count"])


def accelerated_dt_limit(H, a_u, a_f, D, D_f):
    """Largest dt for which x <- x + dt Gamma P F is linearly stable about the flat sheet:
    |1 - dt a D lambda| < 1 for every eigenvalue lambda of H_xy(q) and
    dt a_f D_f H_zz(q) < 2 on every q != 0; 0 if some mode has Re lambda <= 0."""
    lam = np.linalg.eigvals(H[..., :2, :2]).reshape(-1, 2)[1:]
    flex = H[..., 2, 2].real.ravel()[1:]
    au, af = a_u.ravel()[1:, None], a_f.ravel()[1:]
    if lam.real.min() <= 0 or flex.min() <= 0:
        return 0.0
    return min(np.min(2 * lam.real / (au * D * np.abs(lam) ** 2)),
               np.min(2.0 / (af * D_f * flex)))


class LatticePreconditioner:
    """P and P^(1/2) on (n_y, n_x) vertex fields by pre-planned in-place pyfftw
    transforms of one aligned complex buffer `buf` (4, n_y, n_x):
        buf[U_FORCE] = F_x + i F_y   -> P_u F    (a_u)
        buf[U_NOISE] = R_x + i R_y   -> P_u^(1/2) R
        buf[F_FORCE] = F_z           -> P_f F_z  (a_f)
        buf[F_NOISE] = R_z           -> P_f^(1/2) R_z
    (P is real, so it acts on x + i y component-wise). FFTW_ESTIMATE and one thread:
    the same plan, hence bitwise the same result, in every process (resume)."""

    def __init__(self, a_u, a_f):
        self.ny, self.nx = ny, nx = a_u.shape
        self.buf = pyfftw.empty_aligned((4, ny, nx), dtype=complex)
        self.buf[...] = 0.0
        kw = dict(flags=("FFTW_ESTIMATE",), threads=1)
        self._rows = pyfftw.FFTW(self.buf, self.buf, axes=(2,), direction="FFTW_FORWARD",
                                 **kw)
        self._cols = pyfftw.FFTW(self.buf, self.buf, axes=(1,), direction="FFTW_FORWARD",
                                 **kw)
        self._cols_inv = pyfftw.FFTW(self.buf, self.buf, axes=(1,),
                                     direction="FFTW_BACKWARD", **kw)
        self._rows_inv = pyfftw.FFTW(self.buf, self.buf, axes=(2,),
                                     direction="FFTW_BACKWARD", **kw)
        QX, _ = wavevector_grid(nx, ny)
        odd_rows = (np.arange(ny) % 2)[:, None]
        self.phase = np.exp(-0.5j * QX * odd_rows)
        self.phase_inv = self.phase.conj()
        self.set_factors(a_u, a_f)

    def set_factors(self, a_u, a_f):
        """New a_u, a_f (n_y, n_x); the 1 / N of the unnormalised inverse folded in."""
        self.a_u, self.a_f = np.array(a_u, float), np.array(a_f, float)
        norm = 1.0 / (self.nx * self.ny)
        self.mult = np.stack([self.a_u, np.sqrt(self.a_u), self.a_f,
                              np.sqrt(self.a_f)]) * norm

    def apply(self):
        """buf <- the four preconditioned fields, in place (no allocation)."""
        self._rows.execute()
        np.multiply(self.buf, self.phase, out=self.buf)
        self._cols.execute()
        np.multiply(self.buf, self.mult, out=self.buf)
        self._cols_inv.execute()
        np.multiply(self.buf, self.phase_inv, out=self.buf)
        self._rows_inv.execute()

    def matvec(self, values, field="f", power=1.0):
        """P^power values (power 1 or 1/2) for one real vertex field (N,), by the step's
        own transforms (tests, set-up): field "f" uses a_f, "u" a_u."""
        row = {("u", 1.0): U_FORCE, ("u", 0.5): U_NOISE, ("f", 1.0): F_FORCE,
               ("f", 0.5): F_NOISE}[(field, float(power))]
        self.buf[...] = 0.0
        self.buf[row] = np.asarray(values, float).reshape(self.ny, self.nx)
        self.apply()
        return self.buf[row].real.ravel().copy()
