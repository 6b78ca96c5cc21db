"""Low-temperature mesh spectra against harmonic theory.

Low temperature (kT = 1e-4) makes the sheet harmonic; the thermal tension of the fixed box
and the geometric nonlinearity are O(kT). Errors are block standard errors (blocks much
longer than the slowest mode's relaxation time). Each statistical test is one family at
alpha = 1e-4 (tests/stat_family.py, tests/README.md); the kappa fit keeps its stated
3 % tolerance and 4 standard errors.
"""
import numpy as np
import pytest
from scipy.stats import norm

from mesh.probe import AREA_PER_VERTEX
from mesh.solver import MeshSolver
from oddmem.linear import inplane_covariance


from ..reference import triangular_flexural_symbol, triangular_inplane_symbol
from ..stat_family import assert_family, chi2_p_value, family_p_values, max_z_p_value
from ..scenes import mesh_variant
from .conftest import half_plane, sample_spectra
from mesh.stability import linear_dt_limit_of_scene

KT = 1e-4
INPLANE = dict(lam=1.0, mu=1.0, C2=0.25, kappa=1.0, kT=KT, dt=0.04, threads=1)


def inplane_run(scene_of, **odd):
    s = MeshSolver(scene_of(n=(24, 24), seed=11, **INPLANE, **odd))
    ff, uu, ff_err, uu_err = sample_spectra(s, equilibrate=2000, n_blocks=30,
                                            block_steps=5000, sample_every=20)
    return s, uu, uu_err


def zscores_against_continuum(s, uu, uu_err, K_odd, A_odd, q_max=0.45):
    """z of Re uu_11, uu_22, uu_12 for 0 < |q| < q_max (lattice bias there < 1.5 %)."""
    lam_c = 1.0 + 8 * 0.25
    z = []
    for iy, ix in half_plane(s.qx, s.qy, q_max):
        theory = inplane_covariance(s.qx[ix], s.qy[iy], lam_c, 1.0, K_odd, A_odd, kT=KT,
                                    area=s.area)
        for i, j in ((0, 0), (1, 1), (0, 1)):
            z.append((uu[iy, ix, i, j].real - theory[i, j]) / uu_err[iy, ix, i, j])
    return np.array(z)


@pytest.mark.parametrize("odd", [dict(K_odd=0.8, A_odd=0.0), dict(K_odd=0.0, A_odd=2.0)],
                         ids=["K_odd", "A_odd"])
def test_inplane_spectra_equal_continuum_lyapunov(scene_of, odd):
    """One family at alpha = 1e-4 (Bonferroni over: the chi-square of all z, the largest
    |z| (Sidak over the N z-scores), and C_u1u2(q1, 0) against theory)."""
    s, uu, uu_err = inplane_run(scene_of, **odd)
    z = zscores_against_continuum(s, uu, uu_err, **odd)
    family = {**chi2_p_value(z, "C_uu"), **max_z_p_value(z, "C_uu")}
    # sign and size of C_u1u2 along (q, 0) at the smallest q
    lam_c = 3.0
    theory = inplane_covariance(s.qx[1], 0.0, lam_c, 1.0, kT=KT, area=s.area, **odd)[0, 1]
    measured, err = uu[0, 1, 0, 1].real, uu_err[0, 1, 0, 1]
    family[f"C_u1u2(q1, 0) {measured:.4g} +- {err:.2g} vs {theory:.4g}"] = 2 * norm.sf(
        abs(measured - theory) / err)
    print(odd, {k: f"{v:.3g}" for k, v in family.items()})
    assert_family(family)
    assert np.sign(measured) == np.sign(theory) and abs(theory) > 5 * err


