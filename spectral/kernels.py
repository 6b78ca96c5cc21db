"""Fused pointwise work between the transforms (numba, no allocation).

Field layout of the transform buffers (n_fields = 3 + 2 d_c):
    before the inverse FFT: e11, e12, e22 (linear strain), then d_x f^a, d_y f^a
    after the pointwise stage: s11, s12, s22 (s_kl = d_k f.d_l f / 2), then the flexural
    fluxes F_x^a, F_y^a with F_i = sigma_ij d_j f (divergence on the first index, Eq. 4).
Slaved phonons (`spectral.propagators.slaved_phonon_stress`; 3 fields, 4 with odd moduli):
s11, s12, s22 -> forward -> the slaved stress t11, t12, (t21,) t22 outside the band ->
inverse, added to sigma in the pointwise stage.
"""
from __future__ import annotations

import functools

import numba as nb
import numpy as np

_opts = dict(cache=True, nogil=True, fastmath=False)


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


@nb.njit(parallel=True, **_opts)
def fill_gradients(u, f, kx, ky, buf):
    """Spectral derivatives of the state, zero-padded into buf (n_fields, My, Mxh)."""
    ny, nxh = u.shape[1], u.shape[2]
    nx_half = nxh - 1
    My, Mxh = buf.shape[1], buf.shape[2]
    half = ny // 2
    for my_ in nb.prange(My):
        my = np.int64(my_)  # prange indices may be unsigned; keep index arithmetic signed
        # source row of the unpadded grid; -1 for zero padding and the Nyquist row
        sy = -1
        if my < half:
            sy = my
        elif my > My - half:
            sy = my - My + ny
        for mx in range(Mxh):
            if sy >= 0 and mx < nx_half:
                _gradients_at(u, f, kx[mx], ky[sy], sy, mx, buf, my)
            else:
                for c in range(buf.shape[0]):
                    buf[c, my, mx] = 0.0


@nb.njit(inline="always", **_opts)
def _gradients_at(u, f, kx, ky, sy, sx, buf, my):
    ikx, iky = 1j * kx, 1j * ky
    u1, u2 = u[0, sy, sx], u[1, sy, sx]
    buf[0, my, sx] = ikx * u1
    buf[1, my, sx] = 0.5 * (iky * u1 + ikx * u2)
    buf[2, my, sx] = iky * u2
    for a in range(f.shape[0]):
        fa = f[a, sy, sx]
        buf[3 + 2 * a, my, sx] = ikx * fa
        buf[4 + 2 * a, my, sx] = iky * fa


@nb.njit(inline="always", **_opts)
def membrane_strain(R, y, x, dc):
    """s_kl = d_k f . d_l f / 2 at one point from the slopes R[3 + 2a], R[4 + 2a]."""
    s11 = 0.0
    s12 = 0.0
    s22 = 0.0
    for a in range(dc):
        gx, gy = R[3 + 2 * a, y, x], R[4 + 2 * a, y, x]
        s11 += 0.5 * gx * gx
        s12 += 0.5 * gx * gy
        s22 += 0.5 * gy * gy
    return s11, s12, s22


