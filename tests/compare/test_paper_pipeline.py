"""`oddmem paper`: the whole pipeline on tiny sweeps (8 x 8 grid and lattice, a few
hundred steps; both methods, a K_odd and an A_odd data set, two seeds of one), and the
captions' non-dimensionalization against harmonic runs.

Sweep files written here -> `oddmem sweep --workers 0` -> `oddmem paper fig2 | fig3 |
table | cost | theory`; the assertions are on the structure and the finite values of
the output (these runs are far too short for physics)."""
import json
import math

import numpy as np
import pytest

from compare import paper
from compare.fit import fit_master
from compare.loader import load_run
from compare.theory import Moduli, thermal
from oddmem.cli import main
from tests.scenes import BASE
from oddmem.store import read_run

SWEEP = """
[sweep]
base = "base.toml"
name = "{name}"
threads = 1
retries = 0
[[point]]
"model.K_odd" = 0.3
"run.seed" = 1
[[point]]
"model.K_odd" = 0.3
"run.seed" = 2
[[point]]
"model.A_odd" = 0.3
"run.seed" = 1
"""
# paper-like set-up at toy size: zero pressure, kappa/kT = 10
TINY = {"noise.kT": 0.1, "run.steps": 400, "run.equilibrate": 100, "run.sample_every": 2,
        "run.block_samples": 10, "barostat": {"tau": 1.0}}
# the same continuum sheet for both methods: the mesh's lam + 8 C2 = the spectral lam
METHODS = {"spectral": {"model.lam": 1.4}, "mesh": {"mesh": {"C2": 0.05}}}


def oddmem(capsys, *argv):
    """(exit code, stdout, stderr) of `oddmem ARGV` in this process."""
    capsys.readouterr()
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    """Two finished sweep folders, one per method (3 points each)."""
    root = tmp_path_factory.mktemp("paper")
    dirs = []
    for method, extra in METHODS.items():
        d = root / method
        d.mkdir()
        scene = BASE.replace({"run.method": method, **TINY, **extra})
        (d / "base.toml").write_text(scene.to_toml())
        (d / "sweep.toml").write_text(SWEEP.format(name=method))
        assert main(["sweep", str(d / "sweep.toml"), "--workers", "0"]) == 0
        dirs.append(d / method)
    return dirs


def test_runs_are_grouped_by_scene_and_seeds_pooled(sweeps):
    runs, notes = paper.collect(sweeps)
    assert len(runs) == 6 and notes == []
    sets = paper.group(runs)
    assert len(sets) == 4   # (K_odd, A_odd) x (mesh, spectral); the two seeds pooled
    assert sorted(len(d.runs) for d in sets) == [1, 1, 2, 2]
    assert {d.figure for d in sets} == {"fig2", "fig3"}
    # a mesh and a spectral run of one continuum sheet (lam + 8 C2) are one data set
    assert len({d.key for d in sets}) == 2
    assert {d.method for d in sets} == {"mesh", "spectral"}
    pooled = paper.pooled_curve(next(d for d in sets if len(d.runs) == 2))
    assert pooled.n_runs == 2 and np.all(np.isfinite(pooled.y["ff"]))
    assert np.all(pooled.se["ff"] > 0)


def test_mesh_runs_are_read_in_the_barostats_box(sweeps):
    """q and area of a barostatted mesh run are those of the box it was sampled in (the
    mean area scale the run file records), not of its reference lattice."""
    mesh = [r for r in paper.collect(sweeps)[0] if r.method == "mesh"]
    for r in mesh:
        ref = read_run(r.path)
        assert r.box_source == "mean over the samples" and r.box_scale != 1.0
        np.testing.assert_allclose(r.data.qx, ref.qx / r.box_scale, rtol=1e-12)
        assert paper.box_area(r) == pytest.approx(ref.area * r.box_scale ** 2)
        q_th = thermal(r.moduli)["q_th"]
        x, _, _ = paper.nondimensional(r, q_th)
        np.testing.assert_allclose(x[0], abs(ref.qx[1]) / r.box_scale / q_th, rtol=1e-12)


