"""The odd ratio R(q) = odd^R(q) / mu^R(q) of `oddmem fit` (compare.measure.
odd_ratio_spectrum, compare.fit.fit_odd_ratio): on synthetic run files whose in-plane
spectra are harmonic with prescribed running moduli (compare.synthetic.
running_moduli_spectra), the estimator recovers the prescribed R_K = K_odd^R / mu^R ~
q^0.4 and R_A = A_odd^R / mu^R (flat) within its errors, the slope fit recovers 0.4
and 0 within its error, and the estimators that drop or misread the odd modulus fail
the same checks. Each statistical test states its false-alarm rate (tests/README.md)."""
import json
import math
import warnings

import numpy as np
import pytest
from scipy import stats
from scipy.optimize import curve_fit

import oddmem
from compare import fit, measure, rg, synthetic as sy, theory as th
from compare.fit.odd_ratio import fit_slope, predicted_asymptotic, predicted_window
from oddmem.cli import main
from tests.stat_family import assert_family, chi2_p_value, max_z_p_value, t_to_z

# lam^R = mu^R = 20 (q/Q0)^0.4 (an Aronovitz-Lubensky-like eta_u = 0.4), the odd modulus
# a tenth of lam + 2 mu at Q0 as in the paper; K_odd^R ~ q^0.8 (R_K ~ q^0.4), A_odd^R ~
# q^0.4 (R_A flat)
N, Q0, LAM0, ODD0, ETA_U = 32, 1.0, 20.0, 6.0, 0.4
AREA = float(N * N)
SLOPES = {"K_odd": ETA_U, "A_odd": 0.0}
N_BLOCKS = 64
# one fitted slope against its truth, two-sided at 4 sigma (6e-5)
Z_SLOPE = 4.0


def running(odd):
    """The prescribed running moduli of the K_odd or the A_odd scene."""
    def moduli(q):
        x = (q / Q0) ** ETA_U
        odd_r = ODD0 * x * (x if odd == "K_odd" else 1.0)
        zero = np.zeros_like(q)
        return {"kappa": np.ones_like(q), "lam": LAM0 * x, "mu": LAM0 * x,
                "K_odd": odd_r if odd == "K_odd" else zero,
                "A_odd": odd_r if odd == "A_odd" else zero}
    return moduli