@functools.lru_cache(maxsize=None)
def flexural_stress_kernel(dc):
    """The pointwise stage compiled for a fixed number of co-dimensions (a compile-time
    constant lets LLVM unroll and vectorise the co-dimension loops: d_c = 1 costs what a
    dedicated code costs)."""

    @nb.njit(parallel=True, **_opts)
    def flexural_stress(R, lam, mu, K, A, odd, eps0, slaved, extra, extra_scale):
        """In place on real-space fields R (n_fields, My, Mx): strain -> stress -> fluxes.

        Total strain u_kl = e_kl + s_kl + eps0 delta_kl (paper Eq. 2 plus the barostat's
        homogeneous strain); writes s_kl and F_i^a = sigma_ij d_j f^a. With slaved, the
        stress of the slaved phonons, extra_scale * extra (3 or 4, My, Mx), is added.
        """
        for y in nb.prange(R.shape[1]):
            for x in range(R.shape[2]):
                s11, s12, s22 = membrane_strain(R, y, x, dc)
                t11, t12, t21, t22 = stress(R[0, y, x] + s11 + eps0, R[1, y, x] + s12,
                                            R[2, y, x] + s22 + eps0, lam, mu, K, A, odd)
                if slaved:  # extra: t11, t12, t22 (even moduli) or t11, t12, t21, t22
                    last = extra.shape[0] - 1
                    t11 += extra_scale * extra[0, y, x]
                    t12 += extra_scale * extra[1, y, x]
                    t21 += extra_scale * extra[last - 1, y, x]
                    t22 += extra_scale * extra[last, y, x]
                R[0, y, x], R[1, y, x], R[2, y, x] = s11, s12, s22
                for a in range(dc):
                    gx, gy = R[3 + 2 * a, y, x], R[4 + 2 * a, y, x]
                    R[3 + 2 * a, y, x] = t11 * gx + t12 * gy
                    R[4 + 2 * a, y, x] = t21 * gx + t22 * gy

    return flexural_stress


@nb.njit(parallel=True, **_opts)
def flexural_strain(R, out):
    """out[0:3] = s11, s12, s22 from the slopes in R (n_fields, My, Mx); out[3] = 0 when
    out has a fourth field (odd moduli: the slaved stress is not symmetric)."""
    dc = (R.shape[0] - 3) // 2
    for y in nb.prange(R.shape[1]):
        for x in range(R.shape[2]):
            s11, s12, s22 = membrane_strain(R, y, x, dc)
            out[0, y, x], out[1, y, x], out[2, y, x] = s11, s12, s22
            if out.shape[0] == 4:
                out[3, y, x] = 0.0


@nb.njit(parallel=True, **_opts)
def slaved_stress(spec, S, out):
    """In place on spec (3 or 4, My, Mxh): s_kl(k) -> the slaved stress S(k) s(k) where
    out, zero inside the band (the solver's own u screens s there). With 3 fields the
    stress is symmetric (even moduli) and t21 = t12 is not stored."""
    n = spec.shape[0]
    for y in nb.prange(spec.shape[1]):
        for x in range(spec.shape[2]):
            if out[y, x]:
                a, b, c = spec[0, y, x], spec[1, y, x], spec[2, y, x]
                for t in range(n):
                    r = t + 1 if (n == 3 and t == 2) else t  # skip t21 when symmetric
                    spec[t, y, x] = S[y, x, r, 0] * a + S[y, x, r, 1] * b + S[y, x, r, 2] * c
            else:
                for t in range(spec.shape[0]):
                    spec[t, y, x] = 0.0


@nb.njit(parallel=True, **_opts)
def nonlinear_rhs(buf, kx, ky, lam, mu, K, A, odd, D, D_f, scale, nl_u, nl_f):
    """Truncate the forward transforms to the unpadded grid and take divergences:
    N_u_j = D d_i (C_ijkl s_kl) (Eq. 3) and N_f^a = D_f d_i F_i^a (Eq. 4).
    Nyquist lines get no nonlinear term (kx, ky are zero there)."""
    dc = nl_f.shape[0]
    ny, nxh = nl_u.shape[1], nl_u.shape[2]
    My = buf.shape[1]
    for sy_ in nb.prange(ny):
        sy = np.int64(sy_)
        my = sy if sy < ny // 2 else sy - ny + My
        for sx in range(nxh):
            if sy == ny // 2 or sx == nxh - 1:
                nl_u[0, sy, sx] = 0.0
                nl_u[1, sy, sx] = 0.0
                for a in range(dc):
                    nl_f[a, sy, sx] = 0.0
                continue
            ikx, iky = 1j * kx[sx], 1j * ky[sy]
            t11, t12, t21, t22 = stress(buf[0, my, sx] * scale, buf[1, my, sx] * scale,
                                        buf[2, my, sx] * scale, lam, mu, K, A, odd)
            nl_u[0, sy, sx] = D * (ikx * t11 + iky * t21)
            nl_u[1, sy, sx] = D * (ikx * t12 + iky * t22)
            for a in range(dc):
                nl_f[a, sy, sx] = D_f * scale * (ikx * buf[3 + 2 * a, my, sx]
                                                 + iky * buf[4 + 2 * a, my, sx])


