"""Cross-method agreement: spectral vs mesh runs of the same physics.

Harmonic regime: kappa/kT = 1000 (l_th ~ 170 >> box 16), lam = mu = 2, zero pressure.
(At kT = 0.01 the mesh's C_u1u1(q = 0.79) is +1.0 +- 1.3 % (one 4000-unit run) to
+3.8 +- 1.6 % (four 2000-unit seeds) above its harmonic lattice value; at kT = 0.001 it
agrees; docs/validation/tradeoff.md.)
The verdict rule is compare/agreement.py's: Sidak max-|z| over the points that the
lattice rule keeps, here at confidence 1 - 1e-4 (the suite's per-test false-alarm budget,
tests/README.md) rather than `compare`'s default 99 %. The slow test (pytest -m slow) compares kappa^R(q)
in the anharmonic regime at g = kT Y / kappa^2 = 5.3, where the methods agree, and pins the
gap at the paper's kappa/kT = 1 set, where they do not (docs/validation/cross_method.md).
"""
import json
from pathlib import Path

import numpy as np
import pytest

from compare import agreement as ag
from compare.kappa_shells import kappa_ratio, kappa_shells, pooled
from oddmem.cli import main
from oddmem.solvers import build as make_solver
from oddmem.driver import run
from mesh.lattice import ROW_HEIGHT as MESH_ROW_HEIGHT
from oddmem.scene import Scene

CONFIDENCE = 1 - 1e-4  # the suite's false-alarm budget per verdict

SCENE = Scene.from_toml("""
[model]
lam = 2.0
mu = 2.0
kappa = 1.0
[noise]
kT = 1e-3
[domain]
n = [16, 16]
[run]
method = "mesh"
dt = 0.02
steps = 1
seed = 3
[barostat]
tau = 10.0
""")
# the spectral run's box and initial state: the mesh's box, harmonic start
SPECTRAL_ONLY = {"domain.length": [16.0, 16 * MESH_ROW_HEIGHT], "run.initial": "harmonic"}


