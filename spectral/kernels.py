"""Fused pointwise work between the transforms (numba, no allocation).

One evaluation of the nonlinear terms (paper Eqs. 2-4) does 4 d_c + 6 real transforms
(4 d_c + 7 with A_odd), the fewest that keep the cubic term exactly dealiased on the 2x
grid (docs/spectral.md, "Nonlinear terms"), and five passes (`nonlinear_passes`):

1. `fill_slopes`: i k f^a zero-padded into G.spec (2 d_c, My, Mxh); inverse (2 d_c);
2. `membrane_strain`: s_kl = d_k f.d_l f / 2 on the padded grid into S.real; forward (3);
3. `stress_spectrum`: in Fourier space the whole stress, C : (sym(i k u) + s + eps0 I)
   inside the band, C : s plus the slaved phonons' stress outside it, and the in-plane
   term N_u = D i k . (C : s) (Eq. 3) with no transform of its own; inverse (3, or 4
   with A_odd: the stress is not symmetric);
4. `flexural_flux`: F_i^a = sigma_ij d_j f^a in place of the slopes (divergence on the
   first index, Eq. 4); forward (2 d_c);
5. `flexural_rhs`: N_f^a = D_f i k_i F_i^a truncated to the unpadded grid.

Per step, outside the nonlinear terms (`linear_passes`, spectral.timestep): the linear
stage `E x + dt phi1 N + chol z` of both fields in one sweep, each row drawing its own
counter-based normals z just before it uses them (`noise_row`; no separate noise pass),
and the ETD2 corrector `x += dt phi2 (N(a) - N(x))`.

Each pass exists twice, parallel over rows (prange, for [run] threads > 1) and serial
(no thread start-up per call on one thread), from one source: the same arithmetic in
the same order, so the two give bitwise-identical results.
"""
from __future__ import annotations

import functools
from typing import Callable, NamedTuple

import numba as nb
import numpy as np

from oddmem.counter_noise import normal_at, normals_into

# error_model "numpy": a division is IEEE (no ZeroDivisionError branch), so loops with a
# division vectorise (the slaved stress's 1 / k^2); no kernel divides by zero on purpose.
_opts = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")


@nb.njit(inline="always", **_opts)
def stress(E11, E12, E22, lam, mu, K, A, odd):
    """sigma_ij = C_ijkl u_kl (paper Eq. 1) for a symmetric strain; real or complex.

    Returns (s11, s12, s21, s22); the A_odd part -A eps_ij tr u is antisymmetric.
    """
    tr = E11 + E22
    s11 = lam * tr + 2 * mu * E11
    s22 = lam * tr + 2 * mu * E22
    s12 = 2 * mu * E12
    s21 = s12
    if odd:
        dev = K * (E22 - E11)
        s11 = s11 + 2 * K * E12
        s22 = s22 - 2 * K * E12
        s12 = s12 + dev - A * tr
        s21 = s21 + dev + A * tr
    return s11, s12, s21, s22


@nb.njit(inline="always", **_opts)
def source_row(my, My, ny):
    """Row of the unpadded grid held by padded row my; -1 for padding and the Nyquist
    row (the band of the nonlinear terms: |ky| < ny/2, |kx| < nx/2)."""
    half = ny // 2
    if my < half:
        return my
    if my > My - half:
        return my - My + ny
    return -1


@nb.njit(inline="always", **_opts)
def _store_stress(spec, my, mx, t11, t12, t21, t22):
    n = spec.shape[0]
    spec[0, my, mx] = t11
    spec[1, my, mx] = t12
    if n == 4:
        spec[2, my, mx] = t21
    spec[n - 1, my, mx] = t22


