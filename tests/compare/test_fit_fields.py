"""What `oddmem fit` says it measured besides the exponents: the error's kind (errors
scaled by sqrt(chi2/dof) where the model misses the points), the RG curve of the same
scene fitted in the same window (`predicted_window`, the z-scores' reference), the run's
length in relaxation times of the window's slowest mode (a warning below 20) with its
half-to-half change, and how the tension rule and the window's end move eta
(`systematics`). Synthetic run files (compare.synthetic) with known spectra."""
import json
import math
import warnings

import numpy as np
import pytest
from scipy.optimize import curve_fit

from compare import fit, measure, rg, synthetic as sy, theory as th
from compare.fit import checks
from compare.reports import fit_report
from oddmem.cli import main
from oddmem.store import read_run

EVEN = th.Moduli(20.0, 20.0, 1.0)   # q_th = 3.57: the window x = q / q_th 0.05-0.3 at n = 32


def rg_run(path, n=32, n_blocks=32, block_samples=20, seed=0, barostat=False,
           pressure=float("nan"), n_relax=None):
    """A run file of the even sheet's one-loop RG spectra (the crossover of real runs)."""
    area = float(n * n)
    ff, frame, _ = sy.rg_spectra(EVEN, area, math.pi, n)
    return str(sy.write_synthetic_run(path, sy.scene_text(n=n, barostat=barostat), ff,
                                      frame, n_blocks=n_blocks, block_samples=block_samples,
                                      seed=seed, pressure=pressure, n_relax=n_relax))


