"""Nonlinear terms of Eqs. 3-4 against an independent real-space finite-difference
evaluation, and the dealiasing of the cubic FvK product."""
import numpy as np
import pytest

from spectral.solver import SpectralSolver

from ..scenes import COLD

SCENE = COLD
BOX = 2 * np.pi * 1.3
MESH_ASPECT = np.sqrt(3) / 2  # L_y / L_x of a mesh with n_x = n_y: h_y = 0.866 h_x


def scene_of(n, lx, ly, dealias="2x", K=0.4, A=-0.3, dc=1, slaved=True, changes=None):
    """SCENE on an n x n grid over the box lx x ly, with the odd moduli, co-dimension,
    dealiasing rule and phonon slaving set, and any further `changes`."""
    return SCENE.replace({"model.K_odd": K, "model.A_odd": A, "model.codim": dc,
                          "domain.n": [n, n], "domain.length": [float(lx), float(ly)],
                          "spectral.dealias": dealias, "spectral.slaved_phonons": slaved,
                          **(changes or {})})


def make(n, dealias="2x", K=0.4, A=-0.3, dc=1, aspect=1.0, slaved=True):
    return SpectralSolver(scene_of(n, BOX, aspect * BOX, dealias, K, A, dc, slaved))


def smooth_fields(x, y, dc, aspect=1.0):
    """Band-limited fields (|k| <= 2 box modes), so 2x padding evaluates them exactly."""
    kx, ky = 2 * np.pi / BOX, 2 * np.pi / (aspect * BOX)
    u1 = 0.1 * np.sin(ky * y) + 0.05 * np.cos(kx * x - ky * y)
    u2 = 0.05 * np.cos(kx * x + ky * y) - 0.07 * np.sin(2 * kx * x)
    fs = [0.3 * np.sin(kx * x + a) * np.cos(2 * ky * y) + 0.2 * np.cos(kx * x + ky * y - a)
          for a in range(dc)]
    return np.array([u1, u2]), np.array(fs)


def load(solver, u, f):
    n = u.shape[-1] * u.shape[-2]
    solver.u[...] = np.fft.rfft2(u) / n
    solver.f[...] = np.fft.rfft2(f) / n


def spectral_rhs(solver):
    out = [np.zeros_like(solver.u), np.zeros_like(solver.f)]
    solver.nonlinear_terms(solver.u, solver.f, out)
    g = solver.grid
    n = g.nx * g.ny
    return (np.fft.irfft2(out[0], s=(g.ny, g.nx)) * n,
            np.fft.irfft2(out[1], s=(g.ny, g.nx)) * n)


# 8th-order central first derivative on a periodic grid
_C8 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])


def d(field, axis, h):
    return sum(c * np.roll(field, -(j - 4), axis=axis) for j, c in enumerate(_C8)) / h


def fd_rhs(u, f, lam, mu, K, A, D, D_f, hx, hy):
    """Eqs. 2-4 term by term in real space; divergence on the first index of sigma."""
    dx = lambda a: d(a, 1, hx)  # noqa: E731  (axis 1 = x)
    dy = lambda a: d(a, 0, hy)  # noqa: E731
    grad_u = [[dx(u[0]), dy(u[0])], [dx(u[1]), dy(u[1])]]  # grad_u[j][i] = d_i u_j
    gf = [(dx(fa), dy(fa)) for fa in f]
    strain = np.empty((2, 2) + u.shape[1:])
    nl_strain = np.zeros_like(strain)
    for i in range(2):
        for j in range(2):
            nl_strain[i, j] = sum(0.5 * g[i] * g[j] for g in gf)
            strain[i, j] = 0.5 * (grad_u[j][i] + grad_u[i][j]) + nl_strain[i, j]

    def constitutive(e):
        delta, eps = np.eye(2), np.array([[0, 1], [-1, 0]])
        Ekl = 0.5 * (np.einsum("ik,jl->ijkl", eps, delta) + np.einsum("il,jk->ijkl", eps, delta)
                     + np.einsum("jk,il->ijkl", eps, delta) + np.einsum("jl,ik->ijkl", eps, delta))
        C = (lam * np.einsum("ij,kl->ijkl", delta, delta)
             + mu * (np.einsum("ik,jl->ijkl", delta, delta) + np.einsum("il,jk->ijkl", delta, delta))
             + K * Ekl - A * np.einsum("ij,kl->ijkl", eps, delta))
        return np.einsum("ijkl,kl...->ij...", C, e)

    sig_nl, sig = constitutive(nl_strain), constitutive(strain)
    rhs_u = np.array([D * (dx(sig_nl[0, j]) + dy(sig_nl[1, j])) for j in range(2)])
    rhs_f = np.array([D_f * (dx(sig[0, 0] * g[0] + sig[0, 1] * g[1])
                             + dy(sig[1, 0] * g[0] + sig[1, 1] * g[1])) for g in gf])
    return rhs_u, rhs_f