@nb.njit(inline="always", **_opts)
def _band_stress(spec, u, kx, ky, lam, mu, K, A, odd, scale, D, nl_u, my, mx, sy):
    """One in-band k: sigma = C : (sym(i k u) + s) and N_u = D i k . (C : s)."""
    a, b, c = spec[0, my, mx], spec[1, my, mx], spec[2, my, mx]
    r11, r12, r22 = scale * a.real, scale * b.real, scale * c.real
    i11, i12, i22 = scale * a.imag, scale * b.imag, scale * c.imag
    p11, p12, p21, p22 = stress(r11, r12, r22, lam, mu, K, A, odd)
    q11, q12, q21, q22 = stress(i11, i12, i22, lam, mu, K, A, odd)
    nl_u[0, sy, mx] = D * complex(-(kx * q11 + ky * q21), kx * p11 + ky * p21)
    nl_u[1, sy, mx] = D * complex(-(kx * q12 + ky * q22), kx * p12 + ky * p22)
    u1, u2 = u[0, sy, mx], u[1, sy, mx]  # e = sym(i k u): Re e = -sym(k Im u) etc.
    e12r = -0.5 * (ky * u1.imag + kx * u2.imag)
    e12i = 0.5 * (ky * u1.real + kx * u2.real)
    p11, p12, p21, p22 = stress(r11 - kx * u1.imag, r12 + e12r, r22 - ky * u2.imag, lam,
                                mu, K, A, odd)
    q11, q12, q21, q22 = stress(i11 + kx * u1.real, i12 + e12i, i22 + ky * u2.real, lam,
                                mu, K, A, odd)
    _store_stress(spec, my, mx, complex(p11, q11), complex(p12, q12), complex(p21, q21),
                  complex(p22, q22))


@nb.njit(inline="always", **_opts)
def slaved_phonon_map(kx, ky, lam, mu, K, A, odd):
    """The per-k factors of the slaved phonons' stress (docs/spectral.md, "Slaved
    phonons"): d_i sigma_ij = 0 gives u = i M^-1 v with v_j = k_i t_ij for the stress
    t = C : s, M_jl = k_i C_ijkl k_k, and the stress C : sym(i k u) = -(w_1 a + w_2 b),
    w = M^-1 v, with a = C : sym(k e_1), b = C : sym(k e_2) (M_jl = k_i of those).
    Returns a (4), b (4) and M^-1 (4: n11, n12, n21, n22), shared by the real and the
    imaginary part of s."""
    a11, a12, a21, a22 = stress(kx, 0.5 * ky, 0.0, lam, mu, K, A, odd)  # C : sym(k e_1)
    b11, b12, b21, b22 = stress(0.0, 0.5 * kx, ky, lam, mu, K, A, odd)  # C : sym(k e_2)
    m11, m21 = kx * a11 + ky * a21, kx * a12 + ky * a22
    m12, m22 = kx * b11 + ky * b21, kx * b12 + ky * b22
    r = 1.0 / (m11 * m22 - m12 * m21)
    return (a11, a12, a21, a22, b11, b12, b21, b22, r * m22, -r * m12, -r * m21,
            r * m11)


@nb.njit(inline="always", **_opts)
def add_slaved_stress(kx, ky, t11, t12, t21, t22, a11, a12, a21, a22, b11, b12, b21, b22,
                      n11, n12, n21, n22):
    """t + the stress of the phonons slaved to t (`slaved_phonon_map`'s factors a, b and
    n = M^-1), for one real part: real arithmetic."""
    v1, v2 = kx * t11 + ky * t21, kx * t12 + ky * t22
    w1, w2 = n11 * v1 + n12 * v2, n21 * v1 + n22 * v2
    return (t11 - w1 * a11 - w2 * b11, t12 - w1 * a12 - w2 * b12,
            t21 - w1 * a21 - w2 * b21, t22 - w1 * a22 - w2 * b22)


