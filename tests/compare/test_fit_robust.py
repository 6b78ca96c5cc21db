"""The robust exponent fits (compare.fit): the tension rule, the window rule,
the actual (barostat) box of mesh runs and the master-curve fit of a figure's data sets
(fit_master). Synthetic run files (compare.synthetic) carry the real runs' noise
(autocorrelated samples: few relaxation times of the slowest mode) and crossovers; each
statistical test is one family judged at the false-alarm rate tests/stat_family.ALPHA
(Bonferroni over its sub-tests)."""
import math
import warnings

import numpy as np
import pytest
from scipy import stats

from compare import fit, measure, synthetic as sy, theory as th
from compare.reports import fit_report
from compare.theory import thermal
from tests.stat_family import ALPHA, assert_family
from compare.lattice import LatticeSymbols
from compare.fit import lattice_window_end

TRUTH = {"eta": 0.7, "eta_u": 0.3, "u1u2": 2.2}   # not the fits' start (0.8, 0.4, 2.4)


def pull_p_values(result, truth, label):
    """Two-sided normal p-value of (fitted - truth) / error per exponent."""
    out = {}
    for key, true in truth.items():
        v = result[key]
        assert np.isfinite(v["error"]) and v["error"] > 0, (key, v)
        z = (v["value"] - true) / v["error"]
        out[f"{label} {key} {v['value']:.4f} +- {v['error']:.4f} (truth {true})"] = \
            2 * stats.norm.sf(abs(z))
    return out


@pytest.fixture(scope="module")
def master_runs(tmp_path_factory):
    """One figure's worth of data sets: A_odd = 2, kT in {0.5, 1, 2} (q_th from 2.5 to
    5), each with the sum crossover at its own q_th (so the master curve collapses) and
    samples correlated over 1/20 of the run (20 relaxation times of the slowest mode)."""
    d = tmp_path_factory.mktemp("master")
    paths = []
    for i, kT in enumerate((0.5, 1.0, 2.0)):
        m = th.Moduli(20.0, 20.0, 1.0, 0.0, 2.0, kT=kT)
        q_th = thermal(m)["q_th"]
        ff, frame = sy.crossover_spectra(m, 48.0 ** 2, q_th, TRUTH["eta"], TRUTH["eta_u"],
                                         TRUTH["u1u2"])
        path = d / f"kT{kT}.h5"
        sy.write_synthetic_run(path, sy.scene_text(A_odd=2.0, kT=kT, n=48), ff, frame,
                               n_blocks=32, block_samples=10, seed=20 + i, n_relax=20.0)
        paths.append(str(path))
    return paths


def test_fit_master_recovers_the_exponents_of_the_master_curve(master_runs):
    """Catches: a wrong non-dimensionalisation (the runs would not collapse: chi2/dof >>
    1 and biased exponents), a fit that does not move from its start (truth is 0.1-0.2
    away). (The blocks here are nearly independent: the errors' autocorrelation
    correction is tested by test_fit_errors_are_the_standard_error_of_correlated_blocks.)"""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        # sum-form data: the crossover model is exact there, over the whole x <= 1
        res = fit.fit_master(master_runs, seed=3, n_boot=100, model="crossover",
                             window_fraction=1.0)
    assert res["n_runs"] == 3 and res["error_method"] == "bootstrap over runs and blocks"
    assert res["n_points"] == sum(r["n_points"] for r in res["runs"]) > 30
    lo, hi = res["window"]
    assert 0 < lo < hi <= 1.0 + 1e-9
    for key in TRUTH:
        assert set(res[key]) >= {"value", "error", "at_bound"} and not res[key]["at_bound"]
        assert res[key]["error"] < {"eta": 0.05, "eta_u": 0.03, "u1u2": 0.5}[key]
        assert 0.5 < res["chi2_dof"][key] < 2.0, (key, res["chi2_dof"])
    assert_family(pull_p_values(res, TRUTH, "master"), ALPHA)


