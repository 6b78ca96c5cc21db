"""Every error a user can cause ends with exit 2 (or the documented code), one
line `oddmem: <subject>: <what is wrong>` naming its real subject, and nothing new in the
output folder.

The table-driven test runs each row in-process through `oddmem.cli.main(argv)` (the same
code path as the console script: main() is where errors become exit codes) in a fresh
working folder holding a few prepared inputs, and compares the folder's listing before
and after. The rows that need a run file use synthetic ones (compare.synthetic) or a tiny
8 x 8 spectral run stopped by the driver's `should_stop` (a real interrupted file).
"""
from __future__ import annotations

import json
import os
import tracemalloc

import h5py
import numpy as np
import pytest

from compare import synthetic as sy
from compare.agreement import boxes_match
from compare.theory import Moduli
from oddmem.cli import main
from oddmem.errors import Interrupted
from oddmem.scene import SceneError, parse_scene

from .scenes import SMALL_RUN, file_text, inline_base

SCENE = SMALL_RUN


def scene_text(changes=None):
    """SCENE with changes as a file (written unchecked where it is meant to be bad)."""
    return file_text(SCENE, changes or {})


def stopped_run(path, text, stop_after_checks):
    """A real run file interrupted (as by SIGTERM) at its `stop_after_checks`-th check."""
    from oddmem.solvers import build as make_solver
    from oddmem.driver import run
    scene = parse_scene(text)
    calls = []

    def should_stop():
        calls.append(1)
        return len(calls) >= stop_after_checks
    with pytest.raises(Interrupted):
        run(make_solver(scene), scene, str(path), progress=False, should_stop=should_stop)
    return path


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """Prepared inputs, copied by reference into every row's working folder."""
    d = tmp_path_factory.mktemp("inputs")
    (d / "binary.toml").write_bytes(bytes(range(256)) * 4)
    (d / "text.h5").write_text("not an HDF5 file\n")
    with h5py.File(d / "other.h5", "w") as f:
        f["x"] = np.arange(3)
    m = Moduli(20.0, 20.0, 1.0, 0.0, 0.0)
    ff, frame = sy.crossover_spectra(m, 16.0 ** 2, q_c=1.0, eta=0.8, eta_u=0.4)
    good = sy.write_synthetic_run(d / "good.h5", sy.scene_text(n=16), ff, frame,
                                  n_blocks=8, block_samples=5, seed=3)
    raw = good.read_bytes()
    (d / "truncated.h5").write_bytes(raw[: len(raw) // 3])
    stopped_run(d / "no_samples.h5", scene_text({"run.steps": 10 ** 6,
                                                 "run.equilibrate": 10 ** 6}), 1)
    (d / "plain.toml").write_text(scene_text())
    (d / "a_file").write_text("a file, not a folder\n")
    (d / "sweep_bad_out.toml").write_text(
        '[sweep]\nout = "a_file/sub"\n' + inline_base(SCENE)
        + '[grid]\n"noise.kT" = [0.1]\n')
    (d / "sweep.toml").write_text(
        '[sweep]\n' + inline_base(SCENE) + '[grid]\n"noise.kT" = [0.1]\n')
    huge = {"domain.n": [100000, 100000]}
    for name, changes in {"huge_spectral": huge,
                          "huge_mesh": {**huge, "run.method": "mesh"},
                          "bulk_spectral": {"model.lam": -1.5},
                          "bulk_auxetic": {"model.lam": -2.5, "model.K_odd": 0.78},
                          "bulk_mesh_C2": {"model.lam": -10.0, "run.method": "mesh",
                                           "mesh.C2": 1.1}}.items():
        (d / f"{name}.toml").write_text(scene_text(changes))
    return d


# (argv, exit code, message fragment); names refer to the prepared inputs
ROWS = {
    # item 1: binary scene files
    "run binary scene": (["run", "binary.toml"], 2, "binary.toml: not a TOML scene file"),
    "theory binary scene": (["theory", "binary.toml"], 2, "binary.toml: not a TOML"),
    "theory run file as scene": (["theory", "good.h5"], 2, "good.h5: not a TOML"),
    # item 2: unusable run files for fit and plot
    "fit missing": (["fit", "missing.h5"], 2, "missing.h5: no such file"),
    "fit not HDF5": (["fit", "text.h5"], 2, "text.h5: not an HDF5 file"),
    "fit truncated": (["fit", "truncated.h5"], 2, "truncated.h5: cannot read the HDF5"),
    "fit other HDF5": (["fit", "other.h5"], 2, "other.h5: not a complete oddmem run"),
    "fit no samples": (["fit", "no_samples.h5"], 2, "no_samples.h5: holds 0 samples"),
    "fit a folder": (["fit", "."], 2, ".: is a folder"),
    "fit --window reversed": (["fit", "good.h5", "--window", "2", "1"], 2,
                              "--window: needs 0 < QMIN < QMAX"),
    "fit --window empty": (["fit", "good.h5", "--window", "50", "60"], 2,
                           "--window: [50, 60] holds 0 of the run's |q|"),
    "plot missing": (["plot", "missing.h5", "-o", "x.png"], 2, "missing.h5: no such"),
    "plot truncated": (["plot", "truncated.h5", "-o", "x.png"], 2, "truncated.h5: cannot"),
    "plot no samples": (["plot", "no_samples.h5", "-o", "x.png"], 2, "holds 0 samples"),
    "compare not HDF5": (["compare", "good.h5", "text.h5"], 2, "text.h5: not an HDF5"),
    # item 3: figure paths, refused before any work
    "plot -o missing folder": (["plot", "good.h5", "-o", "nodir/x.png"], 2,
                               "-o: folder nodir does not exist"),
    "plot -o unknown suffix": (["plot", "good.h5", "-o", "x.xyz"], 2,
                               "-o: x.xyz: suffix '.xyz' is not a format"),
    "plot -o no suffix": (["plot", "good.h5", "-o", "x"], 2, "-o: x: no suffix"),
    "compare --plot missing folder": (["compare", "good.h5", "good.h5", "--plot",
                                       "nodir/c.png"], 2, "--plot: folder nodir"),
    "compare --plot unknown suffix": (["compare", "good.h5", "good.h5", "--plot",
                                       "c.docx"], 2, "--plot: c.docx: suffix"),
    # item 4: memory estimate before allocating
    "spectral 100000^2": (["run", "huge_spectral.toml"], 2,
                          "scene: [domain] n: [100000, 100000] needs about"),
    "mesh 100000^2": (["run", "huge_mesh.toml"], 2, "[domain] n: [100000, 100000] needs"),
    # item 5: sweeps
    "sweep --workers -1": (["sweep", "sweep.toml", "--workers", "-1"], 2,
                           "--workers: must be >= 0"),
    "sweep unwritable out": (["sweep", "sweep_bad_out.toml", "--workers", "0"], 2,
                             "a_file/sub: cannot write in"),
    "sweep unreachable scheduler": (["sweep", "sweep.toml", "--scheduler",
                                     "tcp://127.0.0.1:9"], 2,
                                    "--scheduler: cannot reach a Dask scheduler"),
    "sweep bad scheduler address": (["sweep", "sweep.toml", "--scheduler", "foo://x"], 2,
                                    "--scheduler: cannot reach"),
    # item 6: lam + mu <= 0
    "lam + mu < 0": (["run", "bulk_spectral.toml"], 2,
                     "scene: [model] lam/mu: the 2-D bulk modulus lam + mu = -0.5"),
    "odd-stabilized auxetic, nonlinear": (["run", "bulk_auxetic.toml"], 2,
                                          "bulk modulus lam + mu = -1.5"),
    "mesh lam + 8 C2 + mu < 0": (["run", "bulk_mesh_C2.toml"], 2,
                                 "lam + 8 C2 + mu = -0.2"),
    # item 10: output-file errors name their subject, not "scene:"
    "run --out exists": (["run", "plain.toml", "--out", "good.h5"], 2,
                         "oddmem: --out: good.h5 exists"),
    "run --resume missing": (["run", "plain.toml", "--out", "new.h5", "--resume"], 2,
                             "oddmem: --resume: new.h5 does not exist"),
}
EXTRA_MESSAGE = {"sweep unwritable out": "[sweep] out"}
# the subject the message starts with, where the row's fragment does not start with it
SUBJECT = {"run binary scene": "scene: binary.toml: ",
           "theory binary scene": "scene: binary.toml: ",
           "theory run file as scene": "scene: good.h5: ",
           "plot no samples": "no_samples.h5: ",
           "mesh 100000^2": "scene: [domain] n: ",
           "sweep unwritable out": "[sweep] out ",
           "odd-stabilized auxetic, nonlinear": "scene: [model] lam/mu: ",
           "mesh lam + 8 C2 + mu < 0": "scene: [model] lam/mu: "}


def listing(root):
    return sorted(os.path.relpath(os.path.join(d, f), root)
                  for d, dirs, files in os.walk(root) for f in files + dirs)


@pytest.mark.parametrize("name", list(ROWS))
def test_bad_input(name, inputs, tmp_path, monkeypatch, capsys):
    argv, code, fragment = ROWS[name]
    for item in os.listdir(inputs):
        os.symlink(inputs / item, tmp_path / item)
    monkeypatch.chdir(tmp_path)
    before = listing(tmp_path)
    assert main(argv) == code
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("oddmem: "), err
    assert fragment in lines[0], lines[0]
    assert EXTRA_MESSAGE.get(name, "") in lines[0]
    # the message starts with its real subject (a file, a flag, "scene: <key>")
    assert lines[0].startswith("oddmem: " + SUBJECT.get(name, fragment.removeprefix(
        "oddmem: "))), lines[0]
    assert out == ""
    assert listing(tmp_path) == before, "the command left files behind"


def test_genuine_bugs_still_raise(monkeypatch):
    """main() maps OddmemError only: anything else is a bug and must not be hidden."""
    from compare import commands
    monkeypatch.setattr(commands, "theory", lambda args: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        main(["theory", "whatever.toml"])


# --- item 2: a partial file with samples may be fitted, and says so ---------------------
def test_interrupted_file_with_samples_is_fitted_with_a_note(tmp_path, capsys):
    path = stopped_run(tmp_path / "partial.h5", scene_text({"run.steps": 10 ** 6}), 3)
    assert main(["fit", str(path), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["partial"] is True and res["n_samples"] > 0
    assert any("partial (status 'interrupted'" in w for w in res["warnings"])


# --- item 4: the memory estimate counts what the solver allocates ------------------------
@pytest.mark.parametrize("method,n,rel", [("spectral", 96, (0.9, 1.25)),
                                          ("mesh", 64, (0.9, 1.35))])
def test_memory_estimate_matches_the_solver(method, n, rel):
    """tracemalloc's peak while the solver is built plus the driver's accumulators and one
    flush's full spectra (numpy allocations are traced) lies within `rel` of the estimate
    (the mesh's estimate adds its lattice-build peak to the persistent arrays:
    conservative). A solver of the same kind is built first so that numba's compilation
    is not counted."""
    from oddmem.solvers import build as make_solver
    module = __import__(f"{method}.solver", fromlist=["memory_estimate"])
    make_solver(SCENE.replace({"domain.n": [16, 16], "run.method": method}))
    scene = SCENE.replace({"domain.n": [n, n], "run.method": method})
    tracemalloc.start()
    try:
        solver = make_solver(scene)
        acc = [solver.new_accumulator() for _ in range(3)]
        full = [solver.full_spectra(acc[0], 1) for _ in range(2)]
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # the driver's full spectra are n x n, and the traced peak holds every array kept
    assert all(ff.shape == (n, n) and uu.shape == (n, n, 2, 2) for ff, uu in full)
    held = (sum(a.nbytes for d in acc for a in d.values())
            + sum(a.nbytes for pair in full for a in pair))
    assert peak >= held, (peak, held)
    ratio = module.memory_estimate(scene) / peak
    assert rel[0] <= ratio <= rel[1], ratio


def test_memory_check_refuses_what_does_not_fit():
    from oddmem.limits import check_memory
    scene = SCENE
    check_memory(scene, 10 ** 6, available=10 ** 7)
    with pytest.raises(SceneError, match=r"\[domain\] n: \[8, 8\] needs about 20 MB"):
        check_memory(scene, 2 * 10 ** 7, available=10 ** 7)


# --- item 6: where lam + mu <= 0 may still run ---------------------------------------------
def test_linear_equations_accept_an_odd_stabilized_auxetic_sheet():
    """u and f decouple in the linear equations: lam + mu < 0 stabilized by K_odd runs
    (tests/test_extremes.py runs it against the harmonic result); not with a barostat."""
    from oddmem.solvers import build as make_solver
    linear = {"spectral.nonlinear": False}
    solver = make_solver(SCENE.replace({"model.lam": -2.5, "model.K_odd": 0.78, **linear}))
    for _ in range(200):   # accepted, and its linear in-plane operator is stable
        solver.step()
    assert np.all(np.isfinite(solver.u)) and np.abs(solver.u).max() < 10.0
    with pytest.raises(SceneError, match="bulk modulus"):
        SCENE.replace({"model.lam": -1.0, **linear, "barostat": {"tau": 1.0}})


# --- item 8: fit flags exponents that end at their bounds ---------------------------------
def _synthetic(path, eta, seed, q_c=1.0):
    m = Moduli(20.0, 20.0, 1.0, 0.0, 0.0)
    ff, frame = sy.crossover_spectra(m, 32.0 ** 2, q_c=q_c, eta=eta, eta_u=0.4)
    return sy.write_synthetic_run(path, sy.scene_text(n=32), ff, frame, n_blocks=16,
                                  block_samples=10, seed=seed)


def test_fit_flags_a_parameter_at_its_bound(tmp_path, capsys):
    """Synthetic C_ff with eta = 1.9 beyond the fit's upper bound 1.5 (q_c = 20: the
    whole window is anomalous, so the default power-law fit sees the slope 1.9 too): eta
    ends there, at_bound in the JSON, a warning in JSON and text; eta = 0.8 is not
    flagged."""
    beyond = _synthetic(tmp_path / "beyond.h5", 1.9, 1, q_c=20.0)
    assert main(["fit", str(beyond), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["eta"]["at_bound"] is True and res["eta"]["bound"] == 1.5
    assert res["eta"]["value"] == pytest.approx(1.5, abs=1e-5)
    assert any(w.startswith("eta = 1.5 ends at its fit bound 1.5") for w in res["warnings"])
    assert main(["fit", str(beyond)]) == 0
    text = capsys.readouterr().out
    assert "** warning: eta = 1.5 ends at its fit bound" in text and "AT BOUND" in text
    inside = _synthetic(tmp_path / "inside.h5", 0.8, 2)
    assert main(["fit", str(inside), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["eta"]["at_bound"] is False
    assert not any("eta =" in w for w in res["warnings"])


# --- item 9: compare warns when the boxes differ ---------------------------------------------
def test_a_box_typed_to_six_decimals_is_the_mesh_box():
    """A spectral scene whose [domain] length is the mesh's ny sqrt(3)/2 to six decimals
    is in the mesh's box; a box 1e-5 longer is not."""
    mesh = [32.0, 36 * np.sqrt(3) / 2]
    assert boxes_match(mesh, [32.0, 31.176915])
    assert not boxes_match(mesh, [32.0, 31.176915 * (1 + 1e-5)])
    assert not boxes_match([16.0, 16.0], [32.0, 32.0])


def test_compare_warns_about_different_boxes(tmp_path, capsys):
    m = Moduli(20.0, 20.0, 1.0, 0.0, 0.0)
    paths = []
    for n in (16, 32):
        ff, frame = sy.crossover_spectra(m, float(n) ** 2, q_c=0.1, eta=0.8, eta_u=0.4)
        paths.append(str(sy.write_synthetic_run(tmp_path / f"b{n}.h5", sy.scene_text(n=n),
                                                ff, frame, n_blocks=8, block_samples=5,
                                                seed=n)))
    # the boxes differ, the spectra are the same: a verdict, agree (exit 0; compare's
    # false alarm is 1 %, on these fixed seeds it agrees)
    code = main(["compare", paths[0], paths[1], "--json"])
    rep = json.loads(capsys.readouterr().out)
    assert code == 0 and rep["agree"] is True, (code, rep["agree"])
    assert rep["box_match"] is False
    assert any("the boxes differ (A: 16 x 16, B: 32 x 32)" in w for w in rep["warnings"])
    assert main(["compare", paths[0], paths[1]]) == code
    assert "** warning: the boxes differ" in capsys.readouterr().out
    assert main(["compare", paths[0], paths[0], "--json"]) == 0   # a run agrees with itself
    rep = json.loads(capsys.readouterr().out)
    assert rep["box_match"] is True and not any("boxes" in w for w in rep["warnings"])