@nb.njit(inline="always", **_opts)
def _slaved_row(e11, e12, e22, lam, mu, K, A, odd):
    """At k = e_1: the n-row (sigma_21, sigma_22) of the whole out-of-band stress for the
    strain s = e, by the general 2x2 solve (its k-row vanishes: d_i sigma_ij = 0)."""
    t11, t12, t21, t22 = stress(e11, e12, e22, lam, mu, K, A, odd)
    (a11, a12, a21, a22, b11, b12, b21, b22,
     n11, n12, n21, n22) = slaved_phonon_map(1.0, 0.0, lam, mu, K, A, odd)
    _, _, r21, r22 = add_slaved_stress(1.0, 0.0, t11, t12, t21, t22, a11, a12, a21, a22,
                                       b11, b12, b21, b22, n11, n12, n21, n22)
    return r21, r22


@nb.njit(inline="always", **_opts)
def slaved_frame_constants(lam, mu, K, A, odd):
    """The whole out-of-band stress with slaved phonons, C : s plus `slaved_phonon_map`'s
    stress, in the frame (k^, n^ = z x k^) of its k. The slaved displacement's strain
    sym(k w) spans s_kk and s_kn, so it relaxes them completely: only the transverse
    part s_nn = n^.s.n^ = P : s (P = 1 - k k / k^2) leaves a stress, sigma =
    s_nn (g n^ k^ + h n^ n^) (its k-row vanishes: d_i sigma_ij = 0). C of Eq. 1 is
    invariant under rotations (lam, mu, K_odd and A_odd alike), so g and h are the same at
    every k: the n-row of the stress of a unit s_nn at k = e_1, by the general 2x2 solve.
    Even moduli: g = 0, h = Y = 4 mu (lam + mu) / (lam + 2 mu), the 2-D Young modulus
    (sigma = Y (P : s) P)."""
    return _slaved_row(0.0, 0.0, 1.0, lam, mu, K, A, odd)


@nb.njit(inline="always", **_opts)
def slaved_stress_in_k_frame(kx, ky, c, s11, s12, s22, g, h):
    """sigma = s_nn (g n k + h n n) c with n = (-ky, kx), c = 1/k^2 and s_nn =
    c n.s.n, for one real part; returns (t11, t12, t21, t22)."""
    snn = c * (ky * ky * s11 - 2.0 * kx * ky * s12 + kx * kx * s22)
    row1 = c * snn * (g * kx - h * ky)  # sigma_i1 = n_i row1, sigma_i2 = n_i row2
    row2 = c * snn * (g * ky + h * kx)
    return -ky * row1, -ky * row2, kx * row1, kx * row2


@nb.njit(inline="always", **_opts)
def _slaved_stress_parts(s11, s12, s22, t22, kx_parts, ky, g, h):
    """Outside the band, phonons slaved: C : s plus the slaved phonons' stress
    (`slaved_frame_constants`, g and h here times the transform's scale: the same
    numbers as the per-k 2x2 solve to roundoff, without a solve per k). In place on the
    float views (`_outside_band_parts`) of one row's s11, s12, s22, which become t11,
    t12 and t21 (4 fields, t22 into t22) or t22 (3 fields, t22 empty). The map is real,
    so one loop runs over real and imaginary parts alike (kx_parts: the kx of each
    float); row views indexed from 0 and one loop per storage let it vectorise."""
    if t22.shape[0]:
        for j in range(s11.shape[0]):
            kx = kx_parts[j]
            c = 1.0 / (kx * kx + ky * ky)
            s11[j], s12[j], s22[j], t22[j] = slaved_stress_in_k_frame(
                kx, ky, c, s11[j], s12[j], s22[j], g, h)
    else:
        for j in range(s11.shape[0]):
            kx = kx_parts[j]
            c = 1.0 / (kx * kx + ky * ky)
            t11, t12, _, r22 = slaved_stress_in_k_frame(kx, ky, c, s11[j], s12[j], s22[j],
                                                        g, h)
            s11[j], s12[j], s22[j] = t11, t12, r22


