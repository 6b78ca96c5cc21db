"""The analysis commands: theory/fit/plot JSON contracts (DESIGN 4.3)."""
import json
import math

import h5py
import numpy as np
import pytest
from scipy import linalg

from oddmem.cli import main

from ..reference import written_out_elastic_tensor
from ..scenes import ONE_STEP, SHEET

SOLVER_SCENE = SHEET.replace({
    "model.A_odd": 1.0, "run.dt": 0.01, "run.steps": 400, "run.equilibrate": 100,
    "run.sample_every": 5, "run.block_samples": 4, "run.seed": 3,
    "barostat": {"target": 0.0, "tau": 10.0}})


def _json(capsys, argv):
    assert main(argv) == 0
    out = capsys.readouterr().out
    return json.loads(out)


THEORY_SCENE = ONE_STEP.replace({"run.dt": 0.01, "run.steps": 100})
THEORY_KEYS = dict(lam="model.lam", mu="model.mu", kappa="model.kappa", K="model.K_odd",
                   A="model.A_odd", kT="noise.kT", D="noise.D", D_f="noise.D_f")


def theory_scene_text(p):
    """THEORY_SCENE with the moduli, kT and mobilities of `p` (short names), as TOML."""
    return THEORY_SCENE.replace({THEORY_KEYS[k]: v for k, v in p.items()}).to_toml()


def s105_as_printed(kappa, kT, lam, mu, K, A, D, D_f):
    """Paper Eq. S105 transcribed term by term from the supplement's LaTeX, with its
    mu_odd^o read as mu^o (DESIGN 3.2)."""
    pi = math.pi
    bracket = (6 * kT * D_f * K ** 2 * (lam + mu) ** 2
               + 4 * pi * kappa * D * (K ** 2 + mu * (lam + 2 * mu)) ** 2
               + A ** 2 * (K ** 2 * (kT * D_f + 4 * pi * D * kappa) + kT * D_f * mu ** 2)
               + 8 * pi * D * kappa * A * (K ** 2 + mu * (lam + 2 * mu))
               - 6 * kT * D_f * A * K)
    denominator = (3 * kT * D * (K ** 2 + mu ** 2) * (A * K + K ** 2 + mu * (lam + 2 * mu))
                   * (lam + mu))
    return math.sqrt(pi ** 2 * kappa * bracket / denominator)


def test_theory_json(tmp_path, capsys):
    """l_th is Eq. S105 with odd moduli and D_f != D (not the classical or adiabatic
    form), q_th = 2 pi / l_th, and the harmonic curves equal an independent reference:
    kT L_f / (area D_f kappa q^4) and scipy's Lyapunov solution with a written-out C."""
    p = dict(lam=2.0, mu=1.0, kappa=0.5, K=1.5, A=0.8, kT=2.0, D=0.7, D_f=3.0)
    path = tmp_path / "s.toml"
    path.write_text(theory_scene_text(p))
    d = _json(capsys, ["theory", str(path), "--json"])
    assert set(d["exponents"]) >= {"eta", "eta_u", "u1u2"}
    assert set(d["harmonic"]) >= {"q", "ff", "u1u1", "u1u2", "u2u2"}
    order = ("kappa", "kT", "lam", "mu", "K", "A", "D", "D_f")
    l_th = s105_as_printed(*(p[k] for k in order))
    assert d["l_th"] == pytest.approx(l_th, rel=1e-12)
    # D_f and the odd moduli matter here: D_f = D, or no odd moduli, change l_th by > 10 %
    for other in (dict(p, D_f=p["D"]), dict(p, K=0.0, A=0.0)):
        assert abs(s105_as_printed(*(other[k] for k in order)) / l_th - 1) > 0.1
    assert d["q_th"] == pytest.approx(2 * np.pi / l_th, rel=1e-12)
    q = np.array(d["harmonic"]["q"])
    assert np.allclose(q, 2 * np.pi * np.arange(1, 8) / 16)
    area = 256.0
    # FD (L = D, L_f = D_f): kT / (area kappa q^4); S solves D M S + S M^T D = 2 D kT / A
    assert np.allclose(d["harmonic"]["ff"], 2.0 / (area * 0.5 * q ** 4), rtol=1e-12)
    C = written_out_elastic_tensor(2.0, 1.0, 1.5, 0.8)
    for i, qi in enumerate(q):
        M = qi * qi * C[0, :, 0, :]          # M_jl = q_i C_ijkl q_k along (q, 0)
        S = linalg.solve_continuous_lyapunov(0.7 * M, 2 * 0.7 * 2.0 / area * np.eye(2))
        for key, (a, b) in (("u1u1", (0, 0)), ("u1u2", (0, 1)), ("u2u2", (1, 1))):
            assert d["harmonic"][key][i] == pytest.approx(S[a, b], rel=1e-10), (key, qi)
    assert d["exponents"]["u1u2"] == pytest.approx(2.4)


