"""Harmonic statistics and deterministic relaxation against exact results (DESIGN 3.2):
exact linear propagators + exact OU noise make the equal-time covariances exact at any dt,
here 40x beyond the explicit stability limit 2 / (D (lam + 2 mu) q_max^2) = 0.025."""
import numpy as np
import pytest
from scipy import stats

from oddmem.linear import frame_operator, lyapunov_2x2, dynamical_matrix, elastic_tensor
from oddmem.scene import parse_scene
from spectral.solver import SpectralSolver

SCENE = """
[model]
lam = 2.0
mu = 1.0
kappa = 1.0
K_odd = {K}
A_odd = {A}
[noise]
kT = {kT}
L = {L}
L_f = {L}
[domain]
n = [16, 16]
length = [{lx}, {ly}]
[run]
dt = {dt}
steps = 1
seed = {seed}
[spectral]
nonlinear = {nl}
"""


SQUARE, MESH_BOX = (16.0, 16.0), (16.0, 8 * np.sqrt(3))  # the latter: a 16 x 16 mesh's


def make(K=0.0, A=0.0, kT=1.0, L=1.0, dt=1.0, nl="false", seed=3, box=SQUARE):
    return SpectralSolver(parse_scene(SCENE.format(K=K, A=A, kT=kT, L=L, dt=dt, nl=nl,
                                                   seed=seed, lx=box[0], ly=box[1])))


def block_means(solver, n_blocks, per_block, burn=200):
    for _ in range(burn):
        solver.step()
    ff, uu = [], []
    for _ in range(n_blocks):
        acc = solver.new_accumulator()
        for _ in range(per_block):
            solver.step()
            solver.accumulate(acc)
        f, u = solver.full_spectra(acc, per_block)
        ff.append(f)
        uu.append(u)
    return np.array(ff), np.array(uu)


def nyquist_masks(g):
    """Full-layout masks of the kx and ky Nyquist lines (by index: fftfreq puts them at
    -n/2)."""
    ix, iy = np.meshgrid(np.arange(g.nx), np.arange(g.ny))
    return ix == g.nx // 2, iy == g.ny // 2


def exact_covariances(solver, K, A, kT, L):
    """Lyapunov covariance at every grid q (Q_xy = 0 on Nyquist lines, where the grid's
    first derivative vanishes) and the flexural kT L_f / (area D_f kappa q^4)."""
    g = solver.grid
    qx, qy = np.meshgrid(g.qx_full, g.qy_full)
    nyq_x, nyq_y = nyquist_masks(g)
    nyq = nyq_x | nyq_y
    Q = np.stack([np.stack([qx * qx, np.where(nyq, 0, qx * qy)], -1),
                  np.stack([np.where(nyq, 0, qx * qy), qy * qy], -1)], -2)
    Q[0, 0] = np.eye(2)
    M = dynamical_matrix(Q, elastic_tensor(2.0, 1.0, K, A))
    S = lyapunov_2x2(M, 2 * L * kT / g.area * np.eye(2))
    q2 = qx ** 2 + qy ** 2
    q2[0, 0] = 1.0
    return kT * L / (g.area * q2 ** 2), S


def unique_modes(g):
    """One of each +-q pair (and the self-conjugate ones), q != 0."""
    qx, qy = np.meshgrid(g.qx_full, g.qy_full)
    nyq_x, nyq_y = nyquist_masks(g)
    keep = (qx > 0) | ((qx == 0) & (qy > 0)) | (nyq_x & (qy >= 0))
    keep |= (qx == 0) & nyq_y
    return keep


def z_scores(blocks, theory):
    """Per-q z-scores from block means: Student t with n_b - 1 dof mapped to normal."""
    nb = blocks.shape[0]
    mean, se = blocks.mean(0), blocks.std(0, ddof=1) / np.sqrt(nb)
    exact = se == 0  # e.g. the imaginary part of a self-conjugate mode
    assert np.all(mean[exact] == theory[exact])
    mean, se, theory = mean[~exact], se[~exact], theory[~exact]
    t = (mean - theory) / se
    return stats.norm.ppf(stats.t.cdf(t, nb - 1))


