"""Harmonic statistics and deterministic relaxation against exact results (DESIGN 3.2):
exact linear propagators + exact OU noise make the equal-time covariances exact at any dt,
here 40x beyond the explicit stability limit 2 / (D (lam + 2 mu) q_max^2) = 0.025.

The reference is independent of the package: the elastic tensor C_ijkl is written out
below from paper Eq. 1 (CModTensor) component by component, M_jl = q_i C_ijkl q_k is
summed here, and the covariance is scipy's `solve_continuous_lyapunov` of
D M S + S M^T D = (2 L kT / area) I; the flexural reference is
kT L_f / (area D_f (kappa q^4 + sigma0 q^2)) per co-dimension (DESIGN 3.3).

False alarms: each statistical test below is ONE family (all observables, all q) judged
at a family-wise alpha = ALPHA = 1e-4 by Bonferroni over its sub-tests, so this file's
15 statistical tests together fail by chance with probability <= 1.5e-3 (tests/README.md).
"""
import numpy as np
import pytest
from scipy import linalg

from spectral.solver import SpectralSolver

from ..reference import written_out_elastic_tensor
from ..scenes import LINEAR
from ..stat_family import assert_family, block_means, family_p_values

SCENE = LINEAR.replace({"run.dt": 1.0, "spectral.nonlinear": False})
# params() names -> scene keys
KEYS = dict(K="model.K_odd", A="model.A_odd", sigma0="model.sigma0", codim="model.codim",
            kT="noise.kT", D="noise.D", D_f="noise.D_f", L="noise.L", L_f="noise.L_f")


SQUARE, MESH_BOX = (16.0, 16.0), (16.0, 8 * np.sqrt(3))  # the latter: a 16 x 16 mesh's


def params(K=0.0, A=0.0, kT=1.0, D=1.0, D_f=1.0, L=1.0, L_f=None, sigma0=0.0, codim=1,
           box=SQUARE):
    return dict(K=K, A=A, kT=kT, D=D, D_f=D_f, L=L, L_f=L if L_f is None else L_f,
                sigma0=sigma0, codim=codim, box=box)


def make(p, dt=1.0, nl="false", seed=3, threads=1, initial="flat"):
    """`nl`: "true" or "false" (the parametrised tests' ids)."""
    changes = {KEYS[k]: v for k, v in p.items() if k != "box"}
    changes.update({"domain.length": list(p["box"]), "run.dt": dt, "run.seed": seed,
                    "run.threads": threads, "run.initial": initial,
                    "spectral.nonlinear": {"true": True, "false": False}[nl]})
    return SpectralSolver(SCENE.replace(changes))


def nyquist_masks(g):
    """Full-layout masks of the kx and ky Nyquist lines (by index: fftfreq puts them at
    -n/2)."""
    ix, iy = np.meshgrid(np.arange(g.nx), np.arange(g.ny))
    return ix == g.nx // 2, iy == g.ny // 2


def exact_covariances(solver, p):
    """scipy-Lyapunov covariance at every grid q (the grid's first derivative vanishes on
    the Nyquist lines, so q_x q_y -> 0 there) and the flexural spectrum."""
    g = solver.grid
    C = written_out_elastic_tensor(2.0, 1.0, p["K"], p["A"])
    nyq_x, nyq_y = nyquist_masks(g)
    area = g.area
    ff = np.zeros((g.ny, g.nx))
    S = np.zeros((g.ny, g.nx, 2, 2))
    for iy, qy in enumerate(g.qy_full):
        for ix, qx in enumerate(g.qx_full):
            if ix == 0 and iy == 0:
                continue
            Q = np.array([[qx * qx, qx * qy], [qx * qy, qy * qy]])
            if nyq_x[iy, ix] or nyq_y[iy, ix]:
                Q[0, 1] = Q[1, 0] = 0.0
            M = np.einsum("ik,ijkl->jl", Q, C)
            S[iy, ix] = linalg.solve_continuous_lyapunov(
                p["D"] * M, 2 * p["L"] * p["kT"] / area * np.eye(2))
            q2 = qx * qx + qy * qy
            ff[iy, ix] = p["kT"] * p["L_f"] / (area * p["D_f"] * (q2 * q2 + p["sigma0"] * q2))
    return ff, S


def unique_modes(g):
    """One of each +-q pair (and the self-conjugate ones), q != 0."""
    qx, qy = np.meshgrid(g.qx_full, g.qy_full)
    nyq_x, nyq_y = nyquist_masks(g)
    keep = (qx > 0) | ((qx == 0) & (qy > 0)) | (nyq_x & (qy >= 0))
    keep |= (qx == 0) & nyq_y
    return keep