@nb.njit(inline="always", **_opts)
def _unslaved_stress_parts(s11, s12, s22, t22, lam, mu, K, A, odd, scale):
    """Outside the band, phonons not slaved: sigma = C : s, on the float views of
    `_slaved_stress_parts` (the same storage)."""
    if t22.shape[0]:
        for j in range(s11.shape[0]):
            s11[j], s12[j], s22[j], t22[j] = stress(scale * s11[j], scale * s12[j],
                                                    scale * s22[j], lam, mu, K, A, odd)
    else:
        for j in range(s11.shape[0]):
            t11, t12, _, r22 = stress(scale * s11[j], scale * s12[j], scale * s22[j], lam,
                                      mu, K, A, odd)
            s11[j], s12[j], s22[j] = t11, t12, r22


@nb.njit(inline="always", **_opts)
def _outside_band_parts(spec, my, start):
    """Float views (real and imaginary parts alternating) of row my, columns start on,
    of the three stored strain fields and of the fourth field (A_odd: t22; empty with 3
    fields, where t22 takes the third field's place)."""
    n = spec.shape[0]
    return (spec[0, my, start:].view(np.float64), spec[1, my, start:].view(np.float64),
            spec[2, my, start:].view(np.float64),
            spec[n - 1, my, start:start + (n - 3) * spec.shape[2]].view(np.float64))


class NonlinearPasses(NamedTuple):
    """The five passes of one evaluation (module docstring), compiled for one d_c."""
    fill_slopes: Callable
    membrane_strain: Callable
    stress_spectrum: Callable
    flexural_flux: Callable
    flexural_rhs: Callable