def quiet_fit(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return fit_report(path, **kw)


# ------------------------------------------------------------- the error's kind --
def misfit_spectrum(seed=1):
    """C_ff of a power law q^-(4 - 0.8) over 12 q, 32 blocks of 10 % scatter, every block
    bent by +-8 % alternating in q: a mean the model cannot follow (chi2/dof >> 1)."""
    rng = np.random.default_rng(seed)
    q = 2 * np.pi / 64 * np.arange(1, 13)
    truth = 1.0 / (64.0 ** 2 * 3.0 * q ** 3.2)
    bend = 1 + 0.08 * (-1.0) ** np.arange(12)
    blocks = truth * bend * rng.gamma(100.0, 0.01, size=(32, 12))
    sp = measure.Spectrum("radial", q)
    sp.blocks["ff"] = blocks
    sp.mean["ff"], sp.se["ff"], _ = measure.mean_and_error(blocks)
    return sp


def fit_ff(sp):
    return fit.fit_exponents(sp, EVEN, 64.0 ** 2, 3.57, window=(sp.q[0], sp.q[-1]),
                             tension=0.0, model="power", observables=("ff",), seed=4)


def with_se_times(sp, factor):
    out = measure.Spectrum("radial", sp.q, mean=dict(sp.mean), blocks=dict(sp.blocks),
                           se={"ff": sp.se["ff"] * factor})
    return out


def test_an_error_of_a_fit_with_chi2_dof_4_is_scaled_by_2_and_says_so():
    """Weights scaled uniformly move neither the best fit nor the bootstrap replicates,
    only chi^2: the same points with chi2/dof = 4 and with chi2/dof = 0.64 (errors x 2.5)
    must have errors in the ratio 2 (sqrt(chi2/dof)), the first saying that it was
    scaled, the second not. Catches: errors left unscaled (ratio 1), scaled by chi2/dof
    instead of its root (ratio 4), or scaled below chi2/dof = 1."""
    sp = misfit_spectrum()
    first = fit_ff(sp)["fits"]["ff"]
    assert first["chi2_dof"] > 4
    sp4 = with_se_times(sp, math.sqrt(first["chi2_dof"] / 4.0))
    res4 = fit_ff(sp4)
    res_low = fit_ff(with_se_times(sp4, 2.5))
    assert res4["fits"]["ff"]["chi2_dof"] == pytest.approx(4.0, rel=1e-6)
    assert res_low["fits"]["ff"]["chi2_dof"] == pytest.approx(0.64, rel=1e-6)
    eta4, eta_low = res4["eta"], res_low["eta"]
    assert eta4["value"] == pytest.approx(eta_low["value"], abs=1e-8)
    assert eta4["error"] / eta_low["error"] == pytest.approx(2.0, rel=1e-4)
    assert eta4["error_kind"] == eta_low["error_kind"] == "bootstrap over blocks (per run)"
    assert eta4["scaled_by_chi2"] is True and eta4["chi2_scale"] == pytest.approx(2.0)
    assert eta_low["scaled_by_chi2"] is False and eta_low["chi2_scale"] == 1.0


# ------------------------------------------------------------ the RG in the window --
def rg_curves_at(q, path, sigma=None):
    """The one-loop RG spectra written out: C_ff = kT / (area (kappa^R q^4 + s q^2)), s
    the flow's sigma^R(q) or the fixed tension; C_u1u1 = S_LL with lam^R, mu^R."""
    run = measure.load(path, box="actual")
    flow = rg.scene_flow(EVEN, run.cutoff, run.box_length)
    r = flow.at(q)
    s = r["sigma"] if sigma is None else sigma
    ff = EVEN.kT / (run.area * (r["kappa"] * q ** 4 + s * q ** 2))
    ll = th.inplane_frame_covariance(q, r["lam"], r["mu"], 0.0, 0.0, EVEN.kT, EVEN.D,
                                     EVEN.L, run.area)[0]
    return ff, ll, run.area


def independent_power_fits(q, ff, ll, se_ff, se_ll, area, sigma=None):
    """eta and eta_u of the power-law models fitted by scipy's curve_fit (1/C_ff = area /
    kT (c q^(4 - eta) + s q^2), s fitted or fixed; C_u1u1 = a q^-(2 + eta_u))."""
    c0 = EVEN.kT / (area * ff[0] * q[0] ** 3.2)
    if sigma is None:
        model = lambda q, lc, eta, s: EVEN.kT / (area * (np.exp(lc) * q ** (4 - eta)
                                                         + s * q ** 2))
        p0 = [math.log(c0), 0.8, 0.0]
    else:
        model = lambda q, lc, eta: EVEN.kT / (area * (np.exp(lc) * q ** (4 - eta)
                                                      + sigma * q ** 2))
        p0 = [math.log(c0), 0.8]
    p_ff, _ = curve_fit(model, q, ff, p0=p0, sigma=se_ff, absolute_sigma=True,
                        maxfev=20000, xtol=1e-14, ftol=1e-14)
    p_ll, _ = curve_fit(lambda q, a, e: a * q ** -(2 + e), q, ll,
                        p0=[ll[0] * q[0] ** 2.4, 0.4], sigma=se_ll, absolute_sigma=True,
                        maxfev=20000, xtol=1e-14, ftol=1e-14)
    return p_ff[1], p_ll[1]


@pytest.mark.parametrize("barostat", [False, True], ids=["free tension", "fixed at -P"])
def test_predicted_window_is_an_independent_fit_of_the_rg_curve(tmp_path, barostat):
    """predicted_window = the RG curves at the window's q, weighted by the run's errors,
    fitted with the run's tension rule (fixed box: free; barostat: fixed at -P = 0.05
    in the RG curve and the fit). Catches: the asymptotic 0.8 / 0.4 reported instead,
    another window or weights, the RG's sigma^R used where the tension is fixed; z
    against anything but predicted_window."""
    path = rg_run(tmp_path / "rg.h5", barostat=barostat,
                  pressure=-0.05 if barostat else float("nan"))
    run, res = quiet_fit(path)
    sigma = 0.05 if barostat else None
    assert res["tension"]["fixed"] is barostat
    sp = measure.radial_spectrum(run)
    lo, hi = res["window"]
    keep = (sp.q >= lo * (1 - 1e-12)) & (sp.q <= hi * (1 + 1e-12))
    q = sp.q[keep]
    ff, ll, area = rg_curves_at(q, path, sigma)
    eta, eta_u = independent_power_fits(q, ff, ll, sp.se["ff"][keep], sp.se["u1u1"][keep],
                                        area, sigma)
    assert res["predicted_window"]["status"] == "fitted"
    assert res["eta"]["predicted_window"] == pytest.approx(eta, abs=1e-6)
    assert res["eta_u"]["predicted_window"] == pytest.approx(eta_u, abs=1e-6)
    # the crossover: the window's slope is not the asymptotic exponent
    assert abs(eta - 0.8) > 0.02 and res["eta"]["predicted_asymptotic"] == 0.8
    assert res["eta_u"]["predicted_asymptotic"] == 0.4
    for key in ("eta", "eta_u"):
        v = res[key]
        assert v["z"] == pytest.approx((v["value"] - v["predicted_window"]) / v["error"])


# ------------------------------------------------------------- relaxation times --
def model_relaxation_times(path):
    """T / tau_f written out from the file: T = n_samples x sample interval, tau_f =
    1 / (D_f kappa^R q_min^4) = area C_ff(q_min) / (kT L_f) with C_ff(q_min) the mean
    of the four modes (+-q_min, 0), (0, +-q_min) (no acceleration, D_f = L_f = 1)."""
    f = read_run(path)
    c = np.mean([f.spectra["ff"][0, 1], f.spectra["ff"][0, -1], f.spectra["ff"][1, 0],
                 f.spectra["ff"][-1, 0]])
    return f.n_samples * f.sample_interval_time / (f.area * c / EVEN.kT)


@pytest.mark.parametrize("n_relax", [5.0, 50.0])
def test_a_run_of_5_relaxation_times_warns_and_one_of_50_does_not(tmp_path, n_relax):
    """The synthetic run's slowest mode is correlated over 1 / n_relax of the run (its
    clock set so that tau_f = area C_ff / kT). The blocks do not resolve tau_int here
    (64 blocks of 20 samples), so T / tau_f comes from the model. Catches: no warning,
    a warning on a long run, another q than the window's smallest, T or tau_f wrong."""
    path = rg_run(tmp_path / "r.h5", n=16, n_blocks=64, block_samples=20, seed=3,
                  n_relax=n_relax)
    _, res = quiet_fit(path)
    relax = res["relaxation_times"]
    assert relax["tau_source"].startswith("model")
    assert relax["value"] == pytest.approx(model_relaxation_times(path), rel=1e-9)
    assert relax["q"] == pytest.approx(2 * math.pi / 16) == pytest.approx(res["window"][0])
    # T / tau_f = n_relax C_ff / C_ff(q_min) measured: the mean of 4 modes over n_relax
    # relaxation times, about Gamma(4 n_relax) / (4 n_relax); below 1/3 with p = 2e-5 at
    # n_relax = 5 (tests/README.md)
    assert n_relax / 3 < relax["value"] < 3 * n_relax
    slow = [w for w in res["warnings"] if "relaxation times of its slowest mode" in w]
    if n_relax < checks.MIN_RELAXATION_TIMES:
        assert relax["warning"] and slow == [relax["warning"]]
    else:
        assert relax["warning"] is None and slow == []
    half = relax["half_to_half"]
    assert half["difference"] == pytest.approx(half["second"]["value"] - half["first"]["value"])
    assert half["error"] == pytest.approx(math.hypot(half["first"]["error"],
                                                     half["second"]["error"]))


def test_resolved_blocks_give_the_measured_relaxation_time(tmp_path):
    """6000 one-sample blocks over 1000 relaxation times: tau_int = 6 blocks (its
    estimate about 14 % precise), resolved (>= 2 blocks, >= 20 tau_int of blocks): tau_f
    is the blocks' tau_int x block time, not the model."""
    path = rg_run(tmp_path / "m.h5", n=16, n_blocks=6000, block_samples=1, seed=5,
                  n_relax=1000.0)
    run, res = quiet_fit(path)
    relax = res["relaxation_times"]
    sp = measure.radial_spectrum(run)
    tau = float(measure.integrated_time(sp.blocks["ff"][:, :1])[0])
    assert relax["tau_source"].startswith("measured")
    assert relax["tau_f"] == pytest.approx(tau * run.data.sample_interval_time)
    assert relax["value"] == pytest.approx(6000 * run.data.sample_interval_time
                                           / relax["tau_f"])
    assert relax["warning"] is None


# ------------------------------------------------------------------ systematics --
def test_systematics_refit_eta_and_the_window_end_moves_it_down_the_crossover(tmp_path):
    """On the RG crossover the local slope falls with q (0.8 -> 0.7 across the window), so
    the window ending at 0.4 q_th gives a smaller eta than the one ending at 0.2 q_th,
    as the noise-free RG curve fitted in the same windows does. tension_free and
    tension_fixed (-P of the fixed box's measured pressure) are the run's fit with that
    tension rule. Catches: a variant that is not refitted (shift 0), the windows swapped,
    a tension variant that ignores its rule."""
    path = rg_run(tmp_path / "s.h5", n_blocks=64, block_samples=200, seed=7, pressure=-0.03)
    run, res = quiet_fit(path)
    syst = res["systematics"]
    assert set(syst) == {"tension_free", "tension_fixed", "window_0.2", "window_0.4"}
    sp = measure.radial_spectrum(run)
    inputs = {**fit.fit_inputs(run), "q_iso": sp.q.max(), "rg_cutoff": None,
              "observables": ("ff",), "n_boot": checks.N_BOOT_CHECKS}
    q_th = res["q_th"]
    for key, change in (("tension_free", {"tension": "free"}),
                        ("tension_fixed", {"tension": 0.03})):
        direct = fit.fit_exponents(sp, run.moduli, run.area, q_th,
                                   **{**inputs, "window": res["window"], **change})
        assert syst[key]["value"] == direct["eta"]["value"], key
        assert syst[key]["shift"] == pytest.approx(direct["eta"]["value"]
                                                   - res["eta"]["value"])
    assert syst["tension_fixed"]["rule"] == "fixed at 0.03 (given)"
    exact = {}
    for key in ("window_0.2", "window_0.4"):
        hi = float(syst[key]["rule"].split()[2])
        keep = sp.q <= hi * (1 + 1e-12)
        ff, ll, area = rg_curves_at(sp.q[keep], path)
        exact[key] = independent_power_fits(sp.q[keep], ff, ll, sp.se["ff"][keep],
                                            sp.se["u1u1"][keep], area)[0]
    assert hi / q_th == pytest.approx(0.4, rel=0.1)
    assert exact["window_0.4"] < exact["window_0.2"] - 0.02
    low, high = syst["window_0.2"], syst["window_0.4"]
    drop = high["value"] - low["value"]
    assert drop < 0, (low, high)
    # the measured drop agrees with the exact one (errors in quadrature: conservative,
    # the two fits share their points)
    assert abs(drop - (exact["window_0.4"] - exact["window_0.2"])) < 4 * math.hypot(
        low["error"], high["error"])


# ------------------------------------------------------------------- the output --
def test_fit_text_and_json_say_what_the_fit_measured(tmp_path, capsys):
    path = rg_run(tmp_path / "t.h5", n=16, n_blocks=64, block_samples=20, seed=3,
                  n_relax=5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        assert main(["fit", path]) == 0
        text = capsys.readouterr().out
        assert main(["fit", path, "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert "** warning: the run sampled T / tau_f = " in text
    for part in ("RG window", "asymptotic", "errors: bootstrap over blocks (per run)",
                 "relaxation times: T / tau_f = ", "half to half: eta ",
                 "systematics (eta refitted):", "tension_free:", "window_0.2:",
                 "window_0.4:"):
        assert part in text, part
    assert f"{res['eta']['predicted_window']:10.4g}" in text
    assert {"error_kind", "scaled_by_chi2", "chi2_scale", "predicted_window",
            "predicted_asymptotic", "z"} <= set(res["eta"])
    assert {"relaxation_times", "systematics", "warnings"} <= set(res)


# ------------------------------------------------------------ pooled error kinds --
def test_master_fit_says_seed_to_seed_only_for_seeds_of_one_scene(tmp_path):
    paths = [rg_run(tmp_path / f"a{i}.h5", n=16, n_blocks=16, seed=10 + i) for i in range(2)]
    other = tmp_path / "kT.h5"
    m = EVEN.replace(kT=0.5)
    ff, frame, _ = sy.rg_spectra(m, 256.0, math.pi, 16)
    sy.write_synthetic_run(other, sy.scene_text(n=16, kT=0.5), ff, frame, n_blocks=16,
                           seed=12)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        seeds = fit.fit_master(paths, n_boot=5)
        mixed = fit.fit_master([paths[0], str(other)], n_boot=5)
        one = fit.fit_master(paths[:1], n_boot=5)
    assert seeds["error_kind"].startswith("seed-to-seed")
    assert seeds["eta"]["error_kind"] == seeds["error_kind"]
    assert mixed["error_kind"].startswith("between-run spread")
    assert one["error_kind"] == "bootstrap over blocks (one run)"