@nb.njit(**_opts)
def hermitian_noise(z, nx_even):
    """Give complex normals z (c, ny, nxh), E|z|^2 = 2, the symmetry of the rfft of a real
    field: conjugate pairs in the kx = 0 and Nyquist columns, real self-conjugate entries
    (variance 2 there too, so that chol / sqrt 2 yields the full variance)."""
    ny, nxh = z.shape[1], z.shape[2]
    sqrt2 = np.sqrt(2.0)
    ncols = 2 if nx_even else 1
    for c in range(z.shape[0]):
        for k in range(ncols):
            col = 0 if k == 0 else nxh - 1
            for ky in range(1, ny // 2):
                z[c, ny - ky, col] = np.conj(z[c, ky, col])
            z[c, 0, col] = sqrt2 * z[c, 0, col].real
            if ny % 2 == 0:
                z[c, ny // 2, col] = sqrt2 * z[c, ny // 2, col].real


@nb.njit(parallel=True, **_opts)
def inplane_update(x, E, phi, nl, dt, chol, z, noisy, out):
    """out = E x + dt phi nl + chol z for the 2x2 in-plane modes (out may alias x)."""
    for sy in nb.prange(x.shape[1]):
        for sx in range(x.shape[2]):
            x1, x2 = x[0, sy, sx], x[1, sy, sx]
            n1, n2 = nl[0, sy, sx], nl[1, sy, sx]
            y1 = E[sy, sx, 0, 0] * x1 + E[sy, sx, 0, 1] * x2 + dt * (
                phi[sy, sx, 0, 0] * n1 + phi[sy, sx, 0, 1] * n2)
            y2 = E[sy, sx, 1, 0] * x1 + E[sy, sx, 1, 1] * x2 + dt * (
                phi[sy, sx, 1, 0] * n1 + phi[sy, sx, 1, 1] * n2)
            if noisy:
                z1, z2 = z[0, sy, sx], z[1, sy, sx]
                y1 += chol[sy, sx, 0, 0] * z1
                y2 += chol[sy, sx, 1, 0] * z1 + chol[sy, sx, 1, 1] * z2
            out[0, sy, sx] = y1
            out[1, sy, sx] = y2


@nb.njit(parallel=True, **_opts)
def flexural_update(x, E, phi, nl, dt, chol, z, noisy, out):
    """out = E x + dt phi nl + chol z for each co-dimension (scalar per mode)."""
    for sy in nb.prange(x.shape[1]):
        for sx in range(x.shape[2]):
            for a in range(x.shape[0]):
                y = E[sy, sx] * x[a, sy, sx] + dt * phi[sy, sx] * nl[a, sy, sx]
                if noisy:
                    y += chol[sy, sx] * z[a, sy, sx]
                out[a, sy, sx] = y


@nb.njit(parallel=True, **_opts)
def inplane_correct(x, phi2, dnl, dt):
    """ETD2 corrector: x += dt phi2 (N(a) - N(x)) for the in-plane modes."""
    for sy in nb.prange(x.shape[1]):
        for sx in range(x.shape[2]):
            d1, d2 = dnl[0, sy, sx], dnl[1, sy, sx]
            x[0, sy, sx] += dt * (phi2[sy, sx, 0, 0] * d1 + phi2[sy, sx, 0, 1] * d2)
            x[1, sy, sx] += dt * (phi2[sy, sx, 1, 0] * d1 + phi2[sy, sx, 1, 1] * d2)


@nb.njit(parallel=True, **_opts)
def flexural_correct(x, phi2, dnl, dt):
    for sy in nb.prange(x.shape[1]):
        for sx in range(x.shape[2]):
            for a in range(x.shape[0]):
                x[a, sy, sx] += dt * phi2[sy, sx] * dnl[a, sy, sx]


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
