"""The in-plane exponent eta_u and the zero-tension check (compare.fit):
fit_master's C_u1u1 amplitude per run, and whether the pressure under a barostat is zero
within its error (block pressures, /spectra/blocks/pressure). Synthetic run files
(compare.synthetic) with the production runs' noise; each statistical test states its
false-alarm rate (tests/stat_family.ALPHA family-wise, Bonferroni)."""
import math
import warnings

import h5py
import numpy as np
import pytest
from scipy import stats

from compare import fit, measure, synthetic as sy, theory as th
from compare.fit import fit_inputs
from compare.reports import fit_report
from tests.stat_family import ALPHA

# the Fig. 3 data set's mesh (lam = mu = 20, C2 = 2.88: continuum lam + 8 C2 = 43.04,
# A_odd = 6) on the 36 x 36 lattice in a barostat box 0.95 of its reference
LAM, MU, C2, A_ODD, N, BOX = 20.0, 20.0, 2.88, 6.0, 36, 0.95
# Bonferroni: one fitted exponent against its truth, two-sided, at ALPHA
Z_ALPHA = 3.9


def _flat_step_runs(folder, levels, seed=70):
    """Mesh-like run files of the Fig. 3 data set at kappa/kT = 1 and 10 (RG-shaped C_ff;
    40 blocks of 10 samples, 30 relaxation times of the slowest flexural mode) whose
    in-plane spectra are `levels` times the harmonic ones: flat in each run (eta_u = 0
    inside it) with a step between the runs, as the production mesh runs of Fig. 3 have
    (C_u1u1 / H_u1u1 = 3.5 at kappa/kT = 1, 1.9 at 10: docs/validation/fit.md). The
    lattice end of the window keeps the two runs' x = q / q_th apart (0.05-0.1 and
    0.15-0.23), as it does for the real ones."""
    paths = []
    for i, (kT, level) in enumerate(zip((1.0, 0.1), levels)):
        m = th.Moduli(LAM + 8 * C2, MU, 1.0, 0.0, A_ODD, kT=kT)
        area = N * N * sy.ROW_HEIGHT * BOX ** 2
        ff, _, _ = sy.rg_spectra(m, area, math.pi, math.sqrt(area))

        def frame(q, level=level, m=m, area=area):
            return tuple(level * c for c in th.inplane_frame_covariance(
                q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, area))
        path = folder / f"run{i}.h5"
        sy.write_synthetic_run(path, sy.scene_text(lam=LAM, mu=MU, A_odd=A_ODD, kT=kT, n=N,
                                                   method="mesh", C2=C2, barostat=True),
                               ff, frame, n_blocks=40, block_samples=10, seed=seed + i,
                               n_relax=30.0, pressure=0.0, box_scale=BOX)
        paths.append(str(path))
    return paths


def test_eta_u_of_runs_that_do_not_collapse_comes_from_the_slopes_inside_them(tmp_path):
    """Catches the former master fit of C_u1u1 (one amplitude for all runs: the old
    default, and the bug behind chi2/dof 8.5-202 and Fig. 3 mesh's eta_u = 0.45 on the
    production runs): one amplitude reads the step between two flat runs as a slope.
    Measured (seeds 70, 80, 90): shared 0.54, 0.52, 0.42 +- 0.29 with chi2/dof 6-9
    (truth 0); per run -0.02 +- 0.09, -0.05 +- 0.15, -0.13 +- 0.13, chi2/dof 0.8-1.6.
    Against the former compare/fit.py (no per-run amplitude) the first assertion on the
    value fails. False alarm: ALPHA on the pull (Z_ALPHA); chi2/dof < 2.5 at 13 dof:
    0.2 %; the seed is fixed, so a pass is reproducible."""
    paths = _flat_step_runs(tmp_path, (3.5, 1.9))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = fit.fit_master(paths, seed=1, n_boot=30)
        shared = fit.fit_master(paths, seed=1, n_boot=2, amplitude="shared")
    assert res["amplitude"] == "per_run" == fit.DEFAULT_AMPLITUDE
    assert [r["x_range"][1] < 0.11 for r in res["runs"]] == [True, False]
    v = res["eta_u"]
    assert not v["at_bound"] and 0 < v["error"] < 0.25, v
    assert abs(v["value"]) < Z_ALPHA * v["error"] and abs(v["value"]) < 0.3, v
    assert v["chi2_dof"] < 2.5, v
    # every run's own points are described (the per-run chi^2 the result names)
    assert all(r["chi2_points"]["eta_u"] < 2.5 for r in res["runs"]), res["runs"]
    assert not any("eta_u fit" in w for w in res["warnings"]), res["warnings"]
    # the former fit on the same points: the step between the runs breaks it, and the
    # result names the runs it does not describe
    assert shared["eta_u"]["chi2_dof"] > 3.0 and shared["eta_u"]["value"] > 0.3, shared
    assert any("not described by the eta_u fit" in w for w in shared["warnings"])