@pytest.mark.parametrize("K,A,dc,aspect", [(0.4, -0.3, 1, 1.0), (0.0, 0.0, 1, 1.0),
                                           (0.25, 0.6, 2, 1.0), (0.4, -0.3, 1, MESH_ASPECT)])
def test_nonlinear_terms_match_finite_differences_with_spectral_convergence(K, A, dc, aspect):
    """Also in a rectangular box ([domain] length, h_y != h_x) such as a mesh's."""
    errors = []
    for n in (64, 128):
        s = make(n, K=K, A=A, dc=dc, aspect=aspect)
        hx, hy = BOX / n, aspect * BOX / n
        y, x = np.meshgrid(np.arange(n) * hy, np.arange(n) * hx, indexing="ij")
        u, f = smooth_fields(x, y, dc, aspect)
        load(s, u, f)
        su, sf = spectral_rhs(s)
        fu, ff = fd_rhs(u, f, 3.0, 2.0, K, A, 1.0, 1.0, hx, hy)
        scale = max(np.abs(fu).max(), np.abs(ff).max())
        errors.append(max(np.abs(su - fu).max(), np.abs(sf - ff).max()) / scale)
    # 8th-order FD error shrinks by ~2^8 when h halves; the spectral result is exact here
    assert errors[1] < 1e-7
    assert errors[0] / errors[1] > 100


