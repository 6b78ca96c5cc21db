"""Fits recover known exponents; effective-moduli inversion round-trips.

The fits start from the one-loop prediction (eta 0.8, eta_u 0.4, theta 2.4 or 2); the
synthetic truths below differ from it, so a fit that does not move fails. The data carry
terms the fit model does not contain (lattice corrections 1 - 0.02 q^2 on every
spectrum; a crossover of another shape in test_fit_eta_with_a_smooth_crossover).
"""
import warnings

import numpy as np
import pytest

from compare import fit, measure, synthetic as sy, theory as th

from .conftest import CROSSOVER


# The sum-form data of these tests are the crossover model itself: they test that model
# over the whole window below q_th. The defaults (the power model below 0.3 q_th) are
# for RG-shaped crossovers (docs/validation/fit.md, tests/compare/test_fit_robust.py).
CROSSOVER_MODEL = {"model": "crossover", "window_fraction": 1.0}


def fit_mismatched(tmp_path, K, A, truth, shape=1.0, seed=11, **fit_options):
    m = th.Moduli(20.0, 20.0, 1.0, K, A)
    ff, frame = sy.shaped_crossover_spectra(m, 64.0 ** 2, 1.0, truth["eta"],
                                            truth["eta_u"], truth["u1u2"], shape,
                                            lattice=0.02)
    path = tmp_path / f"mismatched-{seed}.h5"
    sy.write_synthetic_run(path, sy.scene_text(K_odd=K, A_odd=A), ff, frame, n_blocks=64,
                           block_samples=20, seed=seed)
    run = measure.load(path)
    sp = measure.radial_spectrum(run)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return fit.fit_exponents(sp, run.moduli, run.area, q_th=1.0, q_iso=sp.q.max(),
                                 seed=1, **fit_options)


# systematic allowance for the lattice term the model lacks (measured: eta -0.04,
# eta_u +0.01 at 1 - 0.02 q^2, seeds 11 and 12); statistical: 3.5 reported errors
SYSTEMATIC = {"eta": 0.06, "eta_u": 0.02, "u1u2": 0.0}


@pytest.mark.parametrize("K,A,theta", [(0.0, 2.0, 2.2), (2.0, 0.0, 2.3)],
                         ids=["A_odd", "K_odd"])
def test_fit_moves_from_the_prediction_to_a_different_truth(tmp_path, K, A, theta):
    """Truth eta 0.65, eta_u 0.3, theta 2.2 (A_odd; prediction 2.4) or 2.3 (K_odd: the
    theta = 2 path) with lattice corrections: recovered within 3.5 errors + the stated
    systematic, and eta, eta_u many errors away from where the fit started."""
    truth = {"eta": 0.65, "eta_u": 0.3, "u1u2": theta}
    res = fit_mismatched(tmp_path, K, A, truth, **CROSSOVER_MODEL)
    assert res["predicted"]["u1u2"] == (2.0 if K else pytest.approx(2.4))
    for key, true in truth.items():
        v = res[key]
        assert np.isfinite(v["error"]) and v["error"] > 0
        assert abs(v["value"] - true) < 3.5 * v["error"] + SYSTEMATIC[key], (key, v)
    for key in ("eta", "eta_u"):  # it moved: the start is > 8 errors from the result
        assert abs(res[key]["value"] - res["predicted"][key]) > 8 * res[key]["error"], key
    assert res["fits"]["u1u2"]["p_value"] > 1e-4


def test_fit_eta_with_a_smooth_crossover(tmp_path):
    """A crossover of another shape (s = 2) with the default fit (the power law below
    0.3 q_th). With the crossover model and a free tension the tension absorbed the
    crossover, eta 1.004 +- 0.016 (p = 0.8), +0.35. Measured with the default (seeds
    11-18): eta 0.42-0.64, errors 0.06-0.08: the local slope of a crossover that has not
    finished 0.3 q_c below it, -0.14 on average, inside the stated errors
    (docs/validation/fit.md). Catches a default that returns to the crossover model or a
    window reaching into the crossover (both +0.3 or more)."""
    truth = {"eta": 0.65, "eta_u": 0.3, "u1u2": 2.2}
    res = fit_mismatched(tmp_path, 0.0, 2.0, truth, shape=2.0)
    v = res["eta"]
    assert abs(v["value"] - 0.65) < 3.5 * v["error"] + SYSTEMATIC["eta"], v