def prescribed_ratio(odd, q):
    r = running(odd)(np.asarray(q, float))
    return r[odd] / r["mu"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """{odd: (Run, radial spectrum)} of the K_odd and the A_odd scene (n = 32, 64 blocks
    of 20 independent samples)."""
    out = {}
    for i, odd in enumerate(("K_odd", "A_odd")):
        m = th.Moduli(LAM0, LAM0, 1.0, **{odd: ODD0})
        ff, frame = sy.running_moduli_spectra(m, AREA, running(odd))
        path = tmp_path_factory.mktemp("odd") / f"{odd}.h5"
        sy.write_synthetic_run(path, sy.scene_text(n=N, **{odd: ODD0}), ff, frame,
                               n_blocks=N_BLOCKS, block_samples=20, seed=40 + i)
        run = measure.load(path)
        out[odd] = (run, measure.radial_spectrum(run))
    return out


def recovery_p_values(value, error, truth, label):
    """One family's sub-tests of per-q values against the truth: the chi-square of the
    z-scores (Student t of N_BLOCKS - 1 dof mapped to normal), their largest |z| (Sidak)
    and their mean (sqrt(n) mean z ~ N(0, 1): a bias common to all q, which the
    chi-square dilutes)."""
    z = t_to_z((np.asarray(value) - truth) / np.asarray(error), N_BLOCKS - 1)
    out = {**chi2_p_value(z, label), **max_z_p_value(z, label)}
    mean = float(np.mean(z) * math.sqrt(z.size))
    out[f"{label} sqrt(n) mean z = {mean:.2f}"] = 2 * stats.norm.sf(abs(mean))
    return out


def frame_spectra(source):
    """(C_LL, C_LT, C_TT) of a cut's means or blocks."""
    return [source[k] for k in ("u1u1", "u1u2", "u2u2")]


# ------------------------------------------------------------------- the estimator --
@pytest.mark.parametrize("odd", ["K_odd", "A_odd"])
def test_odd_ratio_recovers_the_prescribed_ratio_within_its_errors(runs, odd):
    """One family (ALPHA) per scene: R(q) on every radial shell against the prescribed
    odd^R / mu^R."""
    run, sp = runs[odd]
    ratio = measure.odd_ratio_spectrum(sp, run.moduli, run.area)
    assert ratio["observable"] == {"K_odd": "K_odd/mu", "A_odd": "A_odd/mu"}[odd]
    assert ratio["cut"] == "radial" and ratio["blocks"].shape == (N_BLOCKS, len(sp.q))
    truth = prescribed_ratio(odd, sp.q)
    assert_family(recovery_p_values(ratio["value"], ratio["error"], truth, odd))
    # the errors resolve the odd signal: at most a third of it on the median shell
    assert np.median(ratio["error"] / truth) < 1 / 3


def wrong_estimates(odd, sp, m, area):
    """Estimators that misread the odd modulus, {name: R per q of the mean spectra}.
    (An inversion whose mu ignores C_LT is off by O((odd / mu)^2), about 2 % here: below
    these errors, and no test of them.)"""
    ll, lt, tt = frame_spectra(sp.mean)
    other = "A_odd" if odd == "K_odd" else "K_odd"
    right = measure.odd_ratio(sp.q, ll, lt, tt, m, area, odd)
    return {"C_LT with the opposite sign": measure.odd_ratio(sp.q, ll, -lt, tt, m, area, odd),
            f"{other} fitted instead of {odd}": measure.odd_ratio(sp.q, ll, lt, tt, m, area,
                                                                 other),
            "the even inversion (no odd modulus, R = 0)": 0 * right,
            "twice the ratio": 2 * right}


@pytest.mark.parametrize("odd", ["K_odd", "A_odd"])
def test_estimators_that_misread_the_odd_modulus_fail_the_recovery_check(runs, odd):
    """The family of the test above rejects each wrong estimate (with the estimator's
    errors; deterministic on these seeds, and by far: each moves R by about its own
    size, several errors on most shells)."""
    run, sp = runs[odd]
    ratio = measure.odd_ratio_spectrum(sp, run.moduli, run.area)
    truth = prescribed_ratio(odd, sp.q)
    for name, value in wrong_estimates(odd, sp, run.moduli, run.area).items():
        with pytest.raises(AssertionError, match="sub-tests below alpha/m"):
            assert_family(recovery_p_values(value, ratio["error"], truth, name))


# ------------------------------------------------------------------- the slope fit --
@pytest.mark.parametrize("odd", ["K_odd", "A_odd"])
def test_slope_of_the_ratio_is_the_prescribed_one_within_its_error(runs, odd):
    """K_odd / mu ~ q^0.4, A_odd / mu flat: each within Z_SLOPE errors (2 checks at
    6e-5), and the K_odd error small enough (< 0.1) to tell 0.4 from 0."""
    run, sp = runs[odd]
    ratio = measure.odd_ratio_spectrum(sp, run.moduli, run.area)
    window = (sp.q[0], sp.q.max() / 2)   # the largest window of the rule: q_iso / 2
    got = fit.fit_odd_ratio(ratio, run.moduli, run.area, window, seed=3)
    slope = got["slope"]
    assert abs(slope["value"] - SLOPES[odd]) < Z_SLOPE * slope["error"], slope
    assert slope["error"] < (0.1 if odd == "K_odd" else 0.25), slope
    assert slope["error_kind"] == "bootstrap over blocks (per run)"
    assert got["fit"]["n_points"] == int(np.sum(sp.q <= window[1] * (1 + 1e-12)))
    # the per-q arrays cover the whole cut; the window is the fit's
    assert len(got["q"]) == len(got["value"]) == len(got["error"]) == len(sp.q)
    assert got["window"] == [float(window[0]), float(window[1])]


def test_the_slope_fit_recovers_a_noise_free_power_law_and_its_error_scales_with_the_noise():
    """R = 0.3 (q / 0.5)^0.7 on 12 q with 5 % block scatter: the fitted slope is 0.7 to
    the optimizer's tolerance on the exact curve, and the bootstrap error doubles with
    the scatter (the same blocks, twice the deviations)."""
    q = np.geomspace(0.2, 1.5, 12)
    truth = 0.3 * (q / 0.5) ** 0.7
    exact, _ = fit_slope(q, truth, 0.05 * truth, truth[None, :], np.ones(12),
                         np.random.default_rng(0))
    assert exact["value"] == pytest.approx(0.7, abs=1e-8)
    noise = np.random.default_rng(5).standard_normal((64, 12))
    errors = []
    for scatter in (0.05, 0.1):
        blocks = truth * (1 + scatter * noise)
        mean, se, tau = measure.mean_and_error(blocks)
        slope, _ = fit_slope(q, mean, se, blocks, tau, np.random.default_rng(1))
        errors.append(slope["error"])
    assert errors[1] / errors[0] == pytest.approx(2.0, rel=0.05)


@pytest.mark.parametrize("odd", ["K_odd", "A_odd"])
def test_predicted_window_is_the_rg_ratio_fitted_with_the_runs_weights(odd):
    """predicted_window against an independent fit (scipy curve_fit) of the RG's
    odd^R / mu^R (compare.rg.scene_flow) at the same q with the same errors as weights;
    predicted_asymptotic: eta_u = 2 d_c / (4 + d_c) = 0.4 for K_odd, 0 for A_odd."""
    m = th.Moduli(LAM0, LAM0, 1.0, **{odd: ODD0})
    q = 2 * np.pi / N * np.arange(1, 8)
    error = 0.02 + 0.01 * np.arange(7)
    got, status = predicted_window(m, AREA, math.pi, odd, q, error)
    assert status["status"] == "fitted"
    r = rg.scene_flow(m, math.pi, N).at(q)
    exact = r[odd] / r["mu"]
    (_, slope), _ = curve_fit(lambda x, c, s: c * x ** s, q, exact, p0=(exact[0], 0.0),
                              sigma=error)
    assert got == pytest.approx(slope, abs=1e-6)
    assert predicted_asymptotic(m, odd) == {"K_odd": 0.4, "A_odd": 0.0}[odd]


# -------------------------------------------------------------------- the output --
def test_fit_text_and_json_report_the_odd_ratio(runs, capsys):
    path = runs["K_odd"][0].path
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        assert main(["fit", path]) == 0
        text = capsys.readouterr().out
        assert main(["fit", path, "--json"]) == 0
        res = json.loads(capsys.readouterr().out)
        api = oddmem.fit(path)
    ratio = res["odd_ratio"]
    assert {"observable", "q", "value", "error", "slope", "window", "fit",
            "predicted_window"} <= set(ratio)
    assert ratio["observable"] == "K_odd/mu" and ratio["window"] == res["window"]
    slope = ratio["slope"]
    assert {"value", "error", "predicted_window", "predicted_asymptotic", "z",
            "error_kind"} <= set(slope)
    assert slope["predicted_asymptotic"] == 0.4 and math.isfinite(slope["predicted_window"])
    assert api["odd_ratio"]["slope"]["value"] == slope["value"]
    line = next(t for t in text.splitlines() if t.startswith("odd ratio K_odd/mu"))
    assert f"slope {slope['value']:.4g} +- {slope['error']:.2g}" in line
    assert f"RG window {slope['predicted_window']:.4g}" in line


def test_a_scene_without_odd_moduli_has_no_odd_ratio(tmp_path, capsys):
    m = th.Moduli(LAM0, LAM0, 1.0)
    ff, frame = sy.running_moduli_spectra(m, 16.0 ** 2, lambda q: {
        "kappa": np.ones_like(q), "lam": LAM0 + 0 * q, "mu": LAM0 + 0 * q,
        "K_odd": 0 * q, "A_odd": 0 * q})
    path = str(sy.write_synthetic_run(tmp_path / "even.h5", sy.scene_text(n=16), ff, frame,
                                      n_blocks=8, block_samples=10, seed=2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        assert main(["fit", path]) == 0
        assert "odd ratio: none (the scene has no odd modulus)" in capsys.readouterr().out
        assert main(["fit", path, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["odd_ratio"] is None