def test_fit_master_takes_run_objects_and_reports_the_tension_rule(master_runs):
    runs = [measure.load(p, box="actual") for p in master_runs[:2]]
    res = fit.fit_master(runs, n_boot=5, tension=0.0, window=(0.0, 0.4))
    assert res["n_runs"] == 2 and res["window"][1] <= 0.4
    assert [r["rule"] for r in res["tension"]["per_run"]] == ["fixed at 0 (given)"] * 2
    assert math.isfinite(res["eta"]["value"])


# seeds of the correlated-blocks check: the spread of the fitted eta over them is the
# true standard error (its relative error 1 / sqrt(2 (N - 1)) = 0.13)
CORRELATED_SEEDS = 30


def test_fit_errors_are_the_standard_error_of_correlated_blocks(tmp_path, monkeypatch):
    """Harmonic C_ff on 12 x 12 from AR(1) samples with a correlation time of 10 samples
    (300 blocks of 1 sample: tau_int = coth(0.1) = 10 blocks), fitted on 30 seeds by
    fit_master and by the single-run fit (fit_report). Each quoted eta error (rms over
    the seeds) must be the spread of the fitted eta over the seeds, within [0.5, 2]:
    measured 0.87 and 0.86 (the moving-block bootstrap's own downward bias at a block
    length 2 tau_int is about 0.9); with the bootstrap block length set to 1 (no
    autocorrelation correction) 0.35 and 0.36, about 1/sqrt(tau_int). False alarm: the
    seeds' variance is chi2_29 / 29 times the true one, so a ratio of 0.86 reads below
    0.5 with p = P(chi2_29 > 29 (0.86 / 0.5)^2) = 2e-7, above 2 with p = 4e-7."""
    monkeypatch.setattr(fit.single, "N_BOOT", 20)
    n, kT = 12, 16.0
    m = th.Moduli(5.0, 5.0, 1.0, kT=kT)
    area = float(n * n)
    ff = lambda q: kT / (area * q ** 4)
    frame = lambda q: th.inplane_frame_covariance(q, m.lam, m.mu, 0.0, 0.0, kT, m.D,
                                                  m.L, area)
    text = sy.scene_text(lam=5.0, mu=5.0, kT=kT, n=n)
    fits = {"master": [], "single": []}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for seed in range(CORRELATED_SEEDS):
            path = str(tmp_path / f"ar1-{seed}.h5")
            sy.write_synthetic_run(path, text, ff, frame, n_blocks=300, block_samples=1,
                                   seed=1000 + seed, tau_samples=10.0)
            fits["master"].append(fit.fit_master([path], n_boot=20, seed=seed,
                                                 tension=0.0)["eta"])
            fits["single"].append(fit_report(path, tension=0.0)[1]["eta"])
    for name, rows in fits.items():
        values = np.array([r["value"] for r in rows])
        quoted = math.sqrt(np.mean([r["error"] ** 2 for r in rows]))
        ratio = quoted / np.std(values, ddof=1)
        assert 0.5 < ratio < 2.0, (name, ratio, quoted)


# ----------------------------------------------------------------------- tension ---
def harmonic_file(path, text, m, area, box_scale=1.0, pressure=float("nan"), seed=0,
                  n_blocks=32):
    """A synthetic file of the harmonic spectra of m in a box of the given area."""
    ff = lambda q: m.kT / (area * m.kappa * q ** 4)
    frame = lambda q: th.inplane_frame_covariance(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT,
                                                  m.D, m.L, area)
    return sy.write_synthetic_run(path, text, ff, frame, n_blocks=n_blocks, block_samples=10,
                                  seed=seed, box_scale=box_scale, pressure=pressure)


@pytest.fixture(scope="module")
def tension_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("tension")
    m = th.Moduli(20.0, 20.0, 1.0, 0.0, 0.0, kT=0.05)
    # 6 blocks: least-squares errors (no bootstrap), which keeps these tests fast
    baro = harmonic_file(d / "baro.h5", sy.scene_text(kT=0.05, n=24, barostat=True), m,
                         24.0 ** 2, pressure=0.003, n_blocks=6)
    box = harmonic_file(d / "box.h5", sy.scene_text(kT=0.05, n=24), m, 24.0 ** 2,
                        pressure=0.02, n_blocks=6)
    return str(baro), str(box)


