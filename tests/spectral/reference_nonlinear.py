"""The nonlinear terms evaluated the straightforward way, in plain numpy:
the padded strain and slopes transformed back, the stress formed pointwise in real space,
and the slaved phonons' stress (from `propagators.slaved_phonon_stress`, numpy) through a
transform pair of its own (5 + 3 forward, 5 + 3 or 4 inverse transforms at d_c = 1).
A reference for tests only."""
import numpy as np

from oddmem.linear import elastic_tensor
from spectral.propagators import slaved_phonon_stress


def padded_band(grid):
    """Row and column indices of the unpadded grid's band inside the padded rfft grid:
    (padded rows, source rows, columns) for |ky| < ny/2, |kx| < nx/2."""
    half = grid.ny // 2
    rows = np.r_[0:half, grid.my - half + 1:grid.my]
    src = np.r_[0:half, grid.ny - half + 1:grid.ny]
    return rows, src, np.arange(grid.nx // 2)


def old_nonlinear_terms(solver, u, f, eps0=0.0):
    """(N_u, N_f) on the rfft half plane, as solver.nonlinear_terms computes them."""
    g, m, noise = solver.grid, solver.scene.model, solver.scene.noise
    kx, ky = g.derivative_wavenumbers()
    My, Mx = g.my, g.mx
    rows, src, cols = padded_band(g)
    ikx, iky = 1j * kx[None, cols], 1j * ky[src][:, None]
    dc = f.shape[0]
    buf = np.zeros((3 + 2 * dc, My, Mx // 2 + 1), complex)

    def put(c, values):
        buf[c][np.ix_(rows, cols)] = values

    us = [x[np.ix_(src, cols)] for x in u]
    put(0, ikx * us[0])
    put(1, 0.5 * (iky * us[0] + ikx * us[1]))
    put(2, iky * us[1])
    for a in range(dc):
        fa = f[a][np.ix_(src, cols)]
        put(3 + 2 * a, ikx * fa)
        put(4 + 2 * a, iky * fa)
    sites = My * Mx
    real = np.fft.irfft2(buf, s=(My, Mx)) * sites
    slopes = real[3:].reshape(dc, 2, My, Mx)
    s = 0.5 * np.einsum("aiyx,ajyx->ijyx", slopes, slopes)
    C = elastic_tensor(m.lam, m.mu, m.K_odd, m.A_odd)
    strain = np.array([[real[0], real[1]], [real[1], real[2]]])  # e_kl = sym(i k u)
    total = strain + s + eps0 * np.eye(2)[:, :, None, None]
    sigma = np.einsum("ijkl,klyx->ijyx", C, total)
    s_hat = np.fft.rfft2(np.array([s[0, 0], s[0, 1], s[1, 1]]))
    if solver.slaved:
        S, _ = slaved_phonon_stress(g, m.lam, m.mu, m.K_odd, m.A_odd)  # (My, Mxh, 4, 3)
        extra = np.fft.irfft2(np.einsum("yxtb,byx->tyx", S, s_hat), s=(My, Mx))
        sigma = sigma + extra.reshape(2, 2, My, Mx)
    flux = np.einsum("ijyx,ajyx->aiyx", sigma, slopes)  # F_i^a = sigma_ij d_j f^a
    flux_hat = np.fft.rfft2(flux) / sites

    def truncate(x):
        out = np.zeros(x.shape[:-2] + (g.ny, g.nxh), complex)
        out[..., src[:, None], cols[None, :]] = x[..., rows[:, None], cols[None, :]]
        return out

    kxf = np.broadcast_to(1j * kx[None, :], (g.ny, g.nxh))
    kyf = np.broadcast_to(1j * ky[:, None], (g.ny, g.nxh))
    s_k = truncate(s_hat / sites)
    cs = np.einsum("ijkl,klyx->ijyx", C,
                   np.array([[s_k[0], s_k[1]], [s_k[1], s_k[2]]]))
    n_u = noise.D * (kxf * cs[0] + kyf * cs[1])  # D i k_i (C : s)_ij
    fl = truncate(flux_hat)
    n_f = noise.D_f * (kxf * fl[:, 0] + kyf * fl[:, 1])
    return n_u, n_f