def run_pair(tmp, name, time, equil, K=0.0, A=0.0, kT=1e-3, lam=2.0, mu=2.0,
             dt_mesh=0.02, dt_spec=0.2, seed=3, n_blocks=40):
    """Mesh and spectral runs of one scene over `time` time units; the two paths. The
    spectral box is the mesh's, 16 x 8 sqrt(3) (anharmonic spectra depend on the box)."""
    paths = []
    for method, dt in (("mesh", dt_mesh), ("spectral", dt_spec)):
        every = max(1, int(round(1.0 / dt)))
        samples = int(time / (every * dt))
        block = max(1, samples // n_blocks)
        scene = SCENE.replace({
            "model.lam": lam, "model.mu": mu, "model.K_odd": K, "model.A_odd": A,
            "noise.kT": kT, "run.method": method, "run.dt": dt,
            "run.steps": block * n_blocks * every, "run.equilibrate": int(equil / dt),
            "run.sample_every": every, "run.block_samples": block, "run.seed": seed,
            **(SPECTRAL_ONLY if method == "spectral" else {})})
        path = tmp / f"{name}_{method}.h5"
        run(make_solver(scene), scene, str(path), progress=False)
        paths.append(str(path))
    return paths


@pytest.fixture(scope="module")
def even_pair(tmp_path_factory):
    return run_pair(tmp_path_factory.mktemp("agree"), "even", time=2000.0, equil=200.0)


@pytest.fixture(scope="module")
def odd_pairs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("agree_odd")
    return {"K_odd": run_pair(tmp, "K", time=1200.0, equil=40.0, K=1.0),
            "A_odd": run_pair(tmp, "A", time=1200.0, equil=40.0, A=1.0)}


def test_harmonic_runs_agree_at_small_q(even_pair):
    assert ag.agreement(*even_pair)["confidence"] == 0.99   # compare's documented default
    rep = ag.agreement(*even_pair, confidence=CONFIDENCE)
    assert rep["moduli_match"]
    assert rep["observables"]["ff"]["n"] >= 2          # the smallest q survive the rule
    assert rep["n_tests"] >= 8
    assert rep["agree"], ag.report_lines(rep)


def test_lattice_corrections_are_measured_and_excluded(even_pair):
    """Along (q, 0) the mesh's C_ff / spectral C_ff is its exact lattice symbol ratio
    1 + delta(q) (within 4 sigma), delta reaching > 100 % at the zone edge; the points
    whose predicted shift exceeds half an error bar are the ones that are excluded, and
    they disagree by far more than the threshold (so the rule is needed)."""
    rep = ag.agreement(*even_pair)
    ax = rep["cuts"]["axis"]["ff"]
    ratio = ax["a"] / ax["b"]
    err = ratio * np.hypot(ax["se_a"] / ax["a"], ax["se_b"] / ax["b"])
    big = ax["delta_a"] > 0.1
    assert ax["delta_a"].max() > 1.0
    assert np.all(np.abs(ratio[big] - (1 + ax["delta_a"][big])) < 4 * err[big])
    assert np.all(ax["excluded"][big])
    assert np.abs(ax["z"][big]).max() > 3 * rep["z_threshold"]


@pytest.mark.parametrize("odd", ["K_odd", "A_odd"])
def test_odd_cross_correlation_sign_and_size_agree(odd_pairs, odd):
    """C_u1u2(q, 0): same sign in both methods (negative for K_odd > 0, positive for
    A_odd > 0: S_LT = kT [A mu - K (lam + mu)] / (...)), same size within errors."""
    rep = ag.agreement(*odd_pairs[odd], confidence=CONFIDENCE)
    c = rep["cuts"]["axis"]["u1u2"]
    keep = ~c["excluded"]
    assert keep.sum() >= 3
    sign = -1.0 if odd == "K_odd" else 1.0
    for side in ("a", "b"):   # inverse-variance mean over the kept points: > 5 sigma
        w = 1.0 / c["se_" + side][keep] ** 2
        mean = np.sum(w * c[side][keep]) / w.sum()
        assert sign * mean > 5.0 / np.sqrt(w.sum())
        assert np.sum(np.sign(c[side][keep]) == sign) >= keep.sum() - 1
    assert np.all(np.abs(c["z"][keep]) <= rep["z_threshold"])
    assert rep["agree"], ag.report_lines(rep)


def test_cli_json_plot_and_exit_codes(even_pair, odd_pairs, tmp_path, capsys):
    png = tmp_path / "cmp.png"
    rc = main(["compare", *even_pair, "--json", "--plot", str(png),
               "--confidence", str(CONFIDENCE)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["agree"] is True and png.stat().st_size > 10000
    assert out["confidence"] == CONFIDENCE
    assert set(out["observables"]) == {"ff", "u1u1", "u1u2", "u2u2"}
    # even vs K_odd runs: different physics is unusable input (exit 2), not a
    # disagreement of the methods
    rc = main(["compare", even_pair[1], odd_pairs["K_odd"][1]])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and len(err.splitlines()) == 1
    assert "different moduli or noise (K_odd=0 vs K_odd=1)" in err


def test_unusable_file_exits_2(tmp_path, capsys):
    assert main(["compare", str(tmp_path / "missing.h5"), str(tmp_path / "x.h5")]) == 2


def test_sidak_threshold():
    assert ag.sidak_threshold(1, 0.95) == pytest.approx(1.959964, rel=1e-6)
    # m independent N(0,1): P(max |z| <= z*) = confidence
    z = ag.sidak_threshold(20, 0.99)
    from scipy.stats import norm
    assert (1 - 2 * norm.sf(z)) ** 20 == pytest.approx(0.99, rel=1e-12)


@pytest.mark.slow
@pytest.mark.timeout(7200)  # about 32 min on one core (docstring)
def test_anharmonic_kappa_R_agrees(tmp_path):
    """kappa/kT = 10, lam = mu = 20 (l_th ~ 5.6 < box 16; the same kT Y / kappa^2 as
    kappa/kT = 5, lam = mu = 10, but half the mesh's beyond-FvK corrections, which scale
    with kT/kappa at fixed kT Y / kappa^2; docs/validation/tradeoff.md), zero pressure, the mesh's
    box for both: the same kappa^R(q) within errors over the common window. Spectral
    dt = 0.0025 (docs/validation/spectral.md: larger dt biases the anharmonic C_ff low; dt = 0.02
    failed this test with max |z| = 9.7) and its out-of-band phonons slaved (the default;
    without them kappa^R max |z| = 3.27, docs/validation/tradeoff.md 1.2; with them 1.38). About
    32 min on one core."""
    a, b = run_pair(tmp_path, "anh", time=20000.0, equil=500.0, kT=0.1, lam=20.0,
                    mu=20.0, dt_mesh=0.005, dt_spec=0.0025, n_blocks=50)
    rep = ag.agreement(a, b)
    assert rep["box_match"]
    kap = rep["moduli"]["summary"]["kappa"]
    assert kap["n"] >= 2
    assert kap["max_abs_z"] <= rep["moduli"]["z_threshold"], ag.report_lines(rep)
    # anharmonic: kappa^R at the smallest q above the bare kappa = 1 in both runs
    k = rep["moduli"]["cuts"]["axis"]["kappa"]
    assert k["a"][0] > 1 + 3 * k["se_a"][0] and k["b"][0] > 1 + 3 * k["se_b"][0]


CROSS_METHOD = Path(__file__).resolve().parents[2] / "docs" / "validation" / "cross_method"
# spectral / mesh kappa^R pooled over the ten lowest |q| shells (x = 0.05-0.14) at the
# paper's kappa/kT = 1 set, odd sheet, zero pressure (docs/validation/cross_method.md 2)
PAPER_SET_GAP, PAPER_SET_GAP_ERROR, GAP_SHELLS = 1.35, 0.04, 10


def paper_set_pair(tmp, fraction=1.0, seeds=(2461, 2462)):
    """The mesh and spectral runs of the paper's kappa/kT = 1 point (the scenes
    mesh_k1.toml, spec_k1_P0.toml of docs/validation/cross_method/scenes, without
    snapshots, with other seeds), sampled over `fraction` of their length (whole blocks);
    the paths."""
    paths = []
    for name, seed in zip(("mesh_k1", "spec_k1_P0"), seeds):
        scene = Scene.from_toml((CROSS_METHOD / "scenes" / f"{name}.toml").read_text())
        block = scene.run.sample_every * scene.run.block_samples
        blocks = max(1, round(fraction * (scene.run.steps - scene.run.equilibrate) / block))
        steps = scene.run.equilibrate + blocks * block
        scene = scene.replace({"run.seed": seed, "run.snapshot_every": 0,
                               "run.steps": steps})
        path = tmp / f"{name}.h5"
        run(make_solver(scene), scene, str(path), progress=False)
        paths.append(str(path))
    return paths


def assert_paper_set_gap(spectral_shells, mesh_shells):
    """The spectral / mesh kappa^R ratio pooled over the lowest GAP_SHELLS shells is above
    1 by more than 3 of its errors and within the documented 1.35 +- 0.04 at 4 sigma
    (both errors in quadrature); returns the pooled ratio."""
    p = pooled(kappa_ratio(spectral_shells, mesh_shells), "ratio")
    assert p["n"] >= GAP_SHELLS - 1, p
    assert p["mean"] - 1 > 3 * p["error"], p
    assert abs(p["mean"] - PAPER_SET_GAP) < 4 * np.hypot(p["error"], PAPER_SET_GAP_ERROR), p
    return p


def test_documented_gap_passes_the_paper_set_check():
    """The assertion of the slow test holds on the documented runs' shells (the reduced
    data of docs/validation/cross_method/) and fails on equal spectra."""
    runs = json.loads((CROSS_METHOD / "ratio_spec_k1_P0__mesh_k1.json").read_text())["runs"]
    assert_paper_set_gap(*runs)
    with pytest.raises(AssertionError):
        assert_paper_set_gap(runs[1], runs[1])


@pytest.mark.slow
@pytest.mark.timeout(2400)  # 7.3 min measured on the loaded 2-core machine (with compilation)
def test_paper_kappa_kT_1_set_keeps_its_documented_gap(tmp_path):
    """Pins the non-universal lattice-scale gap documented in
    docs/validation/cross_method.md, so that a change of either method that moves it is
    noticed: at the paper's kappa/kT = 1 set (mesh lam = mu = 20, C2 = 2.88; continuum
    lam = 43.04, mu = 20; A_odd = 6, zero pressure; l_th = 1.65 lattice spacings,
    g = kT Y / kappa^2 = 61) the spectral sheet (continuum FvK, converged in its cut-off)
    is stiffer than the mesh at x = q / q_th = 0.05-0.14: kappa^R spectral / mesh =
    1.35 +- 0.04 over the ten lowest shells. Not a defect of either method: agreement to
    about 10 % needs l_th >~ 5 a and kT / kappa <~ 1/4 (docs/choosing.md)."""
    mesh, spectral = paper_set_pair(tmp_path)
    assert_paper_set_gap(kappa_shells(spectral, GAP_SHELLS), kappa_shells(mesh, GAP_SHELLS))