def test_pooled_seeds_are_the_block_weighted_mean_with_combined_errors(sweeps):
    sets = paper.group(paper.collect(sweeps)[0])
    ds = next(d for d in sets if len(d.runs) == 2)
    q_th = thermal(ds.moduli)["q_th"]
    (x1, y1, s1), (x2, y2, s2) = (paper.nondimensional(r, q_th) for r in ds.runs)
    w1, w2 = (r.data.blocks["ff"].shape[0] for r in ds.runs)
    w1, w2 = w1 / (w1 + w2), w2 / (w1 + w2)
    pooled = paper.pooled_curve(ds)
    for k in ("ff", "u1u1", "u1u2"):
        np.testing.assert_allclose(pooled.y[k], w1 * y1[k] + w2 * y2[k], rtol=1e-12)
        np.testing.assert_allclose(pooled.se[k], np.hypot(w1 * s1[k], w2 * s2[k]),
                                   rtol=1e-12)
    np.testing.assert_allclose(pooled.x, w1 * x1 + w2 * x2, rtol=1e-12)


@pytest.mark.parametrize("which", ["fig2", "fig3"])
def test_figure_commands_write_a_png(sweeps, tmp_path, capsys, which):
    out = tmp_path / f"{which}.png"
    code, _, err = oddmem(capsys, "paper", which, *sweeps, "-o", out)
    assert code == 0, err
    assert out.stat().st_size > 20_000   # three panels with data, not an empty canvas
    assert "wrote" in err and "2 data set/method pairs" in err


def test_table_has_both_methods_and_all_keys(sweeps, capsys):
    # these runs lie above q_th (x = q/q_th from 2.9 to 15): fit there, for the plumbing
    fast = ("--window", 1, 20, "--bootstrap", 10)
    code, out, err = oddmem(capsys, "paper", "table", *sweeps, "--json", *fast)
    assert code == 0, err
    tab = json.loads(out)
    rows = {(r["figure"], r["method"]) for r in tab["rows"]}
    assert rows == {(f, m) for f in ("fig2", "fig3") for m in ("mesh", "spectral")}
    for r in tab["rows"]:
        for k in paper.EXPONENTS:
            assert set(r[k]) >= {"value", "error", "at_bound", "chi2_dof"}
            assert math.isfinite(r[k]["value"]) and math.isfinite(r[k]["error"])
        assert len(r["window"]) == 2 and r["window"][0] < r["window"][1]
        assert set(r["z_rg"]) == set(paper.EXPONENTS)
    # each row is the master fit of that figure's runs of that method (called here on the
    # data sets `paper` groups, not through the table), and its z-scores are written out
    sets = paper.group(paper.collect(sweeps)[0])
    for r in tab["rows"]:
        runs = [run for d in paper.of_figure(sets, r["figure"]) if d.method == r["method"]
                for run in d.runs]
        direct = fit_master(runs, window=(1, 20), seed=0, tension="auto", n_boot=10)
        for k in paper.EXPONENTS:
            assert r[k]["value"] == pytest.approx(direct[k]["value"], rel=1e-12), (r, k)
            assert r[k]["error"] == pytest.approx(direct[k]["error"], rel=1e-12), (r, k)
            rg_k = tab["rg"][r["figure"]][k]
            if not r[k]["at_bound"]:
                assert r["z_rg"][k] == pytest.approx((r[k]["value"] - rg_k) / r[k]["error"])
    for figure, z in tab["z_methods"].items():
        pair = {r["method"]: r for r in tab["rows"] if r["figure"] == figure}
        for k in paper.EXPONENTS:
            a, b = pair["mesh"][k], pair["spectral"][k]
            if not (a["at_bound"] or b["at_bound"]):
                assert z[k] == pytest.approx((a["value"] - b["value"])
                                             / math.hypot(a["error"], b["error"]))
    assert tab["rg"]["fig2"]["u1u2"] == 2.0 and tab["rg"]["fig3"]["u1u2"] == 2.4
    assert tab["published_eta"]["Fourier Monte Carlo"] == {"value": 0.795, "error": 0.01}
    assert set(tab["z_methods"]) == {"fig2", "fig3"}
    code, md, _ = oddmem(capsys, "paper", "table", *sweeps, *fast)
    assert code == 0 and "z-scores" in md
    assert sum(line.startswith(("| fig2 |", "| fig3 |")) for line in md.splitlines()) == 6
    # the default window (below q_th) holds none of these points: NaN rows with a note
    code, out, err = oddmem(capsys, "paper", "table", *sweeps, "--json")
    assert code == 0 and "no run has points in the window" in err
    assert all(r["eta"]["value"] is None for r in json.loads(out)["rows"])