def test_autocorrelation_correction_on_correlated_blocks():
    """AR(1) block series, phi = 0.6: tau_int = (1 + phi) / (1 - phi) = 4. The corrected
    standard errors make the column means' z-scores unit normal; without the correction
    their spread would be sqrt(4) = 2."""
    rng = np.random.default_rng(5)
    phi, nb, cols = 0.6, 400, 300
    x = np.zeros((nb, cols))
    x[0] = rng.standard_normal(cols) / np.sqrt(1 - phi ** 2)
    for i in range(1, nb):
        x[i] = phi * x[i - 1] + rng.standard_normal(cols)
    mean, se, tau = measure.mean_and_error(x + 3.0)
    assert np.mean(tau) == pytest.approx(4.0, rel=0.15)
    z = (mean - 3.0) / se
    assert 0.85 < np.std(z) < 1.15
    naive = x.std(0, ddof=1) / np.sqrt(nb)
    assert np.std((mean - 3.0) / naive) > 1.6


def test_fits_recover_exponents_within_errors(crossover_run):
    run = measure.load(crossover_run)
    sp = measure.radial_spectrum(run)
    res = fit.fit_exponents(sp, run.moduli, run.area, q_th=CROSSOVER["q_c"],
                            q_iso=sp.q.max(), seed=1, **CROSSOVER_MODEL)
    for key, true in (("eta", 0.8), ("eta_u", 0.4), ("u1u2", 2.4), ("tension", 0.0)):
        v = res[key]
        assert np.isfinite(v["error"]) and v["error"] > 0
        assert abs(v["value"] - true) < 3.5 * v["error"], (key, v)
    assert res["eta"]["error"] < 0.05 and res["eta_u"]["error"] < 0.03
    for name in ("ff", "u1u1", "u1u2"):
        assert 0.001 < res["fits"][name]["p_value"], res["fits"][name]
    lo, hi = res["window"]
    assert lo == pytest.approx(sp.q.min()) and hi <= CROSSOVER["q_c"]


def test_standard_errors_match_block_scatter(crossover_run):
    run = measure.load(crossover_run)
    sp = measure.axis_spectrum(run)
    ff = run.moduli.kT / (run.area * (sp.q ** 4 + sp.q ** 3.2))   # the synthetic truth
    z = (sp.mean["ff"] - ff) / sp.se["ff"]
    assert 0.5 < np.std(z) < 1.6
    assert abs(np.mean(z)) < 4 / np.sqrt(len(z))


def test_window_rule():
    q = np.arange(1, 40) * 0.1
    assert fit.auto_window(q, 1.0, 10.0, fraction=1.0) == ([0.1, 1.0], False)
    w, ext = fit.auto_window(q, 0.25, 10.0, fraction=1.0)
    assert ext and w == [0.1, pytest.approx(0.5)]
    assert fit.auto_window(q, 5.0, 3.0, fraction=1.0)[0][1] == pytest.approx(1.5)
    # the default upper end: WINDOW_FRACTION q_th, and the mesh's lattice end
    assert fit.auto_window(q, 2.0, 10.0)[0][1] == pytest.approx(fit.WINDOW_FRACTION * 2.0)
    assert fit.auto_window(q, 5.0, 10.0, q_lattice=0.75)[0][1] == pytest.approx(0.7)


@pytest.mark.parametrize("K,A", [(0.0, 3.0), (4.0, 0.0), (0.0, 0.0)])
def test_inversion_round_trips_on_harmonic_input(K, A):
    m = th.Moduli(13.0, 9.0, 1.7, K, A, kT=0.8, D=1.3)
    area = 50.0
    q = np.geomspace(0.05, 2.0, 7)
    cut = th.inplane_qcut(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, area)
    eff = measure.effective_inplane(q, cut["u1u1"], cut["u1u2"], cut["u2u2"], m, area)
    for key, val in (("lam", 13.0), ("mu", 9.0), ("K_odd", K), ("A_odd", A)):
        assert np.allclose(eff[key], val, rtol=1e-10, atol=1e-10)
    ff = th.flexural_covariance(q ** 2, 1.7, 0.8, 1.0, 1.0, area, sigma0=0.3)
    assert np.allclose(measure.effective_kappa(q, ff, m, area, sigma=0.3), 1.7, rtol=1e-12)