def test_per_run_amplitudes_leave_the_exponent_of_collapsing_runs_unchanged(tmp_path):
    """On runs that do collapse (the same level in both) the per-run fit and the shared
    one both find the truth (0) and describe the points (catches a per-run model that
    mixes the runs' amplitudes up: eta_u would move or chi2 rise). False alarm: ALPHA
    per exponent (Z_ALPHA), chi2 bound 0.2 % each."""
    paths = _flat_step_runs(tmp_path, (1.9, 1.9))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        per_run = fit.fit_master(paths, seed=1, n_boot=10)["eta_u"]
        shared = fit.fit_master(paths, seed=1, n_boot=2, amplitude="shared")["eta_u"]
    assert per_run["chi2_dof"] < 2.5 and shared["chi2_dof"] < 2.5, (per_run, shared)
    for v in (per_run, shared):   # truth 0 (flat); measured -0.02 +- 0.06, 0.04 +- 0.10
        assert abs(v["value"]) < Z_ALPHA * v["error"] and v["error"] < 0.25, v


def test_fit_master_rejects_an_unknown_amplitude(tmp_path):
    with pytest.raises(ValueError, match="amplitude"):
        fit.fit_master([], amplitude="per_figure")


# --------------------------------------------------------------------- zero tension ---
def test_zero_tension_check_says_zero_not_zero_or_not_checked():
    """Catches a check that calls a pressure zero without its error (the former 'auto'
    rule fixed sigma = -P under any barostat), warns where the tension is free anyway,
    or claims a verdict for a file without block pressures."""
    ok = fit.zero_tension_check(0.0, 0.002, 0.001)
    assert ok["status"] == "zero within its error" and ok["warning"] is None
    bad = fit.zero_tension_check(0.0, 0.05, 0.001)
    assert bad["status"] == "not zero" and bad["z"] == pytest.approx(50.0)
    assert "--tension free" in bad["warning"] and "-P = -0.05" in bad["warning"]
    # a fixed box (no barostat): the tension is fitted freely, no warning, still "not zero"
    fixed = fit.zero_tension_check(None, -1.4, 0.01)
    assert fixed["status"] == "not zero" and fixed["warning"] is None
    assert fit.zero_tension_check(0.0, 0.05, 0.001, tension="free")["warning"] is None
    for p, se in ((0.01, float("nan")), (float("nan"), float("nan"))):
        assert fit.zero_tension_check(0.0, p, se)["status"] == "not checked"


def _barostat_file(path, block_pressures, pressure):
    """A small barostat file (16^2, 6 blocks: the fits' fast covariance errors) with the
    given block pressures."""
    m = th.Moduli(20.0, 20.0, 1.0, 0.0, 2.0)
    ff, frame = sy.crossover_spectra(m, 16.0 ** 2, 1.0, 0.8, 0.4, 2.4)
    return sy.write_synthetic_run(path, sy.scene_text(A_odd=2.0, n=16, barostat=True), ff,
                                  frame, n_blocks=6, block_samples=4, seed=5,
                                  pressure=pressure, block_pressures=block_pressures)