def assert_statistics(blocks, theory, label):
    z = z_scores(blocks, theory)
    chi2 = float(np.sum(z ** 2))
    p = stats.chi2.sf(chi2, z.size)
    assert p > 1e-3, f"{label}: chi2 = {chi2:.1f} for {z.size} q (p = {p:.2g})"
    nz = np.abs(theory) > 1e-3 * np.abs(theory).max()
    if nz.any():
        ratios = blocks[:, nz] / theory[nz]
        per_block = ratios.mean(1)
        mean, err = per_block.mean(), per_block.std(ddof=1) / np.sqrt(per_block.size)
        assert abs(mean - 1) < 4 * err + 1e-12, f"{label}: mean ratio {mean:.4f} +- {err:.4f}"
    return p


CASES = [(0.7, 0.0, 1.0, SQUARE), (0.0, 0.6, 1.0, SQUARE), (0.7, 0.5, 1.0, SQUARE),
         (0.4, -0.3, 2.5, SQUARE), (0.7, 0.5, 1.0, MESH_BOX)]


@pytest.mark.parametrize("K,A,L,box", CASES,
                         ids=["K_odd", "A_odd", "both", "L_ne_D", "both_mesh_box"])
@pytest.mark.parametrize("nonlinear", ["false", "true"])
def test_harmonic_covariances_exact_beyond_explicit_limit(K, A, L, box, nonlinear):
    # with the coupling on, kT = 1e-6 makes anharmonic corrections ~1e-6, far below the
    # statistical errors (~1e-2); the dealiased nonlinear path runs at every step
    kT = 1.0 if nonlinear == "false" else 1e-6
    s = make(K=K, A=A, kT=kT, L=L, dt=1.0, nl=nonlinear, seed=11, box=box)
    ff_b, uu_b = block_means(s, n_blocks=24, per_block=200)
    th_ff, th_uu = exact_covariances(s, K, A, kT, L)
    keep = unique_modes(s.grid)
    assert_statistics(ff_b[:, keep], th_ff[keep], "C_ff")
    for i, j in ((0, 0), (0, 1), (1, 0), (1, 1)):
        assert_statistics(uu_b[:, keep, i, j].real, th_uu[keep][:, i, j], f"C_u{i+1}u{j+1}")
        if i != j:  # the covariance is real: imaginary parts average to zero
            assert_statistics(uu_b[:, keep, i, j].imag, 0 * th_uu[keep][:, i, j],
                              f"Im C_u{i+1}u{j+1}")


def exact_inplane_propagator(q, t, lam, mu, K, A, D=1.0):
    """exp(-D q^2 M_frame t) by Cayley-Hamilton (independent of scipy's expm),
    rotated from the (longitudinal, transverse) frame to the lab frame."""
    Mf = frame_operator(lam, mu, K, A)
    z = D * np.dot(q, q) * t
    tau, det = np.trace(Mf) / 2, np.linalg.det(Mf)
    delta = np.sqrt(complex(tau * tau - det))
    sinhc = np.sinh(z * delta) / delta if abs(delta) > 1e-12 else z
    Ef = (np.exp(-z * tau) * (np.cosh(z * delta) * np.eye(2) - sinhc * (Mf - tau * np.eye(2)))).real
    qh = np.asarray(q, float) / np.linalg.norm(q)
    R = np.column_stack([qh, [qh[1], -qh[0]]])  # columns: q_hat, eps q_hat
    return R @ Ef @ R.T


@pytest.mark.parametrize("nonlinear", ["false", "true"])
def test_deterministic_relaxation_of_one_flexural_and_one_inplane_mode(nonlinear):
    K, A, dt, steps = 0.9, 0.6, 0.37, 25
    s = make(K=K, A=A, kT=0.0, dt=dt, nl=nonlinear)
    iy, ix = 2, 3
    amp = 1e-7  # small: with the coupling on, the nonlinear terms are ~amp^2
    s.f[0, iy, ix] = amp * (0.3 + 0.4j)
    u0 = amp * np.array([0.5 - 0.2j, -0.1 + 0.7j])
    s.u[:, iy, ix] = u0
    for _ in range(steps):
        s.step()
    q = np.array([s.grid.kx[ix], s.grid.ky[iy]])
    t = steps * dt
    f_exact = amp * (0.3 + 0.4j) * np.exp(-np.dot(q, q) ** 2 * t)
    u_exact = exact_inplane_propagator(q, t, 2.0, 1.0, K, A) @ u0
    assert abs(s.f[0, iy, ix] - f_exact) < 1e-9 * abs(f_exact)
    assert np.abs(s.u[:, iy, ix] - u_exact).max() < 1e-9 * np.abs(u_exact).max()
    # non-normal: the transient differs from both eigen-decays (odd moduli couple L and T)
    assert np.abs(s.u[:, iy, ix]).max() > 0