def test_tension_is_fixed_at_the_measured_value_under_a_barostat_and_free_otherwise(
        tension_files):
    """Catches: auto ignoring the barostat (a free tension), the wrong sign of -P, a fixed
    box's tension fixed (it must be fitted: DESIGN 3.5), --tension values ignored."""
    baro, box = tension_files
    res = fit_report(baro)[1]
    assert res["tension"]["fixed"] and res["tension"]["value"] == pytest.approx(-0.003)
    assert res["tension"]["error"] == 0.0 and "barostat" in res["tension_rule"]
    assert len(res["fits"]["ff"]["params"]) == 2          # log c, eta: no tension parameter
    res = fit_report(box)[1]
    assert not res["tension"]["fixed"] and res["tension_rule"].startswith("free")
    assert res["q_lattice"] == math.inf                   # spectral: no lattice end
    assert len(res["fits"]["ff"]["params"]) == 3 and res["tension"]["error"] > 0
    assert not fit_report(baro, tension="free")[1]["tension"]["fixed"]
    given = fit_report(box, tension=0.25)[1]
    assert given["tension"] == {"value": 0.25, "error": 0.0, "at_bound": False,
                                "fixed": True} and "given" in given["tension_rule"]


def test_tension_option_of_the_command_line(tension_files, capsys):
    from oddmem.cli import main
    baro, _ = tension_files
    assert main(["fit", baro, "--tension", "sometimes"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("oddmem: --tension: must be")
    assert main(["fit", baro, "--tension", "free"]) == 0
    assert "tension: free" in capsys.readouterr().out


# --------------------------------------------------------------- the actual box ---
BOX_SCALE = 0.934   # as in a measured mesh run: the barostat shrank the box to 0.934


@pytest.fixture(scope="module")
def shrunk_mesh_file(tmp_path_factory):
    """A mesh-like file (24 x 24 triangular reference lattice, barostat) whose harmonic
    spectra follow the box BOX_SCALE L_ref while the file stores the reference q and area
    and means/area_scale, as mesh runs write them."""
    n, kT = 24, 0.05
    m = th.Moduli(28.0, 20.0, 1.0, kT=kT)      # lam + 8 C2 = 20 + 8
    area = n * n * math.sqrt(3) / 2 * BOX_SCALE ** 2
    text = sy.scene_text(lam=20.0, mu=20.0, kT=kT, n=n, method="mesh", barostat=True,
                         C2=1.0)
    path = tmp_path_factory.mktemp("mesh") / "shrunk.h5"
    return str(harmonic_file(path, text, m, area, BOX_SCALE, pressure=0.0, seed=4))


def kappa_z(run, q_max=1.5):
    """z-scores of the effective kappa of the |q| shells against the bare kappa = 1."""
    sp = measure.radial_spectrum(run)
    keep = sp.q <= q_max
    kappa = measure.effective_kappa(sp.q[keep], sp.mean["ff"][keep], run.moduli, run.area)
    return (kappa - 1.0) / (kappa * sp.se["ff"][keep] / sp.mean["ff"][keep])


def test_mesh_fit_uses_the_actual_box(shrunk_mesh_file):
    """In the actual box the harmonic C_ff gives kappa^R = kappa (chi^2 family); in the
    reference box it would read kappa / s^2 = 1.146 (the check that the test can fail).
    fit_report reports the box and fits on its q."""
    from tests.stat_family import chi2_p_value
    actual = measure.load(shrunk_mesh_file, box="actual")
    assert actual.box_scale == pytest.approx(BOX_SCALE) and actual.box_source == \
        "mean over the samples"
    reference = measure.load(shrunk_mesh_file)
    assert actual.area == pytest.approx(reference.area * BOX_SCALE ** 2)
    assert_family(chi2_p_value(kappa_z(actual), "kappa^R actual box"), ALPHA)
    z_ref = kappa_z(reference)
    assert stats.chi2.sf(np.sum(z_ref ** 2), z_ref.size) < 1e-12
    res = fit_report(shrunk_mesh_file)[1]
    assert res["box"]["scale"] == pytest.approx(BOX_SCALE)
    assert res["box"]["area"] == pytest.approx(actual.area)
    assert res["window"][0] == pytest.approx(2 * math.pi / (24 * BOX_SCALE))


def test_fit_master_reads_mesh_paths_in_the_actual_box(shrunk_mesh_file):
    """fit_master on a file path: its points lie at the actual box's q = 2 pi k / (24 s),
    x = q / q_th with q_th = 2 pi / l_th, l_th = sqrt(16 pi^3 kappa^2 / (3 kT Y)) of the
    continuum moduli (lam + 8 C2 = 28, mu = 20, kT = 0.05). Catches a path read in the
    reference box (first x 0.319 instead of 0.341), which leaves the slopes unchanged."""
    Y = 4 * 20.0 * (28.0 + 20.0) / (28.0 + 2 * 20.0)
    q_th = 2 * math.pi / math.sqrt(16 * math.pi ** 3 / (3 * 0.05 * Y))
    window = (0.0, 1.5 / q_th)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = fit.fit_master([shrunk_mesh_file], n_boot=4, seed=0, model="power", window=window)
        objects = fit.fit_master([measure.load(shrunk_mesh_file, box="actual")], n_boot=4,
                                 seed=0, model="power", window=window)
    assert res["runs"][0]["q_th"] == pytest.approx(q_th, rel=1e-12)
    first_q = 2 * math.pi / (24 * BOX_SCALE)
    assert res["window"][0] == pytest.approx(first_q / q_th, rel=1e-12)
    assert res["runs"][0]["x_range"] == pytest.approx(objects["runs"][0]["x_range"], rel=1e-12)
    for key in ("eta", "eta_u"):
        assert res[key]["value"] == objects[key]["value"]


def test_mesh_window_stops_before_the_lattice_corrections(shrunk_mesh_file):
    """q_lattice: the last q along (q, 0) before a lattice correction exceeds
    LATTICE_TOL; the automatic window ends there. Catches a lattice end computed on the
    reference q (it would sit 1/0.934 too high) or ignored by the window."""
    run = measure.load(shrunk_mesh_file, box="actual")
    q_lat = lattice_window_end(run)
    symbols = LatticeSymbols(run.scene, run.moduli)
    worst = lambda q: np.max(np.abs(symbols.frame(q * BOX_SCALE, 0.0)))
    q_axis = np.sort(run.data.qx[run.data.qx > 0])
    inside = q_axis[q_axis <= q_lat * (1 + 1e-12)]
    first_out = q_axis[len(inside)]
    assert len(inside) >= 1 and inside[-1] == pytest.approx(q_lat)
    assert all(worst(q) <= fit.LATTICE_TOL for q in inside)
    assert worst(first_out) > fit.LATTICE_TOL
    res = fit_report(shrunk_mesh_file)[1]
    assert res["q_lattice"] == pytest.approx(q_lat)
    assert res["window_extended"] or res["window"][1] <= q_lat * (1 + 1e-12)


def test_mesh_accumulator_sums_the_area_scale():
    """The mesh accumulator's "area_scale" sums s^2 of the sampled boxes (the driver
    writes its mean to /means/area_scale)."""
    from oddmem.scene import parse_scene
    from mesh.solver import MeshSolver
    s = MeshSolver(parse_scene(sy.scene_text(n=8, method="mesh", barostat=True, C2=1.0)))
    acc = s.new_accumulator()
    for scale in (1.0, 0.95, 0.9):
        s.box_scale = scale
        s.accumulate(acc)
    assert acc["area_scale"][0] == pytest.approx(1.0 + 0.95 ** 2 + 0.9 ** 2)


# ------------------------------------------------------------ the RG crossover ---
@pytest.fixture(scope="module")
def rg_run(tmp_path_factory):
    """A 48^2 spectral run (docs/run-size.md) in synthetic form: lam = mu = 5, A_odd = 0.5,
    kT / kappa = 1, zero pressure ([barostat]), spectra of the one-loop RG's running
    moduli (compare.synthetic.rg_spectra: a crossover that spreads over the whole box)."""
    m = th.Moduli(5.0, 5.0, 1.0, 0.0, 0.5, kT=1.0)
    ff, frame, _ = sy.rg_spectra(m, 48.0 ** 2, math.pi, 48.0)
    path = tmp_path_factory.mktemp("rg") / "rg48.h5"
    sy.write_synthetic_run(path, sy.scene_text(lam=5.0, mu=5.0, A_odd=0.5, n=48,
                                               barostat=True), ff, frame, n_blocks=32,
                           block_samples=20, seed=8, pressure=0.0)
    return str(path), ff, frame


# the power law's own bias against the local slope at the window's centre (noise-free
# fits, docs/validation/fit.md: eta -0.012, eta_u -0.003); allowance twice that
RG_MODEL_BIAS = {"eta": 0.025, "eta_u": 0.01}


def test_default_fit_measures_the_local_exponents_of_an_rg_crossover(rg_run):
    """The diagnosis as a test: on RG-shaped data the crossover model pins eta at its
    bound (as the real 48^2 run did), the default fit (power law below 0.3 q_th, the
    barostat's tension fixed) lands on the local exponents within 3.5 errors + the
    model bias. Catches a default that returns to the crossover model (pinned) or a
    window that reaches into the crossover (0.5 q_th: eta 0.668 +- 0.005 against the
    local 0.725, 11 errors)."""
    path, ff, frame = rg_run
    res = fit_report(path)[1]
    assert res["model"] == "power" and res["tension"]["fixed"]
    lo, hi = res["window"]
    assert hi <= fit.WINDOW_FRACTION * res["q_th"] * (1 + 1e-9)
    local = sy.local_slopes(ff, frame, math.sqrt(lo * hi))
    for key in ("eta", "eta_u"):
        v = res[key]
        assert not v["at_bound"] and np.isfinite(v["error"]) and v["error"] > 0
        assert abs(v["value"] - local[key]) < 3.5 * v["error"] + RG_MODEL_BIAS[key], \
            (key, v, local[key])
    run = measure.load(path)
    sp = measure.radial_spectrum(run)
    old = fit.fit_exponents(sp, run.moduli, run.area, res["q_th"], q_iso=sp.q.max(),
                            tension="free", model="crossover", window_fraction=1.0)
    assert old["eta"]["at_bound"] and old["eta"]["value"] == pytest.approx(1.5)


def test_fit_master_on_rg_crossovers_recovers_the_local_exponents(tmp_path):
    """One figure's worth of RG-shaped data sets (the 48^2 run's moduli at kT = 1, 4, 16:
    q_th from 1.8 to 7; samples correlated over 1/20 of each run), fitted with the
    defaults. Truth: the range of the runs' local exponents at their windows' centres
    (the master curve does not collapse exactly: the RG's crossover is not a function of
    q / q_th alone); the fit must land within 3.5 errors of that range (family of three
    exponents at ALPHA by Bonferroni: 4.2 errors; 3.5 is stricter). Measured: eta
    0.783 +- 0.035 (local 0.753-0.806), eta_u 0.397 +- 0.014 (0.391-0.393), theta
    2.67 +- 0.52 (2.21-2.24). Catches the crossover model as the master default (eta
    1.15 +- 0.03, eta_u 0.77 +- 0.05) and master points outside x <= 0.3."""
    paths, local = [], []
    for i, kT in enumerate((1.0, 4.0, 16.0)):
        m = th.Moduli(5.0, 5.0, 1.0, 0.0, 0.5, kT=kT)
        ff, frame, _ = sy.rg_spectra(m, 48.0 ** 2, math.pi, 48.0)
        path = tmp_path / f"rg{kT}.h5"
        sy.write_synthetic_run(path, sy.scene_text(lam=5.0, mu=5.0, A_odd=0.5, kT=kT,
                                                   n=48, barostat=True), ff, frame,
                               n_blocks=32, block_samples=10, seed=40 + i,
                               n_relax=20.0, pressure=0.0)
        paths.append(str(path))
        local.append((ff, frame, thermal(m)["q_th"]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = fit.fit_master(paths, seed=2, n_boot=100)
    assert res["model"] == "power" and res["window"][1] <= fit.WINDOW_FRACTION + 1e-9
    assert all("barostat" in r["rule"] for r in res["tension"]["per_run"])
    for key in ("eta", "eta_u", "u1u2"):
        truths = [sy.local_slopes(ff, frame, math.sqrt(x[0] * x[1]) * q_th)[key]
                  for (ff, frame, q_th), x in zip(local, (r["x_range"] for r in res["runs"]))]
        v = res[key]
        # informative: C_u1u2 is small at A_odd / (lam + 2 mu) = 0.03, hence its error
        max_error = {"eta": 0.05, "eta_u": 0.03, "u1u2": 1.0}[key]
        assert not v["at_bound"] and 0 < v["error"] < max_error, (key, v)
        lo, hi = min(truths), max(truths)
        assert lo - 3.5 * v["error"] < v["value"] < hi + 3.5 * v["error"], (key, v, truths)


def small_mesh_barostat_scene():
    """An 8 x 8 mesh sheet under a zero-pressure barostat, 2000 steps (the box shrinks)."""
    from oddmem.scene import parse_scene
    return parse_scene(sy.scene_text(n=8, method="mesh", barostat=True, C2=1.0,
                                     kT=0.5)).replace(
        {"run.dt": 0.002, "run.steps": 2000, "run.sample_every": 10,
         "run.block_samples": 20, "barostat.tau": 1.0})


def test_a_mesh_run_file_records_the_mean_box_and_the_fit_uses_it(tmp_path):
    """End to end: `oddmem run` of a small barostat mesh scene writes means/area_scale
    (the checkpoint's sums over its samples / n_samples), and `fit` reports that box
    (measured: s = 0.97 after 2000 steps at kT = 0.5). Catches a driver that drops the
    mean, a mean polluted by the driver's compile warm-up sample (the first version: 201
    sums for 200 samples) or a fit that falls back to the reference box."""
    import h5py
    from oddmem.cli import main
    scene = small_mesh_barostat_scene()
    text, out = tmp_path / "s.toml", tmp_path / "s.h5"
    text.write_text(scene.to_toml())
    assert main(["run", str(text), "--out", str(out), "--quiet"]) == 0
    with h5py.File(out, "r") as f:
        mean = float(f["means/area_scale"][0])
        ck = f["checkpoint"]
        total = ck["acc_total_area_scale"][0] + ck["acc_block_area_scale"][0]
        assert mean == pytest.approx(total / f["spectra"].attrs["n_samples"])
        scales = f["checkpoint"].attrs["box_scale"]
    assert 0.9 ** 2 < mean < 1.0 and abs(mean - scales ** 2) < 0.05
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = fit_report(out)[1]
    assert res["box"]["source"] == "mean over the samples"
    assert res["box"]["scale"] == pytest.approx(math.sqrt(mean))


def test_resuming_a_checkpoint_from_before_the_mean_box_goes_on(tmp_path):
    """A run started by the previous version (its checkpoint has no area-scale sums, the
    file no means/) resumes: the mean is unknown (NaN) and the fit falls back to the last
    checkpoint's box. Catches a KeyError on resume, which would strand the production
    runs started before this change."""
    import h5py
    from oddmem.cli import main
    from oddmem.store import RunWriter, _attr, checkpoint_digest
    scene = small_mesh_barostat_scene()
    text, out = tmp_path / "s.toml", tmp_path / "s.h5"
    text.write_text(scene.to_toml())
    assert main(["run", str(text), "--out", str(out), "--quiet", "--steps", "1000"]) == 0
    with RunWriter(str(out))._commit() as f:    # make it a file of the previous version
        g = f["checkpoint"]
        for name in ("acc_total_area_scale", "acc_block_area_scale"):
            del g[name]
        del f["means"]
        g.attrs["sha256"] = checkpoint_digest({k: g[k][...] for k in g},
                                              {k: _attr(v) for k, v in g.attrs.items()})
    assert main(["run", str(text), "--out", str(out), "--quiet", "--resume"]) == 0
    with h5py.File(out, "r") as f:
        assert f.attrs["steps_done"] == 2000 and np.isnan(f["means/area_scale"][0])
    run = measure.load(out, box="actual")
    assert run.box_source == "last checkpoint" and run.box_scale < 1.0
