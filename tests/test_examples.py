"""The scripts in examples/ run at their reduced size (--quick; ~25 s of CPU together)
and what they write is the physics they claim: harmonic spectra and exponents of a
spectral run, a resumable mesh sweep whose every point is done and matches exact
harmonic lattice theory, and a spectral / mesh pair that agrees. Seeded; the
statistical checks and their false-alarm rates are in tests/README.md."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import oddmem
from compare.lattice import LatticeSymbols
from compare.loader import load_run
from oddmem.jsonsafe import dumps
from tests.stat_family import ALPHA, assert_family, family_p_values

ROOT = Path(__file__).resolve().parents[1]
EXPONENT_SIGMAS = 4.5  # per fitted exponent: two-sided p = 7e-6


def run_example(name, tmp_path, *args):
    """Run examples/NAME.py --quick --out OUT in tmp_path; returns (OUT, completed)."""
    out = tmp_path / name
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    done = subprocess.run([sys.executable, str(ROOT / "examples" / f"{name}.py"), "--quick",
                           "--out", str(out), *args], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return out, done


def axis_blocks(result):
    """Per-block (q > 0, 0) cuts of C_ff, C_u1u1 and Re C_u1u2: {name: (blocks, nq)}."""
    k = slice(1, len(result.qx) // 2)
    return {"ff": result.blocks["ff"][:, 0, k], "u1u1": result.blocks["uu"][:, 0, k, 0, 0].real,
            "u1u2": result.blocks["uu"][:, 0, k, 0, 1].real}


def test_quick_spectral_run_has_harmonic_spectra_and_exponents(tmp_path):
    out, done = run_example("quick_spectral", tmp_path)
    summary = json.loads((out / "summary.json").read_text())
    result = oddmem.open_run(summary["file"])
    assert result.status == "done" and result.scene.noise.kT == 1e-4
    harmonic = oddmem.theory(result.scene)["harmonic"]
    p = {}
    for name, blocks in axis_blocks(result).items():
        table = summary["spectra"][name]  # what it printed is what the file holds
        np.testing.assert_allclose(table["mean"], blocks.mean(0), rtol=1e-12)
        np.testing.assert_allclose(table["harmonic"], harmonic[name], rtol=1e-12)
        p.update(family_p_values(blocks, harmonic[name], name))
    assert_family(p)  # the spectra are harmonic theory's, C_u1u2 (odd) included
    for key, e in summary["exponents"].items():
        assert abs(e["value"] - e["harmonic"]) < EXPONENT_SIGMAS * e["error"], (key, e)
    assert f"{summary['exponents']['eta']['value']:6.3f}" in done.stdout
    figure = Path(summary["figure"])
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 20000


def lattice_harmonic(result):
    """Exact harmonic (q, 0) cuts of C_ff and C_u1u1 (longitudinal) on the mesh's lattice:
    continuum harmonic theory times the lattice/continuum ratio of compare.agreement."""
    moduli = load_run(result.path, purpose="fit", box="actual").moduli
    symbols = LatticeSymbols(result.scene, moduli)
    q = result.qx[1:len(result.qx) // 2]
    delta = np.array([symbols.frame(qi, 0.0) for qi in q])
    harmonic = oddmem.theory(result.scene)["harmonic"]
    return {"ff": harmonic["ff"] * (1 + delta[:, 0]), "u1u1": harmonic["u1u1"] * (1 + delta[:, 1])}


def test_mesh_sweep_is_done_resumable_and_matches_lattice_harmonic_theory(tmp_path):
    out, done = run_example("mesh_sweep", tmp_path)
    index = json.loads((out / "kT_sweep" / "kT_sweep-index.json").read_text())
    assert [r["params"]["noise.kT"] for r in index["points"]] == [1e-3, 2e-3, 4e-3]
    assert all(r["status"] == "done" and r["exit_code"] == 0 for r in index["points"])
    assert done.stdout.count(" done ") == 3
    files = [out / "kT_sweep" / r["file"] for r in index["points"]]
    stamps = [f.stat().st_mtime_ns for f in files]
    _, again = run_example("mesh_sweep", tmp_path)  # the same command: nothing left to run
    assert "3 already finished, 0 to run" in again.stderr
    assert [f.stat().st_mtime_ns for f in files] == stamps
    p = {}
    for row, path in zip(index["points"], files):
        result = oddmem.open_run(path)
        assert result.scene.noise.kT == row["params"]["noise.kT"] and result.status == "done"
        blocks, theory = axis_blocks(result), lattice_harmonic(result)
        for name in theory:
            p.update(family_p_values(blocks[name], theory[name], f"kT {row['id']} {name}"))
    assert_family(p)  # every point: C_ff and C_u1u1 of the harmonic lattice at its kT


def test_compare_methods_pair_agrees(tmp_path):
    out, done = run_example("compare_methods", tmp_path)
    verdict = json.loads((out / "verdict.json").read_text())
    runs = [oddmem.open_run(out / f"{m}.h5") for m in ("spectral", "mesh")]
    assert [r.method for r in runs] == ["spectral", "mesh"]
    assert all(r.status == "done" and r.n_samples == 280 for r in runs)
    assert runs[0].scene.replace({"run.method": "mesh"}).model == runs[1].scene.model
    assert verdict == json.loads(dumps(oddmem.compare(*runs)))
    assert ("verdict: AGREE" if verdict["agree"] else "verdict: DISAGREE") in done.stdout
    assert verdict["n_tests"] > 20
    # the physics, at the family-wise rate of tests/README.md instead of compare's 1 %
    strict = oddmem.compare(*runs, confidence=1 - ALPHA)
    assert strict["agree"], (strict["max_abs_z"], strict["z_threshold"])