def model_relaxation_time(run):
    """1 / (D_f kappa^R q_min^4) with kappa^R = kT L_f / (area D_f q^4 C_ff) (paper Eq. 7
    inverted, no tension) is area C_ff(q_min) / (kT L_f), written out from the run file:
    C_ff at (+-q_min, 0), the area of the box sampled (reference area x the mean area
    scale), kT = 0.1, L_f = 1, no acceleration."""
    stored = read_run(run.path)
    c_ff = 0.5 * (stored.spectra["ff"][0, 1] + stored.spectra["ff"][0, -1])
    return stored.area * run.box_scale ** 2 * c_ff / 0.1


def test_cost_table_rows_are_finite(sweeps, capsys):
    """Steps, the sampled time, the model tau_f written out from the run files, and the
    relaxation times sampled = sampled time / tau_f; the rest finite and positive."""
    code, out, err = oddmem(capsys, "paper", "cost", *sweeps, "--json")
    assert code == 0, err
    rows = json.loads(out)["rows"]
    assert len(rows) == 4
    sets = {(d.label(), d.method): d for d in paper.group(paper.collect(sweeps)[0])}
    for r in rows:
        assert r["cpu_seconds"] > 0 and r["steps"] == (400 + 100) * r["n_runs"]  # + equil.
        assert r["simulated_time"] == pytest.approx(r["n_runs"] * 400 * 0.02)
        runs = sets[r["dataset"], r["method"]].runs
        assert r["tau_f_model"] == pytest.approx(
            np.mean([model_relaxation_time(run) for run in runs]), rel=1e-9)
        assert r["relaxation_times"] == pytest.approx(r["simulated_time"] / r["tau_f"])
        for k in ("tau_f", "tau_f_model", "relaxation_times", "rel_error_ff_qmin"):
            assert math.isfinite(r[k]) and r[k] > 0


def test_theory_command_prints_tuned_stresses_with_the_papers_signs(tmp_path, capsys):
    out = tmp_path / "rg.png"
    code, text, err = oddmem(capsys, "paper", "theory", "-o", out, "--json")
    assert code == 0, err
    assert out.stat().st_size > 20_000
    res = json.loads(text)
    for got in (res["tuned_stress"], res["at_paper_rate_ratio"]["tuned_stress"]):
        assert got["K_odd"] > 0 > got["A_odd"]
    # at tau = 4 the paper's quoted values (3 digits) are reproduced
    at4 = res["at_paper_rate_ratio"]["tuned_stress"]
    assert at4["K_odd"] == pytest.approx(5.94e-3, rel=2e-3)
    assert at4["A_odd"] == pytest.approx(-1.58e-3, rel=4e-3)


def test_missing_points_are_reported_and_an_empty_folder_is_refused(sweeps, tmp_path,
                                                                     capsys):
    code, _, err = oddmem(capsys, "paper", "fig2", tmp_path, "-o", tmp_path / "x.png")
    assert code == 2 and "no sweep index" in err
    assert not (tmp_path / "x.png").exists()


def test_a_folder_without_its_index_yet_is_read_from_its_run_files(sweeps, tmp_path):
    """A sweep that has not written its index (a production run order still going):
    its run files are used, and a note says the index is missing."""
    import shutil
    for f in sweeps[0].glob("*.h5"):
        shutil.copy(f, tmp_path / f.name)
    runs, notes = paper.collect([tmp_path])
    assert len(runs) == 3 and len(notes) == 1 and "no sweep index yet" in notes[0]


# ------------------------------------------------------------ non-dimensionalization --
def test_caption_units_are_the_printed_formulas():
    """compare.paper.caption_units == the captions of Figs. 2 (K_odd) and 3 (A_odd),
    with oddmem's sign of C_u1u2 for K_odd (DESIGN 3.2)."""
    lam, mu, kT, area, q = 3.0, 2.0, 0.7, 50.0, 0.4
    K = 1.5
    u = paper.caption_units(Moduli(lam, mu, 1.3, K_odd=K, kT=kT), area, q)
    J = K ** 2 + mu * (lam + 2 * mu)
    assert u["ff"] == pytest.approx(kT / (area * 1.3 * q ** 4), rel=1e-12)
    assert u["u1u1"] == pytest.approx(kT * (2 * K ** 2 + mu * (lam + 3 * mu))
                                      / (area * (lam + 3 * mu) * J * q ** 2), rel=1e-12)
    assert u["u1u2"] == pytest.approx(-kT * K * (lam + mu) / (area * (lam + 3 * mu) * J
                                                               * q ** 2), rel=1e-12)
    A = 0.8
    u = paper.caption_units(Moduli(lam, mu, 1.3, A_odd=A, kT=kT), area, q)
    assert u["u1u1"] == pytest.approx(kT / (area * (lam + 2 * mu) * q ** 2), rel=1e-12)
    assert u["u1u2"] == pytest.approx(kT * A / (area * (lam + 3 * mu) * (lam + 2 * mu)
                                                 * q ** 2), rel=1e-12)