def test_flexural_spectrum_gives_kappa(scene_of):
    """kappa from C_ff at small q: kT / (area q^4 C_ff) with the lattice's exact dispersion
    kappa_lat(q) / kappa (tests/mesh/test_moduli: -> 1 as q -> 0) divided out, fitted over
    0 < |q| < 0.9 (the run is long enough that the 3 % tolerance is > 4 standard errors)."""
    s = MeshSolver(scene_of(n=(12, 12), seed=5, **INPLANE))
    ff, uu, ff_err, _ = sample_spectra(s, equilibrate=5000, n_blocks=45,
                                       block_steps=20000, sample_every=50)
    kap, wts = [], []
    for iy, ix in half_plane(s.qx, s.qy, 0.9):
        q = np.array([s.qx[ix], s.qy[iy]])
        dispersion = triangular_flexural_symbol(*q, 1.0) / (AREA_PER_VERTEX * (q @ q) ** 2)
        k_eff = KT / (s.area * (q @ q) ** 2 * ff[iy, ix]) / dispersion
        k_err = k_eff * ff_err[iy, ix] / ff[iy, ix]
        kap.append(k_eff)
        wts.append(1 / k_err ** 2)
        print(f"  q = ({q[0]:.3f}, {q[1]:.3f}): kappa_eff = {k_eff:.4f} +- {k_err:.4f}"
              f" (lattice dispersion {dispersion:.4f})")
    kap, wts = np.array(kap), np.array(wts)
    kappa = np.sum(wts * kap) / wts.sum()
    err = 1 / np.sqrt(wts.sum())
    print(f"kappa = {kappa:.4f} +- {err:.4f} from {len(kap)} modes")
    assert abs(kappa - 1.0) < 0.03 and abs(kappa - 1.0) < 4 * err and err < 0.0075


def test_mobilities_and_noise_strengths_enter_as_L_over_D(scene_of):
    """D = 0.5, L = 1.5, D_f = 2, L_f = 0.7 on a harmonic 12 x 12 sheet: C_ff is
    (L_f / D_f) kT / (N S(q)) and C_uu the Lyapunov solution of
    D M_lat S + S M_lat^H D = (2 L kT / area) I with the lattice's exact symbols
    (tests/reference.py, written out), at every mode with |q| < 2. Mixing L with L/D (or L_f with L_f/D_f)
    changes every expected value by 2x or more. One family (chi-square and mean ratio of
    each observable) at alpha = 1e-4."""
    from scipy.linalg import solve_continuous_lyapunov

    probe = mesh_variant(n=(12, 12), lam=1.0, mu=1.0, C2=0.25, kappa=1.0, kT=KT, D=0.5,
                         D_f=2.0, seed=21, threads=1, dt=0.001,
                         changes={"noise.L": 1.5, "noise.L_f": 0.7})
    dt = 0.5 * linear_dt_limit_of_scene(probe)
    s = MeshSolver(probe.replace({"run.dt": dt}))
    assert s.scene.L == 1.5 and s.scene.L_f == 0.7
    # slowest mode: in-plane, rate D mu q_min^2 = 0.14 per unit time: blocks of ~20
    # relaxation times; the mean ratios come out with errors ~0.5 %
    n_blocks, block_time = 24, 150.0
    steps = int(block_time / dt) // 20 * 20
    bff, buu = [], []
    s.advance(int(50 / dt))
    for _ in range(n_blocks):
        acc = s.new_accumulator()
        for _ in range(steps // 20):
            s.advance(20)
            s.accumulate(acc)
        ff, uu = s.full_spectra(acc, steps // 20)
        bff.append(ff)
        buu.append(uu)
    bff, buu = np.array(bff), np.array(buu)
    modes = half_plane(s.qx, s.qy, 2.0)
    th_ff, th_uu = [], []
    for iy, ix in modes:
        q = (s.qx[ix], s.qy[iy])
        th_ff.append((0.7 / 2.0) * KT / (s.n * triangular_flexural_symbol(*q, 1.0)))
        M = triangular_inplane_symbol(*q, 1.0, 1.0, C2=0.25) / AREA_PER_VERTEX
        th_uu.append(solve_continuous_lyapunov(0.5 * M, 2 * 1.5 * KT / s.area * np.eye(2)))
    iy, ix = np.array(modes).T
    th_ff, th_uu = np.array(th_ff), np.array(th_uu)
    p = family_p_values(bff[:, iy, ix], th_ff, "C_ff")
    for i, j in ((0, 0), (1, 1), (0, 1)):
        p.update(family_p_values(buu[:, iy, ix, i, j].real, th_uu[:, i, j].real,
                                 f"C_u{i+1}u{j+1}"))
    print({k: f"{v:.3g}" for k, v in p.items()})
    assert_family(p)
