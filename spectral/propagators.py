"""Exact integration of the linear parts over one step, and the exact Ornstein-Uhlenbeck
noise of a step (paper Eqs. 3-4 linearised; DESIGN 3.2).

For a mode obeying d_t x = -A x + N + xi, <xi xi^H> = Q delta(t - t'):
    x(t + dt) = E x + dt phi1 N + dt^2 phi2 dN/dt + noise,   E = exp(-A dt),
    noise covariance  Sigma = S - E S E^T  with  A S + S A^T = Q (stationary S),
so the harmonic equal-time statistics are exact at any dt. The 2x2 functions of
B = -A dt are evaluated in closed form for the whole grid at once: e^B by the
Cayley-Hamilton form e^t [cosh(d) I + sinh(d)/d (B - t I)] (t = tr B / 2,
d^2 = t^2 - det B), phi1(B) = (e^B - I) B^-1 and phi2(B) = (phi1(B) - I) B^-1, with their
Taylor series where |B| is small (no cancellation).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oddmem.linear import dynamical_matrix, elastic_tensor, lyapunov_2x2


@dataclass
class LinearStep:
    """Per-mode step operators on the rfft half plane.

    E, phi1, phi2: (ny, nxh, c, c) for the in-plane 2x2 (c = 2) or (ny, nxh) scalars;
    noise: lower Cholesky factor of Sigma divided by sqrt 2 (the solver draws complex
    normals with E|z|^2 = 2), zero where no noise is drawn.
    """
    E: np.ndarray
    phi1: np.ndarray
    phi2: np.ndarray
    noise: np.ndarray | None
    stationary: np.ndarray | None = None  # Cholesky / sqrt 2 of the stationary covariance


def _per_mode_dt(dt, accel):
    """Fourier acceleration (docs/spectral.md): a mode with mobility factor a(q) moves
    exactly as the plain one over a step of a(q) dt (drift, noise and nonlinear term are
    all multiplied by a), so E, phi1, phi2 and the OU noise are taken at a dt and phi1,
    phi2 carry a (the kernels multiply them by the plain dt)."""
    if accel is None:
        return dt, 1.0
    return dt * accel, accel


def inplane_step(grid, scene, dt, accel=None):
    """In-plane: A = D M(q), M_jl = C_ijkl Q_ik, non-normal with odd moduli.

    accel: per-mode mobility factors a_u (ny, nxh) or None (plain dynamics)."""
    m = scene.model
    C = elastic_tensor(m.lam, m.mu, m.K_odd, m.A_odd)
    A = scene.noise.D * dynamical_matrix(grid.q_tensor(), C)
    A[0, 0] = np.eye(2)  # q = 0 is not evolved (kept at zero); placeholder
    dt_q, a = _per_mode_dt(dt, accel)
    E, phi1, phi2 = exp_and_phi_2x2(-A * np.asarray(dt_q)[..., None, None])
    a = np.asarray(a)[..., None, None]
    phi1, phi2 = phi1 * a, phi2 * a
    noise = None
    if scene.noise.kT > 0:
        Q = 2 * scene.L * scene.noise.kT / grid.area
        S = lyapunov_2x2(A, Q * np.eye(2))   # unchanged by a: a A S + S a A^T = a Q
        sigma = S - E @ S @ np.swapaxes(E, -1, -2)
        sigma = 0.5 * (sigma + np.swapaxes(sigma, -1, -2))
        sigma[0, 0] = np.eye(2)
        noise = np.linalg.cholesky(sigma) / np.sqrt(2.0)
        noise[0, 0] = 0.0
        S[0, 0] = np.eye(2)
        stationary = np.linalg.cholesky(S) / np.sqrt(2.0)
        stationary[0, 0] = 0.0
    return LinearStep(np.ascontiguousarray(E), np.ascontiguousarray(phi1),
                      np.ascontiguousarray(phi2), noise,
                      stationary if scene.noise.kT > 0 else None)


def flexural_rate(grid, scene):
    """Bare harmonic relaxation rate r_f = D_f (kappa q^4 + sigma0 q^2) on the half plane."""
    m, q2 = scene.model, grid.q2()
    return scene.noise.D_f * (m.kappa * q2 * q2 + m.sigma0 * q2)


def inplane_rate(grid, scene):
    """Bare in-plane rate r_u = D * smallest real part of the eigenvalues of M(q): the
    slowest of the two in-plane modes at q (Nyquist lines with Q_xy = 0, as stepped)."""
    m = scene.model
    M = dynamical_matrix(grid.q_tensor(), elastic_tensor(m.lam, m.mu, m.K_odd, m.A_odd))
    t = 0.5 * (M[..., 0, 0] + M[..., 1, 1])
    det = M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
    return scene.noise.D * (t - np.sqrt(np.maximum(t * t - det, 0.0)))


def measured_flexural_rate(scene, area, ff):
    """r_f = L_f kT / (area C_ff(q)) from measured <|f_q|^2> (equal to the bare rate for
    a harmonic sheet)."""
    with np.errstate(divide="ignore"):
        return np.where(ff > 0, scene.L_f * scene.noise.kT / (area * np.where(ff > 0, ff, 1)),
                        0.0)


def measured_inplane_rate(scene, area, uu):
    """r_u = L kT / (area s_max(q)), s_max the largest eigenvalue of the measured in-plane
    covariance <u_i u_j^*>: the slowest direction at q, so that for a harmonic sheet with
    even moduli it equals the bare rate D mu q^2."""
    s_max = np.linalg.eigvalsh(0.5 * (uu + np.conj(np.swapaxes(uu, -1, -2))))[..., -1]
    with np.errstate(divide="ignore"):
        return np.where(s_max > 0, scene.L * scene.noise.kT
                        / (area * np.where(s_max > 0, s_max, 1)), 0.0)


def acceleration_factors(rate, max_factor=None, fastest=None):
    """a(q) = min(max_factor, max_q' r(q') / r(q)) over the nonzero modes (a >= 1, a = 1
    at the fastest mode); q = 0 and modes without a positive rate keep a = 1.

    fastest: the reference rate max_q' r(q') to use instead of rate's own maximum (the
    measured reference takes the bare one: the fastest modes are not renormalised, and
    a maximum over thousands of sampled spectra is biased upwards by their noise);
    a is then clipped at 1 from below."""
    rate = np.asarray(rate, float)
    live = rate > 0
    live[0, 0] = False
    a = np.ones_like(rate)
    if live.any():
        top = rate[live].max() if fastest is None else fastest
        a[live] = np.maximum(top / rate[live], 1.0)
    if max_factor is not None:
        np.minimum(a, max_factor, out=a)
    return a


def expm_2x2(B):
    """e^B for a stack of real 2x2 matrices, overflow-free for strongly stable B."""
    t = 0.5 * (B[..., 0, 0] + B[..., 1, 1])
    det = B[..., 0, 0] * B[..., 1, 1] - B[..., 0, 1] * B[..., 1, 0]
    d = np.sqrt((t * t - det).astype(complex))
    ep, em = np.exp(t + d), np.exp(t - d)
    small = np.abs(d) < 1e-3
    d_safe = np.where(small, 1.0, d)
    sinhc = np.where(small, np.exp(t) * (1 + d * d / 6 + d ** 4 / 120),
                     0.5 * (ep - em) / d_safe)
    cosh = 0.5 * (ep + em)
    I = np.eye(2)
    E = cosh[..., None, None] * I + sinhc[..., None, None] * (B - t[..., None, None] * I)
    return E.real


def _inverse_2x2(B):
    det = B[..., 0, 0] * B[..., 1, 1] - B[..., 0, 1] * B[..., 1, 0]
    inv = np.empty_like(B)
    inv[..., 0, 0], inv[..., 1, 1] = B[..., 1, 1], B[..., 0, 0]
    inv[..., 0, 1], inv[..., 1, 0] = -B[..., 0, 1], -B[..., 1, 0]
    return inv / det[..., None, None]


def exp_and_phi_2x2(B, small_norm=1.0, terms=24):
    """e^B, phi1(B) = sum B^k/(k+1)!, phi2(B) = sum B^k/(k+2)! for stacks of 2x2 B.

    |B| >= small_norm: phi1 = (e^B - I) B^-1, phi2 = (phi1 - I) B^-1 (relative rounding
    ~ 1e-16 / small_norm^2); below it, the Taylor series (truncation < 1 / 24!)."""
    E = expm_2x2(B)
    I = np.eye(2)
    norm = np.abs(B).sum(-2).max(-1)
    small = norm < small_norm
    B_safe = np.where(small[..., None, None], I, B)
    inv = _inverse_2x2(B_safe)
    phi1 = (E - I) @ inv
    phi2 = (phi1 - I) @ inv
    if small.any():
        Bs = B[small]
        s1, s2 = np.zeros_like(Bs), np.zeros_like(Bs)
        power = np.broadcast_to(I, Bs.shape).copy()
        fact = 1.0
        for k in range(terms):
            s1 += power / (fact * (k + 1))          # B^k / (k + 1)!
            s2 += power / (fact * (k + 1) * (k + 2))  # B^k / (k + 2)!
            fact *= k + 1
            power = power @ Bs
        phi1[small], phi2[small] = s1, s2
    return E, phi1, phi2


def _phi_scalar(z):
    """phi1(-z), phi2(-z) for z = a dt >= 0 (or small negative), stable near z = 0."""
    small = np.abs(z) < 1e-4
    zs = np.where(small, 1.0, z)
    phi1 = np.where(small, 1 - z / 2 + z * z / 6, -np.expm1(-zs) / zs)
    phi2 = np.where(small, 0.5 - z / 6 + z * z / 24, (np.expm1(-zs) + zs) / (zs * zs))
    return phi1, phi2


def flexural_step(grid, scene, dt, accel=None):
    """Flexural: rate D_f (kappa q^4 + sigma0 q^2) (paper Eq. 4 linearised); accel: per-mode
    mobility factors a_f (ny, nxh) or None."""
    a = flexural_rate(grid, scene)
    dt_q, factor = _per_mode_dt(dt, accel)
    z = a * dt_q
    phi1, phi2 = _phi_scalar(z)
    phi1, phi2 = phi1 * factor, phi2 * factor
    noise = None
    if scene.noise.kT > 0:
        Q = 2 * scene.L_f * scene.noise.kT / grid.area
        small = np.abs(z) < 1e-8
        a_safe = np.where(small, 1.0, a)
        sigma = np.where(small, Q * dt_q, Q * -np.expm1(-2 * z) / (2 * a_safe))
        noise = np.sqrt(np.maximum(sigma, 0.0) / 2.0)
        noise[0, 0] = 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            stationary = np.sqrt(np.where(a > 0, Q / (2 * np.where(a > 0, a, 1.0)), 0.0) / 2)
        stationary[0, 0] = 0.0
    return LinearStep(np.exp(-z), phi1, phi2, noise, stationary if noise is not None else None)


def slaved_phonon_stress(grid, lam, mu, K_odd=0.0, A_odd=0.0):
    """Stress of the in-plane modes the grid cannot hold, slaved quasi-statically.

    The solver's u lives on the flexural band (|k_x| < pi/h_x, |k_y| < pi/h_y, Nyquist
    lines held harmonic), but s = (1/2) grad f grad f reaches twice as far. In the
    continuum the phonons at those k relax s almost at once (they are the fastest in-plane
    modes, rate ~ D C k^2); without them its components there act on f unscreened, which
    stiffens C_ff at q >~ pi/(4h) (docs/spectral.md, "Slaved phonons"). Setting
    d_i sigma_ij = 0 at each such k: u = i M^-1 (k . C : s), M_jl = k_i C_ijkl k_k, and the
    extra stress C : sym(i k u) = -C : sym(k (x) M^-1 (k . C : s)) is real and even in k.

    Returns (S, out): S (My, Mxh, 4, 3) real maps (s11, s12, s22) -> (t11, t12, t21, t22)
    on the padded rfft half plane, zero inside the band; out (My, Mxh) bool.
    """
    my, mxh = grid.my, grid.mx // 2 + 1
    kx = 2 * np.pi * np.fft.rfftfreq(grid.mx, d=grid.nx * grid.hx / grid.mx)
    ky = 2 * np.pi * np.fft.fftfreq(my, d=grid.ny * grid.hy / my)
    rows = np.arange(my)
    in_rows = (rows < grid.ny // 2) | (rows > my - grid.ny // 2)  # fill_gradients' band
    out = ~(in_rows[:, None] & (np.arange(mxh) < grid.nx // 2)[None, :])
    KX, KY = np.meshgrid(kx, ky)
    k = np.stack([KX, KY], -1)[out]                              # (n_out, 2)
    C = elastic_tensor(lam, mu, K_odd, A_odd)
    M = np.einsum("ni,ijkl,nk->njl", k, C, k)
    basis = np.zeros((3, 2, 2))                                   # s11, s12 (= s21), s22
    basis[0, 0, 0] = basis[2, 1, 1] = 1.0
    basis[1, 0, 1] = basis[1, 1, 0] = 1.0
    kCs = np.einsum("ni,ijkl,bkl->njb", k, C, basis)              # (n_out, 2, 3)
    w = np.linalg.solve(M, kCs)                                   # M^-1 (k . C : s)
    strain = -0.5 * (np.einsum("nk,nlb->nklb", k, w) + np.einsum("nl,nkb->nklb", k, w))
    stress = np.einsum("ijkl,nklb->nijb", C, strain).reshape(-1, 4, 3)
    S = np.zeros((my, mxh, 4, 3))
    S[out] = stress
    return S, out