@functools.lru_cache(maxsize=None)
def nonlinear_passes(dc, parallel):
    """The passes for co-dimension dc (a compile-time constant lets LLVM unroll and
    vectorise the co-dimension loop), parallel over rows or serial. The two variants
    are distinct closures (their cells hold prange or range), so numba's cache keeps
    them apart: one Python function jitted twice would share one cache entry."""
    rows = nb.prange if parallel else range
    jit = nb.njit(parallel=parallel, **_opts)

    @jit
    def fill_slopes(f, kx, ky, buf):
        """i kx f^a, i ky f^a zero-padded into buf (2 d_c, My, Mxh)."""
        ny, nx_half = f.shape[1], f.shape[2] - 1
        My, Mxh = buf.shape[1], buf.shape[2]
        for my_ in rows(My):
            my = np.int64(my_)  # prange indices may be unsigned; keep arithmetic signed
            sy = source_row(my, My, ny)
            for mx in range(Mxh):
                if sy >= 0 and mx < nx_half:
                    ikx, iky = 1j * kx[mx], 1j * ky[sy]
                    for a in range(dc):
                        fa = f[a, sy, mx]
                        buf[2 * a, my, mx] = ikx * fa
                        buf[2 * a + 1, my, mx] = iky * fa
                else:
                    for c in range(2 * dc):
                        buf[c, my, mx] = 0.0

    @jit
    def membrane_strain(G, S, mx):
        """S[0:3] = s11, s12, s22 (paper Eq. 2) from the slopes G[2a] = d_x f^a,
        G[2a+1] = d_y f^a, in the first mx columns of the padded real layout
        (`FieldTransforms.padded`: C-contiguous, so the column loop vectorises)."""
        for y in rows(G.shape[1]):
            for x in range(mx):
                s11 = 0.0
                s12 = 0.0
                s22 = 0.0
                for a in range(dc):
                    gx, gy = G[2 * a, y, x], G[2 * a + 1, y, x]
                    s11 += gx * gx
                    s12 += gx * gy
                    s22 += gy * gy
                S[0, y, x] = 0.5 * s11
                S[1, y, x] = 0.5 * s12
                S[2, y, x] = 0.5 * s22

    @jit
    def stress_spectrum(spec, u, kx, ky, kx_parts, ky_pad, lam, mu, K, A, odd, eps0, scale,
                        slaved, D, nl_u):
        """In place on spec (3 or 4, My, Mxh), whose first 3 fields hold the
        unnormalised transform of s11, s12, s22: the transform of the whole stress
        sigma, normalised so that the inverse transform gives sigma on the padded grid.

        Inside the band: sigma = C : (e + s + eps0 I), e_kl = sym(i k u) (Eq. 2 with the
        barostat's homogeneous strain at k = 0); there also N_u = D i k_i (C : s)_ij
        (Eq. 3) into nl_u (2, ny, nxh; zero on its Nyquist lines). Outside: sigma =
        C : s, plus, if slaved, the stress of the phonons slaved to s (in the frame of
        each k; ky_pad: the padded grid's ky, kx_parts: its kx twice each, one per float
        of a row, real and imaginary part). With 3 fields the
        stress is symmetric (A = 0) and t21 = t12 is not stored. Every map but i k is
        real, so it acts on real and imaginary parts alike (real arithmetic).
        """
        ny, nxh = nl_u.shape[1], nl_u.shape[2]
        My = spec.shape[1]
        g, h = slaved_frame_constants(lam, mu, K, A, odd)
        g, h = scale * g, scale * h
        for my_ in rows(My):
            my = np.int64(my_)
            sy = source_row(my, My, ny)
            n_band = nxh - 1 if sy >= 0 else 0
            for mx in range(n_band):
                _band_stress(spec, u, kx[mx], ky[sy], lam, mu, K, A, odd, scale, D, nl_u,
                             my, mx, sy)
            s11, s12, s22, t22 = _outside_band_parts(spec, my, n_band)
            if slaved:
                _slaved_stress_parts(s11, s12, s22, t22, kx_parts[2 * n_band:], ky_pad[my],
                                     g, h)
            else:
                _unslaved_stress_parts(s11, s12, s22, t22, lam, mu, K, A, odd, scale)
        t11, t12, t21, t22 = stress(eps0, 0.0, eps0, lam, mu, K, A, odd)  # k = 0: band
        n = spec.shape[0]
        _store_stress(spec, 0, 0, spec[0, 0, 0] + t11, spec[1, 0, 0] + t12,
                      spec[n - 2, 0, 0] + t21, spec[n - 1, 0, 0] + t22)
        for sx in range(nxh):  # the Nyquist lines get no nonlinear term
            nl_u[0, ny // 2, sx] = 0.0
            nl_u[1, ny // 2, sx] = 0.0
        for sy in range(ny):
            nl_u[0, sy, nxh - 1] = 0.0
            nl_u[1, sy, nxh - 1] = 0.0

    @jit
    def flexural_flux(sigma, G, mx):
        """F_i^a = sigma_ij d_j f^a (Eq. 4) in place on the slopes G (2 d_c, My, .);
        sigma holds t11, t12, t22 (symmetric) or t11, t12, t21, t22; the first mx
        columns of the padded real layout, as `membrane_strain`."""
        last = sigma.shape[0] - 1
        for y in rows(G.shape[1]):
            for x in range(mx):
                t11, t12 = sigma[0, y, x], sigma[1, y, x]
                t21, t22 = sigma[last - 1, y, x], sigma[last, y, x]
                for a in range(dc):
                    gx, gy = G[2 * a, y, x], G[2 * a + 1, y, x]
                    G[2 * a, y, x] = t11 * gx + t12 * gy
                    G[2 * a + 1, y, x] = t21 * gx + t22 * gy

    @jit
    def flexural_rhs(spec, kx, ky, D_f, scale, nl_f):
        """N_f^a = D_f i k_i F_i^a (Eq. 4): the forward transform of the fluxes in spec
        (2 d_c, My, Mxh) truncated to the unpadded grid; zero on its Nyquist lines."""
        ny, nxh = nl_f.shape[1], nl_f.shape[2]
        My = spec.shape[1]
        for sy_ in rows(ny):
            sy = np.int64(sy_)
            my = sy if sy < ny // 2 else sy - ny + My
            for sx in range(nxh):
                if sy == ny // 2 or sx == nxh - 1:
                    for a in range(dc):
                        nl_f[a, sy, sx] = 0.0
                    continue
                ikx, iky = 1j * kx[sx], 1j * ky[sy]
                for a in range(dc):
                    nl_f[a, sy, sx] = D_f * scale * (ikx * spec[2 * a, my, sx]
                                                     + iky * spec[2 * a + 1, my, sx])

    return NonlinearPasses(fill_slopes, membrane_strain, stress_spectrum, flexural_flux,
                           flexural_rhs)


NOISE_NONE, NOISE_GIVEN, NOISE_DRAW = 0, 1, 2  # the linear stage's noise: none, z, drawn


@nb.njit(inline="always", **_opts)
def noise_row(z, zr, miss, key, base, c, sy):
    """Row sy of component c of the step's complex normals z (c, ny, nxh), E|z|^2 = 2,
    with the symmetry of the rfft of a real field, from the counter-based stream
    (`oddmem.counter_noise`): real and imaginary part of z[c, sy, sx] are the normals of
    positions base + 2 i and base + 2 i + 1, i = (c ny + sy) nxh + sx, the index of the
    entry (zr = z's float64 view, flat; miss: a row of >= 2 nxh bytes). In the kx = 0 and
    Nyquist columns the rows sy > ny/2 are the conjugates of rows ny - sy (drawn at those
    rows' positions, so any row can be drawn alone) and the self-conjugate entries
    (sy = 0, ny/2) are real with variance 2 (chol / sqrt 2 then gives the full variance)."""
    ny, nxh = z.shape[1], z.shape[2]
    start = (c * ny + sy) * 2 * nxh
    normals_into(zr, miss, key, base, start, start + 2 * nxh)
    sqrt2 = np.sqrt(2.0)
    for col in (0, nxh - 1):
        if sy == 0 or sy == ny // 2:
            z[c, sy, col] = sqrt2 * z[c, sy, col].real
        elif sy > ny // 2:
            p = base + np.uint64((c * ny + ny - sy) * 2 * nxh + 2 * col)
            z[c, sy, col] = complex(normal_at(key, p), -normal_at(key, p + np.uint64(1)))


class LinearPasses(NamedTuple):
    """The per-step passes outside the nonlinear terms (`linear_passes`)."""
    draw_noise: Callable
    linear_stage: Callable
    correct: Callable


@functools.lru_cache(maxsize=None)
def linear_passes(parallel):
    """The noise draw, the ETD linear stage (with the draw fused in) and the ETD2
    corrector (spectral.timestep), parallel over rows or serial: distinct closures, as
    `nonlinear_passes`, so that numba's cache keeps them apart. Rows are independent
    (the counter-based draw of a row needs no other row), so every variant gives the
    same bits."""
    rows = nb.prange if parallel else range
    jit = nb.njit(parallel=parallel, **_opts)

    @jit
    def draw_noise(z, zr, miss, key, base):
        """z = the complex normals of counter base (`noise_row`, every row)."""
        for sy_ in rows(z.shape[1]):
            sy = np.int64(sy_)
            for c in range(z.shape[0]):
                noise_row(z, zr, miss[sy], key, base, c, sy)

    @jit
    def linear_stage(x_u, x_f, E_u, phi_u, nl_u, E_f, phi_f, nl_f, dt, chol_u, chol_f,
                     noise, z, zr, miss, key, base, out_u, out_f):
        """out = E x + dt phi1 nl + chol z (out may alias x): the 2x2 in-plane modes
        and each co-dimension's scalar flexural modes, in one sweep over the rows. noise
        NOISE_DRAW: z's row is drawn (`noise_row`, counter base) just before its use;
        NOISE_GIVEN: z as it is; NOISE_NONE: no noise term (chol, z unused)."""
        for sy_ in rows(x_u.shape[1]):
            sy = np.int64(sy_)
            if noise == NOISE_DRAW:
                for c in range(z.shape[0]):
                    noise_row(z, zr, miss[sy], key, base, c, sy)
            for sx in range(x_u.shape[2]):
                x1, x2 = x_u[0, sy, sx], x_u[1, sy, sx]
                n1, n2 = nl_u[0, sy, sx], nl_u[1, sy, sx]
                y1 = E_u[sy, sx, 0, 0] * x1 + E_u[sy, sx, 0, 1] * x2 + dt * (
                    phi_u[sy, sx, 0, 0] * n1 + phi_u[sy, sx, 0, 1] * n2)
                y2 = E_u[sy, sx, 1, 0] * x1 + E_u[sy, sx, 1, 1] * x2 + dt * (
                    phi_u[sy, sx, 1, 0] * n1 + phi_u[sy, sx, 1, 1] * n2)
                if noise != NOISE_NONE:
                    z1, z2 = z[0, sy, sx], z[1, sy, sx]
                    y1 += chol_u[sy, sx, 0, 0] * z1
                    y2 += chol_u[sy, sx, 1, 0] * z1 + chol_u[sy, sx, 1, 1] * z2
                out_u[0, sy, sx] = y1
                out_u[1, sy, sx] = y2
                for a in range(x_f.shape[0]):
                    y = E_f[sy, sx] * x_f[a, sy, sx] + dt * phi_f[sy, sx] * nl_f[a, sy, sx]
                    if noise != NOISE_NONE:
                        y += chol_f[sy, sx] * z[2 + a, sy, sx]
                    out_f[a, sy, sx] = y

    @jit
    def correct(x_u, x_f, phi2_u, phi2_f, nl_u, nl_f, nla_u, nla_f, dt):
        """ETD2 corrector: x += dt phi2 (N(a) - N(x)), N(x) in nl, N(a) in nla."""
        for sy_ in rows(x_u.shape[1]):
            sy = np.int64(sy_)
            for sx in range(x_u.shape[2]):
                d1 = nla_u[0, sy, sx] - nl_u[0, sy, sx]
                d2 = nla_u[1, sy, sx] - nl_u[1, sy, sx]
                x_u[0, sy, sx] += dt * (phi2_u[sy, sx, 0, 0] * d1 + phi2_u[sy, sx, 0, 1] * d2)
                x_u[1, sy, sx] += dt * (phi2_u[sy, sx, 1, 0] * d1 + phi2_u[sy, sx, 1, 1] * d2)
                for a in range(x_f.shape[0]):
                    x_f[a, sy, sx] += dt * phi2_f[sy, sx] * (nla_f[a, sy, sx]
                                                             - nl_f[a, sy, sx])

    return LinearPasses(draw_noise, linear_stage, correct)


@nb.njit(parallel=True, **_opts)
def accumulate_spectra(u, f, acc_ff, acc_uu):
    """acc_ff += mean_a |f^a_q|^2, acc_uu[.., i, j] += u_i(q) conj(u_j(q))."""
    dc = f.shape[0]
    for sy in nb.prange(u.shape[1]):
        for sx in range(u.shape[2]):
            s = 0.0
            for a in range(dc):
                v = f[a, sy, sx]
                s += v.real * v.real + v.imag * v.imag
            acc_ff[sy, sx] += s / dc
            for i in range(2):
                for j in range(2):
                    acc_uu[sy, sx, i, j] += u[i, sy, sx] * np.conj(u[j, sy, sx])


@nb.njit(**_opts)
def weighted_power(x, w):
    """sum_q w |x_q|^2 over all components: Parseval mean square of a field (gradient
    weights in w). NaN/inf propagate."""
    s = 0.0
    for c in range(x.shape[0]):
        for sy in range(x.shape[1]):
            for sx in range(x.shape[2]):
                v = x[c, sy, sx]
                s += w[sy, sx] * (v.real * v.real + v.imag * v.imag)
    return s