def test_theory_rg_curves_and_scene_scale_stress(tmp_path, capsys):
    """The RG output of `theory`: (1) even moduli, kT small: kappa^R(q) follows the first
    order of d kappa/ds = 3 kT Y / (16 pi kappa Lambda^2) integrated by hand from the
    cutoff pi to q, kappa^R = kappa + 3 kT Y (1/q^2 - 1/pi^2) / (32 pi kappa), in ff_RG;
    (2) odd moduli: the reported sigma0, flowed from the cutoff to the box scale
    2 pi / L, leaves no stress there (the scene-scale tune_stress)."""
    from compare import rg
    from compare.theory import Moduli
    odd = dict(lam=20.0, mu=15.0, kappa=1.3, K=0.5, A=1.0, kT=0.7, D=1.0, D_f=1.0)
    path = tmp_path / "even.toml"
    path.write_text(theory_scene_text(dict(odd, K=0.0, A=0.0, kT=0.01)))
    d = _json(capsys, ["theory", str(path), "--json"])
    q, area = np.array(d["harmonic"]["q"]), 256.0
    Y = 4 * 15.0 * 35.0 / 50.0
    kappa_R = 1.3 + 3 * 0.01 * Y * (1 / q ** 2 - 1 / np.pi ** 2) / (32 * np.pi * 1.3)
    assert d["rg"]["sigma0"] == 0.0
    # second order: (first-order shift)^2 ~ 0.2 % at the smallest q
    assert np.allclose(d["rg"]["ff"], 0.01 / (area * kappa_R * q ** 4), rtol=4e-3)
    # the correction is resolved: ~4.5 % at the smallest q, 10x the tolerance
    assert d["rg"]["ff"][0] < 0.96 * d["harmonic"]["ff"][0]

    path.write_text(theory_scene_text(odd))  # the RG needs FD scenes
    d = _json(capsys, ["theory", str(path), "--json"])
    sigma0, cutoff = d["rg"]["sigma0"], d["rg"]["cutoff"]
    assert cutoff == pytest.approx(np.pi) and sigma0 != 0.0
    m = Moduli(20.0, 15.0, 1.3, 0.5, 1.0, kT=0.7)
    box_q = 2 * np.pi / 16
    end = rg.integrate(m, cutoff, box_q, sigma0).at(box_q)
    assert abs(end["sigma"]) < 1e-8 * end["kappa"] * box_q ** 2
    untuned = rg.integrate(m, cutoff, box_q, 0.0).at(box_q)
    # without tuning the flow generates |sigma| ~ 4e-4 kappa q^2 there (measured)
    assert abs(untuned["sigma"]) > 1e-4 * untuned["kappa"] * box_q ** 2