def spectra_p_values(ff_b, uu_b, th_ff, th_uu, keep):
    p = family_p_values(ff_b[:, keep], th_ff[keep], "C_ff")
    for i, j in ((0, 0), (0, 1), (1, 0), (1, 1)):
        p.update(family_p_values(uu_b[:, keep, i, j].real, th_uu[keep][:, i, j],
                                 f"C_u{i+1}u{j+1}"))
        if i != j:  # the covariance is real: imaginary parts average to zero
            p.update(family_p_values(uu_b[:, keep, i, j].imag, 0 * th_uu[keep][:, i, j],
                                     f"Im C_u{i+1}u{j+1}"))
    return p


# D, D_f != 1 with L != D and L_f != D_f: swapping L for L/D or L_f for L_f/D_f changes
# every expected value by a factor 2-4
CASES = {
    "K_odd": params(K=0.7),
    "A_odd": params(A=0.6),
    "both": params(K=0.7, A=0.5),
    "L_ne_D": params(K=0.4, A=-0.3, L=2.5),
    "mobilities": params(K=0.4, A=0.5, D=0.5, L=1.5, D_f=2.0, L_f=0.7),
    "sigma0_codim2": params(K=0.3, sigma0=0.4, codim=2),
    "both_mesh_box": params(K=0.7, A=0.5, box=MESH_BOX),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("nonlinear", ["false", "true"])
def test_harmonic_covariances_exact_beyond_explicit_limit(case, nonlinear):
    """All observables at all q of one case: one family at alpha = 1e-4 (Bonferroni)."""
    p = dict(CASES[case])
    # with the coupling on, kT = 1e-6 makes anharmonic corrections ~1e-6, far below the
    # statistical errors (~1e-2); the dealiased nonlinear path runs at every step
    if nonlinear == "true":
        p["kT"] = 1e-6
    # threads = 2 on one nonlinear case: the threaded FFTW/numba path gives the same law
    threads = 2 if (case == "mobilities" and nonlinear == "true") else 1
    s = make(p, dt=1.0, nl=nonlinear, seed=11, threads=threads)
    ff_b, uu_b = block_means(s, n_blocks=24, per_block=200)
    th_ff, th_uu = exact_covariances(s, p)
    assert_family(spectra_p_values(ff_b, uu_b, th_ff, th_uu, unique_modes(s.grid)))


def test_harmonic_initial_state_has_the_exact_distribution():
    """[run] initial = "harmonic": the state before any step, over 400 seeds, has the
    exact covariances (one family at alpha = 1e-4); a flat start would give zero."""
    p = CASES["mobilities"]
    draws_f, draws_u = [], []
    for seed in range(400):
        s = make(p, seed=seed, initial="harmonic")
        acc = s.new_accumulator()
        s.accumulate(acc)
        f, u = s.full_spectra(acc, 1)
        draws_f.append(f)
        draws_u.append(u)
    # 400 independent draws in 20 blocks of 20: block means are close to Gaussian
    ff_b = np.array(draws_f).reshape(20, 20, *draws_f[0].shape).mean(1)
    uu_b = np.array(draws_u).reshape(20, 20, *draws_u[0].shape).mean(1)
    th_ff, th_uu = exact_covariances(s, p)
    assert_family(spectra_p_values(ff_b, uu_b, th_ff, th_uu, unique_modes(s.grid)))


def exact_inplane_propagator(q, t, lam, mu, K, A, D=1.0):
    """exp(-D M(q) t), M from the written-out C tensor, by Cayley-Hamilton (independent
    of scipy's expm and of the package's frame operator)."""
    C = written_out_elastic_tensor(lam, mu, K, A)
    M = np.einsum("i,ijkl,k->jl", q, C, q) * D * t
    tau, det = np.trace(M) / 2, np.linalg.det(M)
    delta = np.sqrt(complex(tau * tau - det))
    sinhc = np.sinh(delta) / delta if abs(delta) > 1e-12 else 1.0
    return (np.exp(-tau) * (np.cosh(delta) * np.eye(2) - sinhc * (M - tau * np.eye(2)))).real


@pytest.mark.parametrize("nonlinear", ["false", "true"])
def test_deterministic_relaxation_of_one_flexural_and_one_inplane_mode(nonlinear):
    K, A, dt, steps = 0.9, 0.6, 0.37, 25
    p = params(K=K, A=A, kT=0.0)
    s = make(p, dt=dt, nl=nonlinear)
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
    # non-normal: the odd moduli rotate u0 (the result is not a multiple of u0), so the
    # check above could not pass with a diagonal (even) propagator
    even = exact_inplane_propagator(q, t, 2.0, 1.0, 0.0, 0.0) @ u0
    assert np.abs(s.u[:, iy, ix] - even).max() > 1e-3 * np.abs(u_exact).max()