def test_dealiasing_removes_cubic_aliasing():
    """Modes near the grid cut-off: the cubic flux aliases without padding; 2x padding
    reproduces the product evaluated on a grid large enough to hold it exactly (phonons
    not slaved: the large grid holds the out-of-band ones as unrelaxed modes, u = 0)."""
    n = 16
    k = 2 * np.pi / BOX
    def fields(m):
        h = BOX / m
        y, x = np.meshgrid(np.arange(m) * h, np.arange(m) * h, indexing="ij")
        f = np.array([0.2 * np.cos(6 * k * x) + 0.15 * np.sin(5 * k * y + 7 * k * x)])
        return np.zeros((2, m, m)), f
    results = {}
    for dealias in ("2x", "3/2", "none"):
        s = make(n, dealias, slaved=False)
        load(s, *fields(n))
        out = [np.zeros_like(s.u), np.zeros_like(s.f)]
        s.nonlinear_terms(s.u, s.f, out)
        results[dealias] = out
    big = make(4 * n, "none", slaved=False)
    load(big, *fields(4 * n))
    ref = [np.zeros_like(big.u), np.zeros_like(big.f)]
    big.nonlinear_terms(big.u, big.f, ref)
    # the reference's modes inside the small grid (non-Nyquist), in rfft layout
    # (the nonlinear terms leave Nyquist lines out by construction)
    ref_f = np.zeros_like(results["2x"][1])
    ref_f[:, : n // 2, : n // 2] = ref[1][:, : n // 2, : n // 2]
    ref_f[:, n // 2 + 1:, : n // 2] = ref[1][:, 4 * n - n // 2 + 1:, : n // 2]
    err = {k_: np.abs(v[1] - ref_f).max() / np.abs(ref_f).max() for k_, v in results.items()}
    assert err["2x"] < 1e-12
    assert err["none"] > 1e-2
    assert err["3/2"] > 1e-3  # 3/2 is exact for quadratic products only


def relaxed_quartic_energy(f_real, lx, ly, lam, mu, m):
    """E(f) at u = 0 with the phonons outside the solver's band relaxed (even moduli):
    int (1/2) s:C:s - (A/2) sum_{k out} (k.C:s_k)^T M_k^-1 (k.C:s_k), on an m x m padded
    grid that holds s exactly. Independent of the solver's kernels."""
    from oddmem.linear import elastic_tensor
    ny, nx = f_real.shape
    fq = np.fft.fft2(f_real) / f_real.size
    kx = 2 * np.pi * np.fft.fftfreq(nx, lx / nx)
    ky = 2 * np.pi * np.fft.fftfreq(ny, ly / ny)
    kx[nx // 2] = 0.0  # the solver's first derivatives vanish on Nyquist lines
    ky[ny // 2] = 0.0
    pad = np.zeros((2, m, m), complex)
    for c, (ax, ay) in enumerate(((1, 0), (0, 1))):
        d = 1j * (ax * kx[None, :] + ay * ky[:, None]) * fq
        rows = np.r_[0:ny // 2, m - ny // 2 + 1:m]
        src = np.r_[0:ny // 2, ny // 2 + 1:ny]
        cols_d = np.r_[0:nx // 2, m - nx // 2 + 1:m]
        cols_s = np.r_[0:nx // 2, nx // 2 + 1:nx]
        pad[c][np.ix_(rows, cols_d)] = d[np.ix_(src, cols_s)]
    gx, gy = (np.fft.ifft2(p).real * p.size for p in pad)
    s = np.array([[gx * gx, gx * gy], [gx * gy, gy * gy]]) / 2
    C = elastic_tensor(lam, mu)
    area = lx * ly
    energy = 0.5 * area * np.mean(np.einsum("ij...,ijkl,kl...->...", s, C, s))
    sk = np.fft.fft2(s) / (m * m)
    KX, KY = np.meshgrid(2 * np.pi * np.fft.fftfreq(m, lx / m), 2 * np.pi * np.fft.fftfreq(m, ly / m))
    IX, IY = np.meshgrid(np.fft.fftfreq(m, 1 / m), np.fft.fftfreq(m, 1 / m))
    out = ~((np.abs(IX) < nx // 2) & (np.abs(IY) < ny // 2))
    k = np.stack([KX[out], KY[out]], -1)
    F = np.einsum("ni,ijkl,kln->nj", k, C, sk[:, :, out])
    M = np.einsum("ni,ijkl,nk->njl", k, C, k)
    gain = np.einsum("nj,nj->n", F.conj(), np.linalg.solve(M, F[..., None])[..., 0]).real
    return energy - 0.5 * area * gain.sum()


def test_slaved_phonons_make_the_flexural_force_minus_the_relaxed_energy_gradient():
    """With u = 0 in the band and the phonons beyond it slaved, N_f = -D_f dE/df for the
    energy whose out-of-band in-plane modes are relaxed (checked by central differences on
    cos-modes up to the band edge, where s reaches far outside it); without slaving the
    force is that of the unrelaxed energy and misses the relaxation term."""
    n, lx, ly = 16, 16.0, 16 * MESH_ASPECT
    s = SpectralSolver(scene_of(n, lx, ly, K=0.0, A=0.0))
    rng = np.random.default_rng(5)
    y, x = np.meshgrid(np.arange(n) * ly / n, np.arange(n) * lx / n, indexing="ij")
    f = sum(0.05 * rng.standard_normal() * np.cos(2 * np.pi * (i * x / lx + j * y / ly)
                                                   + rng.uniform(0, 6.3))
            for i in range(-7, 8) for j in range(-7, 8))
    load(s, np.zeros((2, n, n)), f[None])
    out = [np.zeros_like(s.u), np.zeros_like(s.f)]
    s.nonlinear_terms(s.u, s.f, out)
    area, h = lx * ly, 1e-4
    for i, j in ((1, 0), (3, 2), (6, -5), (7, 7)):
        wave = np.cos(2 * np.pi * (i * x / lx + j * y / ly))
        e = [relaxed_quartic_energy(f + sign * h * wave, lx, ly, 3.0, 2.0, 2 * n)
             for sign in (1, -1)]
        grad = (e[0] - e[1]) / (2 * h)
        qx_index, qy_index = i, j % n
        force = area * out[1][0, qy_index, qx_index].real  # A Re N_q (D_f = 1)
        assert force == pytest.approx(-grad, rel=1e-6), (i, j)


@pytest.mark.parametrize("K,A", [(0.0, 0.0), (0.7, -0.4)])
def test_slaved_phonon_stress_is_divergence_free_outside_the_band(K, A):
    """d_i (C:s + slaved stress)_ij = 0 at every out-of-band k (quasi-static balance, also
    with odd moduli); zero inside the band."""
    from oddmem.linear import elastic_tensor
    from spectral.grid import Grid
    from spectral.propagators import slaved_phonon_stress
    g = Grid(16, 12, 1.0, 0.9, "2x")
    S, out = slaved_phonon_stress(g, 3.0, 2.0, K, A)
    assert out.sum() > 0 and not S[~out].any()
    C = elastic_tensor(3.0, 2.0, K, A)
    kx = 2 * np.pi * np.fft.rfftfreq(g.mx, d=g.nx * g.hx / g.mx)
    ky = 2 * np.pi * np.fft.fftfreq(g.my, d=g.ny * g.hy / g.my)
    rng = np.random.default_rng(2)
    for y, x in zip(*np.nonzero(out)):
        s3 = rng.standard_normal(3)
        s = np.array([[s3[0], s3[1]], [s3[1], s3[2]]])
        total = np.einsum("ijkl,kl->ij", C, s) + (S[y, x] @ s3).reshape(2, 2)
        k = np.array([kx[x], ky[y]])
        assert np.abs(k @ total).max() < 1e-12 * np.abs(total).max() * np.abs(k).max()


def evolve(order, dt, t_end, n=16):
    """kT = 0, nonlinear, odd moduli, from the smooth fields (slopes ~0.4: the nonlinear
    terms are ~10 % of the linear ones) to t_end; returns (u, f) in real space."""
    s = SpectralSolver(scene_of(n, BOX, BOX, changes={"run.dt": dt, "spectral.order": order}))
    g = s.grid
    x, y = np.meshgrid(np.arange(g.nx) * g.hx, np.arange(g.ny) * g.hy)
    load(s, *smooth_fields(x, y, 1))
    for _ in range(int(round(t_end / dt))):
        s.step()
    snap = s.snapshot()
    return np.concatenate([snap["u"].ravel(), snap["f"].ravel()])


def test_etd1_is_first_order_and_etd2_second_order_with_real_nonlinearity():
    """Deterministic run with O(1) nonlinear coupling against ETD2 at dt/64: the observed
    order log2(err(dt) / err(dt/2)) is 1 for ETD1 and 2 for ETD2 (measured at dt = 0.05,
    0.025, 0.0125: 1.14, 1.06, 1.03 and 2.34, 2.27, 2.17, approaching 1 and 2); ETD2 is
    10x more accurate at equal dt."""
    t_end, dt = 0.8, 0.05
    ref = evolve(2, dt / 64, t_end)
    err = {o: np.array([np.abs(evolve(o, dt / 2 ** k, t_end) - ref).max()
                        for k in range(3)]) for o in (1, 2)}
    p1, p2 = (np.log2(err[o][:-1] / err[o][1:]) for o in (1, 2))
    print("ETD1 errors", err[1], "orders", p1, "ETD2 errors", err[2], "orders", p2)
    assert np.all(np.abs(p1 - 1) < 0.2), p1
    assert np.all(np.abs(p2 - 2) < 0.4), p2
    assert p1[-1] < p1[0] and p2[-1] < p2[0]  # approaching the asymptotic order
    assert err[2][0] < 0.2 * err[1][0]
    # the nonlinearity is real: the linear evolution alone is far from the reference
    s = SpectralSolver(scene_of(16, BOX, BOX, changes={"spectral.nonlinear": False,
                                                         "run.dt": t_end}))
    g = s.grid
    x, y = np.meshgrid(np.arange(g.nx) * g.hx, np.arange(g.ny) * g.hy)
    load(s, *smooth_fields(x, y, 1))
    s.step()
    snap = s.snapshot()
    linear = np.concatenate([snap["u"].ravel(), snap["f"].ravel()])
    assert np.abs(linear - ref).max() > 20 * err[2][0]  # measured 37x
