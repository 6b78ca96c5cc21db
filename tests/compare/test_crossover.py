"""The crossover fit of a running modulus over several runs (compare.fit.crossover):
exact recovery of the form's exponent, its error from the delete-one-run jackknife on
noisy synthetic runs, and the property it exists for: on a curve still in its
crossover, the window slope is not the asymptotic exponent, the crossover fit is. And
`oddmem fit --asymptotic` on synthetic run files of three box sizes whose running moduli
are pure power laws: eta and eta_u recovered, mixed sheets and stray options refused."""
import json

import numpy as np
import pytest
from scipy import stats

from compare import rg
from compare import synthetic as sy
from compare import theory as th
from compare.fit.crossover import SYSTEMATICS, crossover_log, fit_crossover, run_groups
from oddmem.cli import main

ETA, X_C, AMPLITUDE = 0.8, 0.3, 1.0
# 12 runs: 4 box sizes (x_min = l_th / L) x 3 seeds, bins 0.1 wide in ln x up to x = 0.5
BOXES = (0.055, 0.0275, 0.0138, 0.0069)
REL_ERROR = 0.03
# |estimate - truth| / jackknife error is Student t with 11 dof: two-sided 1e-4
T_BOUND = float(stats.t.isf(0.5e-4, 11))


def curve(x):
    return np.exp(crossover_log((np.log(AMPLITUDE), np.log(X_C), ETA), x))


def synthetic_runs(rng, rel_error=REL_ERROR, seeds=3):
    runs = []
    for x_min in BOXES:
        x = np.exp(np.arange(np.log(x_min), np.log(0.5), 0.1))
        for _ in range(seeds):
            noise = rng.standard_normal(x.size) * rel_error if rel_error else 0.0
            runs.append((x, curve(x) * np.exp(noise), np.full(x.size, max(rel_error, 1e-3))))
    return runs


def test_noise_free_runs_give_the_exponent_and_crossover_scale_exactly():
    fit = fit_crossover(synthetic_runs(np.random.default_rng(0), rel_error=0.0))
    assert fit.exponent == pytest.approx(ETA, abs=1e-6)
    assert fit.x_c == pytest.approx(X_C, rel=1e-5)
    assert fit.amplitude == pytest.approx(AMPLITUDE, rel=1e-5)
    assert fit.n_groups == 12 and fit.chi2_dof < 1e-8


def test_noisy_runs_recover_the_exponent_within_the_jackknife_error():
    """False alarm 1e-4 (tests/README.md): the jackknife z has 11 dof."""
    fit = fit_crossover(synthetic_runs(np.random.default_rng(20261225)))
    assert np.isfinite(fit.error) and fit.error > 0
    assert abs(fit.exponent - ETA) < T_BOUND * fit.error, (fit, T_BOUND)
    # the per-point errors are the true ones, so chi2/dof is 1 within its spread
    assert 0.6 < fit.chi2_dof < 1.6


def test_jackknife_error_matches_the_spread_of_independent_replicas():
    """100 replicas: the std of the estimates and the mean jackknife error agree within a
    factor 1.4. Measured on 200 other replicas: ratio 1.01, and the ratio of 100 has a
    relative spread of 7.6 % (7.1 % from the std, 2.6 % from the mean error), so the
    bound is 4.4 sigma (false alarm 1e-5, tests/README.md). Taking the spread of the
    leave-one-out estimates as the error, without the jackknife's n - 1 inflation, gives
    sqrt(n) / (n - 1) = 0.31 of it and fails."""
    fits = [fit_crossover(synthetic_runs(np.random.default_rng(s))) for s in range(100)]
    spread = np.std([f.exponent for f in fits], ddof=1)
    mean_jack = np.mean([f.error for f in fits])
    assert 1 / 1.4 < mean_jack / spread < 1.4, (mean_jack, spread)


