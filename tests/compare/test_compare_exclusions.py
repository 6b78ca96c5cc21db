"""`oddmem compare` says why points are left out and how many are left per observable.

Synthetic harmonic runs (compare.synthetic) of one A_odd sheet: a mesh-like file (16 x 16
triangular lattice, so the lattice rule applies) against a spectral one (16 x 16 grid).
The rule is recomputed here from compare.lattice's symbols and the runs' values and
errors as the report gives them: a point of observable X is excluded when the mesh's
predicted shift |delta| |X| (for C_u1u2: |delta| sqrt|X_LL X_TT|) exceeds lattice_tol
times sqrt(se_A^2 + se_B^2); it is kept when not excluded and its z-score is finite.
Precise runs (16 blocks of 20 samples) have small errors, so the rule leaves C_ff and
C_u1u1 only their two smallest-q points; noisy runs (4 blocks of 4) keep at least 5 of
every observable. The files are seeded: no statistical test here.
"""
import json

import numpy as np
import pytest

from compare import agreement as ag
from compare import synthetic as sy
from compare.lattice import LatticeSymbols
from compare.loader import load_run
from compare.theory import Moduli
from oddmem.cli import main

MODULI = Moduli(20.0, 20.0, 1.0, 0.0, 2.0)   # lam, mu, kappa, K_odd, A_odd
N = 16


def write_pair(tmp, n_blocks, block_samples):
    """(mesh, spectral) synthetic harmonic run files of the MODULI sheet."""
    paths = []
    for method, seed in (("mesh", 1), ("spectral", 2)):
        area = sy.grid(N, 1.0, method)[2]
        ff, frame = sy.crossover_spectra(MODULI, area, 1e-6, 0.8, 0.4)   # harmonic
        path = tmp / f"{method}_{n_blocks}x{block_samples}.h5"
        sy.write_synthetic_run(path, sy.scene_text(A_odd=2.0, n=N, method=method), ff,
                               frame, n_blocks=n_blocks, block_samples=block_samples,
                               seed=seed)
        paths.append(str(path))
    return paths


@pytest.fixture(scope="module")
def precise_pair(tmp_path_factory):
    return write_pair(tmp_path_factory.mktemp("excl"), n_blocks=16, block_samples=20)


@pytest.fixture(scope="module")
def noisy_pair(tmp_path_factory):
    return write_pair(tmp_path_factory.mktemp("excl"), n_blocks=4, block_samples=4)


def independent_counts(rep, mesh_path, lattice_tol=ag.DEFAULT_LATTICE_TOL):
    """Per observable (total, excluded by the lattice rule, kept) recomputed from the
    cuts' values and errors, with the axis lattice corrections from the mesh run's own
    symbols (the |q| bins' from the report: shell averages)."""
    run = load_run(mesh_path)
    symbols = LatticeSymbols(run.scene, run.moduli)
    counts = {}
    for j, k in enumerate(ag.SPECTRA):
        total = lattice = kept = 0
        for cut, c in rep["cuts"].items():
            o = c[k]
            if cut == "axis":
                delta = np.array([symbols.frame(q, 0.0)[j] for q in c["q_a"]])
                assert np.allclose(o["delta_a"], delta, rtol=1e-12, atol=1e-15)
            else:
                delta = np.asarray(o["delta_a"])
            assert np.all(np.asarray(o["delta_b"]) == 0.0)    # the spectral run
            if k == "u1u2":
                ref = np.sqrt(np.abs(c["u1u1"]["a"] * c["u2u2"]["a"]))
            else:
                ref = np.abs(o["a"])
            shift = np.abs(delta) * ref
            se = np.hypot(o["se_a"], o["se_b"])
            out = shift > lattice_tol * se
            z = (o["a"] - o["b"]) / se
            total += len(c["q"])
            lattice += int(np.sum(out))
            kept += int(np.sum(~out & np.isfinite(z)))
        counts[k] = (total, lattice, kept)
    return counts


def test_counts_add_up_and_match_the_lattice_rule_recomputed(precise_pair, noisy_pair):
    """n_total = kept + excluded, excluded = lattice + no finite z, and each equals the
    rule recomputed from the lattice symbols; n_kept is the number of tested z-scores;
    one reason per excluded point, naming the lattice correction. Catches: excluded
    points counted as kept, a total that misses a cut, reasons missing or misattributed."""
    for pair in (precise_pair, noisy_pair):
        rep = ag.agreement(*pair)
        ref = independent_counts(rep, pair[0])
        assert sum(s["n_kept"] for s in rep["observables"].values()) == rep["n_tests"]
        for k, s in rep["observables"].items():
            total, lattice, kept = ref[k]
            assert (s["n_total"], s["n_excluded_lattice"], s["n_kept"]) == ref[k], k
            assert s["n_total"] == s["n_kept"] + s["n_excluded"]
            assert s["n_excluded"] == s["n_excluded_lattice"] + s["n_excluded_no_z"]
            assert s["n_kept"] == s["n"]
            assert total == N // 2 + len(rep["cuts"]["bins"]["q"])   # (q, 0): q > 0
            assert len(s["excluded_why"]) == s["n_excluded"]
            assert sum("lattice correction" in w for w in s["excluded_why"]) == lattice
            whys = [w for c in rep["cuts"].values() for w in c[k]["why"]]
            assert sum(w == "" for w in whys) == kept
    # the precise pair excludes most C_ff points, the noisy one fewer: the counts move
    precise = ag.agreement(*precise_pair)["observables"]["ff"]
    noisy = ag.agreement(*noisy_pair)["observables"]["ff"]
    assert precise["n_excluded_lattice"] > noisy["n_excluded_lattice"] > 0


