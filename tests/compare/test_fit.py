"""Issue 4 test 4: fits recover known exponents; effective-moduli inversion round-trips."""
import numpy as np
import pytest

from compare import fit, measure, theory as th

from .conftest import CROSSOVER


def test_fits_recover_exponents_within_errors(crossover_run):
    run = measure.load(crossover_run)
    sp = measure.radial_spectrum(run)
    res = fit.fit_exponents(sp, run.moduli, run.area, q_th=CROSSOVER["q_c"],
                            q_iso=sp.q.max(), seed=1)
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
    assert fit.auto_window(q, 1.0, 10.0) == ([0.1, 1.0], False)
    w, ext = fit.auto_window(q, 0.25, 10.0)
    assert ext and w == [0.1, pytest.approx(0.5)]
    assert fit.auto_window(q, 5.0, 3.0)[0][1] == pytest.approx(1.5)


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