def test_a_window_slope_in_the_crossover_is_not_the_asymptotic_exponent():
    """On the noise-free curve, the log-log slope over x = 0.055-0.3 (the spectral
    window of a 32^2 box at l_th = 1.76) is far below eta; the crossover fit of the same
    points gives eta."""
    x = np.exp(np.arange(np.log(0.055), np.log(0.3), 0.1))
    slope = -np.polyfit(np.log(x), np.log(curve(x)), 1)[0]
    assert slope < ETA - 0.1
    fit = fit_crossover([(x, curve(x), np.full(x.size, 1e-3))])
    assert fit.exponent == pytest.approx(ETA, abs=1e-5)
    assert np.isnan(fit.error)  # one run: no jackknife


def test_too_few_points_is_an_error():
    with pytest.raises(ValueError, match="at least 4 points"):
        fit_crossover([(np.array([0.1, 0.2, 0.3]), np.ones(3), np.full(3, 0.01))])


# --------------------------------------------------- `oddmem fit --asymptotic` on files --
# synthetic even-sheet runs (compare.synthetic) whose running moduli are pure power laws
# below q_th, the asymptotic regime the fit assumes: kappa^R = kappa (q_c / q)^0.8,
# mu^R = mu (q / q_u)^0.4 (q_c = q_u = q_th)
Q_TH = 2 * np.pi / th.thermal_length_classical(1.0, 1.0, 20.0, 20.0)
Q_C, Q_U, ETA_U = Q_TH, Q_TH, 0.4
# |fitted - true| / covariance error: the blocks are independent Gaussian-like samples,
# so the covariance error is the standard error (two exponents per run set: 7e-6 each)
Z_FILES = 4.5


def running_power(q):
    return {"kappa": (Q_C / q) ** ETA, "lam": 20.0 * np.ones_like(q),
            "mu": 20.0 * (q / Q_U) ** ETA_U, "K_odd": np.zeros_like(q),
            "A_odd": np.zeros_like(q)}


def crossover_file(path, n, seed, **scene):
    m = th.Moduli(20.0, 20.0, 1.0)
    ff, frame = sy.running_moduli_spectra(m, float(n * n), running_power)
    return sy.write_synthetic_run(path, sy.scene_text(n=n, **scene), ff, frame, n_blocks=32,
                                  block_samples=20, seed=seed)


@pytest.fixture(scope="module")
def crossover_files(tmp_path_factory):
    """Boxes 32, 64, 128 (x from 0.055, 0.028, 0.014: 3 q_min to 0.15 holds bins in each
    but the smallest), 2 seeds each."""
    d = tmp_path_factory.mktemp("crossover")
    return [str(crossover_file(d / f"n{n}_s{s}.h5", n, seed=100 * n + s))
            for n in (32, 64, 128) for s in (1, 2)]