def test_reason_states_the_lattice_correction_and_its_shift(precise_pair):
    """The reason of an excluded axis point gives the mesh's |delta| in percent and the
    predicted shift in combined errors, both as the rule computes them."""
    rep = ag.agreement(*precise_pair)
    c = rep["cuts"]["axis"]
    o = c["ff"]
    i = int(np.flatnonzero(o["excluded"])[0])
    shift = abs(o["delta_a"][i]) * abs(o["a"][i]) / np.hypot(o["se_a"][i], o["se_b"][i])
    assert o["why"][i] == (f"lattice correction {100 * abs(o['delta_a'][i]):.3g} % shifts "
                           f"X by {shift:.3g} errors > 0.5")
    assert f"axis q = {c['q'][i]:.4g}: {o['why'][i]}" in rep["observables"]["ff"][
        "excluded_why"]


def test_point_without_finite_z_is_excluded_and_counted():
    """A point whose errors both vanish (constant blocks) has no finite z-score: it is
    not tested, so it must not count as kept, and its reason says so."""
    q = np.array([0.2, 0.4, 0.6])
    rng = np.random.default_rng(5)
    blocks = {k: 1.0 + 0.1 * rng.standard_normal((8, 3)) for k in ag.SPECTRA}
    other = {k: 1.0 + 0.1 * rng.standard_normal((8, 3)) for k in ag.SPECTRA}
    blocks["ff"][:, 1] = 1.0
    other["ff"][:, 1] = 2.0
    zero = {k: np.zeros(3) for k in ag.SPECTRA}
    res = ag.compare_points(ag.Points("axis", q, blocks, zero),
                            ag.Points("axis", q, other, zero), 0.5)
    s = ag.exclusion_counts({"axis": res}, "ff")
    assert (s["n_total"], s["n_kept"], s["n_excluded_no_z"], s["n_excluded_lattice"]) == (
        3, 2, 1, 0)
    assert res["ff"]["why"][1].startswith("no finite z-score")
    assert s["n_kept"] == ag.summarize(res["ff"]["z"][~res["ff"]["excluded"]])["n"]


def test_few_kept_points_warn_in_text_and_json(precise_pair, noisy_pair, capsys):
    """Where the lattice rule leaves an observable fewer than MIN_POINTS_PER_OBSERVABLE
    points, the JSON names it (few_points, warnings) and the text says after the verdict
    line that the verdict rests on that many points; the verdict and exit code are the
    rule's. The noisy pair keeps enough of every observable: no warning."""
    ref = independent_counts(ag.agreement(*precise_pair), precise_pair[0])
    few = [k for k in ag.SPECTRA if ref[k][2] < ag.MIN_POINTS_PER_OBSERVABLE]
    assert ag.MIN_POINTS_PER_OBSERVABLE == 3 and 0 < len(few) < len(ag.SPECTRA)
    rc = main(["compare", *precise_pair, "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == (0 if out["agree"] else 1)
    assert out["few_points"] == few and out["min_points"] == 3
    sentence = out["few_points_warning"]
    assert sentence in out["warnings"]
    assert sentence.startswith(f"the verdict on {ag.LABELS[few[0]]} rests on "
                               f"{ref[few[0]][2]} of {ref[few[0]][0]} points")
    for k in ag.SPECTRA:
        assert (f"on {ag.LABELS[k]} " in sentence) == (k in few), k
    rc_text = main(["compare", *precise_pair])
    lines = capsys.readouterr().out.splitlines()
    assert rc_text == rc
    verdict = next(i for i, line in enumerate(lines) if line.startswith("verdict: "))
    assert lines[verdict + 1] == f"** warning: {sentence}"
    assert sum(sentence in line for line in lines) == 1

    main(["compare", *noisy_pair, "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["few_points"] == [] and out["few_points_warning"] is None
    assert not any("rests on" in w for w in out["warnings"])
    main(["compare", *noisy_pair])
    assert "rests on" not in capsys.readouterr().out


def test_text_prints_the_per_observable_table(precise_pair, capsys):
    """`oddmem compare` prints one row per observable: total, excluded by the lattice
    rule, excluded without a finite z, kept ('!' below the minimum), chi2/dof, max|z|,
    the numbers of the JSON report."""
    rep = ag.agreement(*precise_pair)
    main(["compare", *precise_pair])
    lines = capsys.readouterr().out.splitlines()
    head = next(i for i, line in enumerate(lines) if line.split() == [
        "observable", "total", "excl.", "lattice", "excl.", "no", "z", "kept", "chi2/dof",
        "max|z|"])
    rows = {line.split()[0]: line.split()[1:] for line in lines[head + 1:head + 5]}
    assert set(rows) == {ag.LABELS[k] for k in ag.SPECTRA}
    for k, s in rep["observables"].items():
        total, lattice, no_z, kept, chi2_dof, max_z = rows[ag.LABELS[k]]
        mark = "!" if s["n_kept"] < ag.MIN_POINTS_PER_OBSERVABLE else ""
        assert (int(total), int(lattice), int(no_z), kept) == (
            s["n_total"], s["n_excluded_lattice"], s["n_excluded_no_z"],
            f"{s['n_kept']}{mark}")
        assert (chi2_dof, max_z) == (f"{s['chi2'] / s['dof']:.3g}", f"{s['max_abs_z']:.3g}")