def test_fit_json_plot_and_compare(crossover_run, tmp_path, capsys):
    d = _json(capsys, ["fit", str(crossover_run), "--json", "--window", "0.09", "0.9"])
    for key in ("eta", "eta_u", "u1u2", "tension"):
        assert set(d[key]) >= {"value", "error"}
    assert d["window"] == [0.09, 0.9] and "q_th" in d
    # the fit reports the scene's S105 q_th (what `theory` says for the same scene)
    with h5py.File(crossover_run) as f:
        scene = f.attrs["scene"]
    (tmp_path / "c.toml").write_text(scene)
    assert d["q_th"] == pytest.approx(_json(capsys, ["theory", str(tmp_path / "c.toml"),
                                                     "--json"])["q_th"], rel=1e-12)
    out = tmp_path / "p.png"
    assert main(["plot", str(crossover_run), str(crossover_run), "-o", str(out)]) == 0
    assert out.stat().st_size > 10_000


def synthetic_pair(tmp_path, kappa_b, seeds=(21, 22)):
    """Two runs of one scene (kappa = 1); B's spectra are those of kappa_b (as a solver
    that gets kappa wrong would write)."""
    from compare import synthetic as sy
    from compare.theory import Moduli
    paths = []
    for name, kappa, seed in (("a", 1.0, seeds[0]), ("b", kappa_b, seeds[1])):
        m = Moduli(20.0, 20.0, kappa, 0.0, 0.0)
        ff, frame = sy.crossover_spectra(m, 32.0 ** 2, q_c=1e-6, eta=0.8, eta_u=0.4)
        path = tmp_path / f"{name}.h5"
        sy.write_synthetic_run(path, sy.scene_text(kappa=1.0, n=32), ff, frame,
                               n_blocks=32, block_samples=20, seed=seed)
        paths.append(path)
    return paths


def test_compare_detects_a_small_true_disagreement(tmp_path, capsys):
    """Two harmonic synthetic runs (different seeds): the same kappa agrees (a correct
    pair is called "disagree" with probability 1 - confidence = 1 %; these seeds are
    fixed); B with the spectra of kappa 0.95 under the same scene (C_ff 5 % apart at
    every q, ~1.5 combined errors per axis point; measured max |z| over the binned
    points, four seed pairs, against the Sidak threshold 4.1: 5.4-7.8 at 4 %, 4.2-6.4
    at 3 %) must disagree (exit 1)."""
    a, b = synthetic_pair(tmp_path, 1.0)
    assert main(["compare", str(a), str(b)]) == 0
    a, b = synthetic_pair(tmp_path, 0.95)
    capsys.readouterr()
    assert main(["compare", str(a), str(b), "--json"]) == 1
    rep = json.loads(capsys.readouterr().out)
    assert rep["agree"] is False


@pytest.mark.parametrize("method", ["spectral", "mesh"])
def test_solver_run_file_loads_fits_and_plots(method, tmp_path, capsys):
    """A real solver's file goes through fit, plot and the summary; the summary's
    harmonic column is kT L_f / (area D_f kappa q^4) and its measured C_ff column the
    file's own (q, 0) spectrum."""
    __import__(f"{method}.solver")  # a solver that does not import fails here
    scene = tmp_path / f"{method}.toml"
    dt = 0.01 if method == "spectral" else 0.002
    scene.write_text(SOLVER_SCENE.replace({"run.method": method, "run.dt": dt}).to_toml())
    out = tmp_path / f"{method}.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    d = _json(capsys, ["fit", str(out), "--json"])
    assert d["method"] == method and np.isfinite(d["eta"]["value"])
    with h5py.File(out) as f:
        assert d["n_samples"] == f["spectra"].attrs["n_samples"] > 0
        area = float(f["spectra"].attrs["area"])
        ff_axis = f["spectra/ff"][0, 1:4]
    png = tmp_path / f"{method}.png"
    assert main(["plot", str(out), "-o", str(png)]) == 0
    assert png.stat().st_size > 10_000
    from compare.commands import print_summary
    print_summary(out)
    lines = capsys.readouterr().out.splitlines()
    header = lines[1].split()
    assert header[:4] == ["q", "C_ff", "+-", "harm_ff"]
    rows = np.array([[float(v) for v in line.split()] for line in lines[2:5]])
    assert np.allclose(rows[:, 3], 1.0 / (area * rows[:, 0] ** 4), rtol=2e-3)
    assert np.allclose(rows[:, 1], ff_axis, rtol=2e-3)
