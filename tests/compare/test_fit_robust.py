"""Issue 15: the robust exponent fits (compare.fit): the tension rule, the window rule,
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
from compare.reports import fit_report, thermal
from tests.stat_family import ALPHA, assert_family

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
    1 and biased exponents), errors that ignore the block correlations (pulls too large),
    a fit that does not move from its start (truth is 0.1-0.2 away)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = fit.fit_master(master_runs, seed=3, n_boot=100, model="crossover")
    assert res["n_runs"] == 3 and res["error_method"] == "bootstrap over runs and blocks"
    assert res["n_points"] == sum(r["n_points"] for r in res["runs"]) > 30
    lo, hi = res["window"]
    assert 0 < lo < hi <= fit.WINDOW_FRACTION + 1e-9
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
