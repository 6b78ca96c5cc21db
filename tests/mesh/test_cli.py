"""The mesh through the command line: resume bitwise, bad scenes, blow-up exit code 3, export."""
import h5py
import numpy as np
import pytest

from oddmem.cli import main

from ..scenes import bad_file_text, mesh_variant


def write(tmp_path, name, **kw):
    p = tmp_path / name
    p.write_text(mesh_variant(**kw).to_toml())
    return str(p)


RUN = dict(n=(8, 8), lam=1.0, mu=1.0, K_odd=0.3, C2=0.2, kT=0.02, dt=0.01, steps=400,
           equilibrate=100, sample_every=10, block_samples=5, barostat=(0.0, 2.0),
           threads=2, check_every=50)


def read(path):
    with h5py.File(path, "r") as f:
        return (f["spectra/ff"][...], f["spectra/uu"][...], f["spectra/blocks/uu"][...],
                f["checkpoint/positions"][...], f["checkpoint/noise"][...])


def test_run_and_resume_bitwise(tmp_path):
    scene = write(tmp_path, "s.toml", **RUN)
    full, part = str(tmp_path / "full.h5"), str(tmp_path / "part.h5")
    assert main(["run", scene, "--out", full, "--quiet"]) == 0
    assert main(["run", scene, "--out", part, "--quiet", "--steps", "200"]) == 0
    assert main(["run", scene, "--out", part, "--quiet", "--resume"]) == 0
    for a, b in zip(read(full), read(part)):
        assert np.array_equal(a, b)
    with h5py.File(full) as f:
        assert f["spectra"].attrs["n_samples"] == 40
        assert f["spectra/ff"].shape == (8, 8) and f["spectra/uu"].shape == (8, 8, 2, 2)


@pytest.mark.parametrize("bad, key", [
    ({"domain.n": [8, 7]}, "[domain] n"),
    ({"model.lam": -5.0}, "[model]"),
    ({"model.codim": 2}, "codim"),
    # a mesh's box is its lattice's: 8 x 4 sqrt(3) here
    ({"domain.length": [8.0, 8.0]}, "[domain] length")])
def test_bad_scenes_exit_2(tmp_path, capsys, bad, key):
    text = bad_file_text(mesh_variant(**RUN), bad)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "bad.h5"
    assert main(["run", str(p), "--out", str(out), "--quiet"]) == 2
    assert key in capsys.readouterr().err
    assert not out.exists()


def test_dt_above_linear_stability_limit_exits_2(tmp_path, capsys):
    scene = write(tmp_path, "fast.toml", **dict(RUN, dt=0.06))  # limit 0.0481 (bending)
    out = tmp_path / "fast.h5"
    assert main(["run", scene, "--out", str(out), "--quiet"]) == 2
    assert "[run] dt" in capsys.readouterr().err and not out.exists()


def test_blow_up_exits_3_and_keeps_last_good_state(tmp_path, capsys):
    """The file after exit 3: status failed, its checkpoint verifies (sha256), it is from
    a commit before the failure step (every 100 steps here), and restored into a solver
    it is a sound sheet (finite, no degenerate or folded face) whose spectra are finite."""
    import re

    from mesh.solver import MeshSolver
    from oddmem import store
    from oddmem.scene import load_scene
    # a soft sheet too hot for its moduli (kT / (mu a^2) = 0.8): it folds after several
    # commits (measured: step 750; at kT = 2 it fails at the first check, step 50)
    scene = write(tmp_path, "hot.toml", **dict(RUN, dt=0.01, steps=4000, kT=0.8,
                                                changes={"run.checkpoint_steps": 100}))
    out = str(tmp_path / "hot.h5")
    assert main(["run", scene, "--out", out, "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "numerical failure at step" in err and ("face" in err or "vertex" in err)
    failed_at = int(re.search(r"numerical failure at step (\d+)", err).group(1))
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "failed"
        for name in ("spectra/ff", "spectra/uu", "spectra/blocks/ff", "spectra/blocks/uu"):
            assert np.all(np.isfinite(f[name][...])), name
    ck = store.read_verified_checkpoint(out)
    step = int(ck["attrs"]["step"])
    assert 0 < step < failed_at and step % 100 == 0, (step, failed_at)
    solver = MeshSolver(load_scene(scene))
    solver.set_state(ck["arrays"], ck["attrs"])
    assert np.all(np.isfinite(solver.pos)) and solver.check() is None


def test_snapshots_export_to_a_paraview_time_series(tmp_path, monkeypatch):
    """`oddmem export`: every snapshot is a frame whose
    points are the vertex positions, written next to OUT only."""
    monkeypatch.chdir(tmp_path)
    scene = write(tmp_path, "snap.toml", **dict(RUN, changes={"run.snapshot_every": 100}))
    out = str(tmp_path / "snap.h5")
    assert main(["run", scene, "--out", out, "--quiet"]) == 0
    import meshio
    assert main(["export", out, "snap.pvd"]) == 0
    with h5py.File(out) as f:
        positions = f["snapshots/positions"][...]
    assert len(positions) == 4
    for i in range(4):
        frame = meshio.read(tmp_path / f"snap-{i:06d}.vtu")
        assert frame.points.shape == (64, 3) and len(frame.cells[0].data) > 0
        assert np.array_equal(frame.points, positions[i])
        assert frame.point_data["z"].shape == (64,)


def test_mesh_box_can_be_stated_and_copied_to_a_spectral_scene(tmp_path):
    """[domain] length equal to the lattice's box is accepted (and runs), and the same
    text run by the spectral method gets that box (used for cross-method comparisons)."""
    mesh = mesh_variant(**dict(RUN, n=(12, 8), steps=20, equilibrate=0),
                        changes={"domain.length": [12.0, 4 * 3 ** 0.5]})
    spectral = mesh.replace({"run.method": "spectral"})
    text = mesh.to_toml()
    assert mesh.box_lengths == spectral.box_lengths == (12.0, 4 * 3 ** 0.5)
    assert spectral.grid_spacing == (1.0, 3 ** 0.5 / 2)
    p = tmp_path / "boxed.toml"
    p.write_text(text)
    assert main(["run", str(p), "--out", str(tmp_path / "boxed.h5"), "--quiet"]) == 0