def test_oddmem_fit_warns_when_the_barostat_pressure_is_not_zero(tmp_path, capsys):
    """Catches `oddmem fit` fixing the tension at -P without saying that P is not zero
    (text and JSON), and a false warning where it is zero. Block pressures: 6 values
    0.05 +- 0.01 (z ~ 12) and 0 +- 0.01 drawn with a fixed seed."""
    from oddmem.cli import main
    rng = np.random.default_rng(1)
    noise = 0.01 * rng.standard_normal(6)
    hot = _barostat_file(tmp_path / "hot.h5", 0.05 + noise, float(np.mean(0.05 + noise)))
    cold = _barostat_file(tmp_path / "cold.h5", noise, float(np.mean(noise)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res_hot = fit_report(hot)[1]
        res_cold = fit_report(cold)[1]
        assert main(["fit", str(hot)]) == 0
    text = capsys.readouterr().out
    z = res_hot["zero_tension"]
    assert z["status"] == "not zero" and z["error"] == pytest.approx(0.01 / 6 ** 0.5, rel=0.5)
    assert any("not zero within its error" in w for w in res_hot["warnings"])
    assert "zero tension: not zero (P = 0.0" in text and "--tension free" in text
    assert res_hot["tension"]["fixed"] and res_hot["tension"]["value"] == pytest.approx(-z["pressure"])
    assert res_cold["zero_tension"]["status"] == "zero within its error"
    assert not any("zero within" in w for w in res_cold["warnings"])


def test_a_file_without_block_pressures_is_not_checked(tmp_path):
    """Old run files (no /spectra/blocks/pressure) and blocks of a resumed old run (NaN):
    the check says "not checked" instead of guessing (catches a KeyError on old files
    and a NaN error read as zero)."""
    from oddmem.store import RunWriter
    nan_rows = _barostat_file(tmp_path / "nan.h5", None, 0.0)
    old = _barostat_file(tmp_path / "old.h5", np.zeros(6), 0.0)
    with RunWriter(old)._commit() as f:   # as written before blocks had a pressure
        pressure = f["spectra/blocks/pressure"]
        pressure.dims[0].detach_scale(f["spectra/blocks/block"])  # HDF5 keeps a reference
        del f["spectra/blocks/pressure"]
    for path in (nan_rows, old):
        assert measure.pressure_stats(path)["n_blocks"] == 0
        assert math.isnan(measure.load(path).pressure_error)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            assert fit_report(path)[1]["zero_tension"]["status"] == "not checked"


def test_tiny_runs_a_fixed_box_is_not_zero_tension_a_barostat_at_zero_is(tmp_path):
    """End to end through the shared sampling path (oddmem.driver -> store): a seeded
    16^2 spectral sheet (kT = 0.5, 2000 steps, 40 blocks) in a fixed box holds a tension
    (measured P = -1.46 +- 0.01: 'not zero'), the same sheet under a zero-pressure
    barostat does not (-0.004 +- 0.009: 'zero within its error'). The block pressures
    average to the run's mean pressure. Catches a driver that drops the block pressure,
    a store that misaligns it with the blocks, and a check that calls every barostat
    run zero-tension. The barostat half is one statistical check at the suite's alpha
    (|P| below the two-sided normal quantile of alpha = 1e-4, 3.9 se); the verdict is
    then held to the check's own rule (|P| <= 3 se), written out, so a seed with
    3 < |z| < 3.9 passes with "not zero" (the 0.27 % of seeds for which z > 3 is the
    check's rate, not this test's)."""
    from oddmem.cli import main
    from tests.scenes import SHEET
    out = {}
    for baro in (False, True):
        changes = {"noise.kT": 0.5, "run.steps": 2000, "run.equilibrate": 500,
                   "run.sample_every": 5, "run.block_samples": 10, "run.seed": 3,
                   "run.initial": "harmonic"}
        if baro:
            changes["barostat"] = {"target": 0.0, "tau": 0.5}
        scene = tmp_path / f"b{baro}.toml"
        scene.write_text(SHEET.replace(changes).to_toml())
        path = tmp_path / f"b{baro}.h5"
        assert main(["run", str(scene), "--out", str(path), "--quiet"]) == 0
        with h5py.File(path, "r") as f:
            blocks = f["spectra/blocks/pressure"][...]
            assert blocks.shape == (f["spectra"].attrs["n_blocks"],) == (40,)
            assert np.mean(blocks) == pytest.approx(f["spectra"].attrs["pressure"], rel=1e-9)
        run = measure.load(path)    # what fit_report and fit_master read (fit_inputs)
        inputs = fit_inputs(run)
        out[baro] = fit.zero_tension_check(inputs["barostat_target"], inputs["pressure"],
                                           inputs["pressure_error"])
    assert out[False]["status"] == "not zero" and out[False]["pressure"] < 0
    held = out[True]
    assert abs(held["pressure"]) < stats.norm.isf(ALPHA / 2) * held["error"], held
    rule = "zero within its error" if abs(held["pressure"]) <= 3 * held["error"] else \
        "not zero"
    assert held["status"] == rule, held