HARMONIC_SCENE = {"run.method": "spectral", "spectral": {"nonlinear": False},
                  "model.A_odd": 0.5, "domain.n": [8, 8], "run.steps": 20000,
                  "run.equilibrate": 200, "run.sample_every": 4, "run.block_samples": 50}


def test_nondimensional_harmonic_run_is_the_captions_power_law(tmp_path):
    """A harmonic (linear) spectral run in the captions' units is (q/q_th)^-4 for C_ff
    and (q/q_th)^-2 for C_u1u1 and C_u1u2, within its errors (relative errors 1.5-8 %,
    C_u1u2 16-52 %). 4 points x 3 spectra, |z| < 4.5 each: false-alarm rate about
    12 x 7e-6 = 1e-4 (seeded: reproducible)."""
    path = tmp_path / "harm.h5"
    scene = BASE.replace(HARMONIC_SCENE)
    (tmp_path / "h.toml").write_text(scene.to_toml())
    assert main(["run", str(tmp_path / "h.toml"), "--out", str(path), "--quiet"]) == 0
    run = load_run(path)
    x, y, se = paper.nondimensional(run, thermal(run.moduli)["q_th"])
    for key, power in (("ff", 4), ("u1u1", 2), ("u1u2", 2)):
        z = (y[key] - x ** -power) / se[key]
        assert np.all(np.abs(z) < 4.5), (key, z)


# ------------------------------------------------------------------- slow: run length --
# Fig. 3's kappa/kT = 1 data set, spectral (oddmem/sweeps/paper/fig3_spectral.toml point
# 0: 36^2 grid in the mesh's box, lam + 8 C2 = 43.04, mu = 20, A_odd = 6, zero pressure)
FIG3_KT1 = BASE.replace({
    "model.lam": 43.04, "model.mu": 20.0, "model.kappa": 1.0, "model.A_odd": 6.0,
    "noise.kT": 1.0, "domain.n": [36, 36], "domain.length": [35.0, 34.641016],
    "run.method": "spectral", "run.dt": 0.002, "run.equilibrate": 60000,
    "run.steps": 500000, "run.sample_every": 100, "run.block_samples": 25,
    "run.check_every": 100, "run.seed": 2026, "barostat": {"target": 0.0, "tau": 10.0}})


@pytest.mark.slow
@pytest.mark.timeout(2400)  # two runs of ~280 and ~190 CPU s (docstring)
def test_a_half_length_run_fits_the_full_runs_exponents(tmp_path):
    """The full run of the data set (500000 steps, ~280 CPU s) and a half-length run of
    another seed (250000 steps, ~190 CPU s), each fitted alone by fit_master: eta and
    eta_u agree, |z| < 3 with both errors (false-alarm rate 0.5 % for the two if the
    bootstrap errors are right). Measured (docs/validation/paper.md): z = 0.76 (eta) and
    0.48 (eta_u) at half length; a quarter-length run (125000 steps) gave eta off by
    z = 4.9: too short for eta at this size."""
    fits = {}
    for name, changes in (("full", {}), ("half", {"run.steps": 250000, "run.seed": 7})):
        (tmp_path / f"{name}.toml").write_text(FIG3_KT1.replace(changes).to_toml())
        assert main(["run", str(tmp_path / f"{name}.toml"), "--out",
                     str(tmp_path / f"{name}.h5"), "--quiet"]) == 0
        fits[name] = fit_master([str(tmp_path / f"{name}.h5")], seed=0)
    for key in ("eta", "eta_u"):
        full, half = fits["full"][key], fits["half"][key]
        assert not (full["at_bound"] or half["at_bound"]), key
        z = (half["value"] - full["value"]) / math.hypot(half["error"], full["error"])
        assert abs(z) < 3, (key, full, half)