def test_fit_asymptotic_recovers_eta_and_eta_u_of_runs_at_three_box_sizes(crossover_files,
                                                                          capsys):
    assert main(["fit", "--asymptotic", "--json", *crossover_files]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["method"] == "spectral" and len(res["runs"]) == 6
    for key, truth in (("eta", ETA), ("eta_u", ETA_U)):
        r = res[key]
        assert r["model"] == "power" and r["q_min_multiple"] == 3.0 and r["x_max"] == 0.15
        assert abs(r["exponent"] - truth) < Z_FILES * r["fit_error"], (key, r)
        assert r["error"] > 0
        assert set(r["systematics"]) == {name for name, *_ in SYSTEMATICS}
        # the RG of the scene fitted the same way is a number, and z is against it
        assert np.isfinite(r["predicted_window"])
        assert r["z"] == pytest.approx((r["exponent"] - r["predicted_window"]) / r["error"])
    assert res["predicted_asymptotic"]["eta"] == 0.8
    assert res["predicted_window"]["status"] == "fitted"
    assert main(["fit", "--asymptotic", *crossover_files]) == 0
    text = capsys.readouterr().out
    assert "6 spectral runs of one sheet" in text and "jackknife" in text


def test_fit_asymptotic_without_an_rg_flow_says_why_it_has_no_rg_window(crossover_files,
                                                                        monkeypatch, capsys):
    """Where a scene's RG flow cannot be integrated, the exponents are still fitted, with
    no predicted_window or z, and the report's predicted_window says why."""
    def failing_flow(*args):
        raise FloatingPointError("overflow in the flow")
    monkeypatch.setattr(rg, "scene_flow", failing_flow)
    assert main(["fit", "--asymptotic", "--json", *crossover_files]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["predicted_window"]["status"] == (
        "not computed: the RG flow failed (overflow in the flow)")
    for key in ("eta", "eta_u"):
        assert np.isfinite(res[key]["exponent"])
        assert "predicted_window" not in res[key] and "z" not in res[key]
    assert main(["fit", "--asymptotic", *crossover_files]) == 0
    assert "RG window: not computed: the RG flow failed" in capsys.readouterr().out


def test_fit_asymptotic_refuses_mixed_sheets_and_stray_options(crossover_files, tmp_path,
                                                               capsys):
    other = crossover_file(tmp_path / "soft.h5", 16, seed=9, kappa=2.0)
    cases = [(["fit", "--asymptotic", crossover_files[0], str(other)], "another sheet"),
             (["fit", *crossover_files[:2]], "2 files given"),
             (["fit", "--asymptotic", crossover_files[0]], "at least two runs"),
             (["fit", "--asymptotic", "--window", "0.1", "1", *crossover_files[:2]],
              "--window and --tension"),
             (["fit", "--asymptotic", "--x-max", "0", *crossover_files[:2]], "--x-max")]
    for argv, why in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert why in err and err.count("\n") == 1, err


def test_a_pure_power_law_pins_x_c_at_its_bound_and_says_so():
    x = np.geomspace(0.01, 0.5, 30)
    fit = fit_crossover([(x, x ** -0.8, np.full(x.size, 1e-3))])
    # at x_c = 100 the form keeps a constant (x / x_c)^0.8 <= 1.5 % of the power law:
    # a slope shift of a few 1e-3
    assert fit.x_c_at_bound and fit.exponent == pytest.approx(0.8, abs=0.01)
    assert not fit_crossover(synthetic_runs(np.random.default_rng(0), 0.0)).x_c_at_bound


def test_the_lowest_shells_of_each_box_are_left_out():
    """Bins below 3 q_min of each run (the box's discreteness) do not enter the fit: a
    30 % error put on them leaves the default fit exact and biases the fit from q_min."""
    runs = []
    for x, value, _ in synthetic_runs(np.random.default_rng(0), rel_error=0.0, seeds=1):
        value = np.where(x < 3 * x[0] * (1 - 1e-9), 1.3 * value, value)
        g = 1.0 / value  # kappa_scale / <q^4 C_ff> with kappa_scale = 1
        blocks = g[None, :] * (1 + 1e-3 * np.array([[1.0], [-1.0], [0.5], [-0.5]]))
        runs.append({"q": x.tolist(), "q_th": 1.0, "kappa_scale": 1.0, "q_lattice": None,
                     "q4_C_ff_blocks": blocks.tolist()})
    default = fit_crossover(run_groups(runs, "eta", x_max=0.5))
    assert default.exponent == pytest.approx(ETA, abs=1e-3)
    everything = fit_crossover(run_groups(runs, "eta", x_max=0.5, q_min_multiple=1.0))
    assert abs(everything.exponent - ETA) > 0.01


def test_the_power_model_fits_a_power_law_exactly_and_refuses_unknown_models():
    x = np.geomspace(0.01, 0.15, 20)
    fit = fit_crossover([(x, 3.0 * x ** -0.8, np.full(x.size, 1e-3))], model="power")
    assert fit.exponent == pytest.approx(0.8, abs=1e-9) and fit.model == "power"
    assert fit.amplitude == pytest.approx(3.0, rel=1e-9) and fit.x_c == np.inf
    with pytest.raises(ValueError, match="model must be one of"):
        fit_crossover([(x, x, x)], model="linear")
