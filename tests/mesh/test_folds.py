"""Folds of the phantom dihedral sheet at kappa/kT ~ 1 are counted and reported
and the run goes on (mesh.folds, docs/validation/mesh_folds.md); a fold that persists
is still exit 3."""
import h5py
import numpy as np
import pytest

from mesh.folds import FOLD_COS, FOLD_PERSIST_CHECKS, FOLD_PERSIST_TIME, FoldCounter
from mesh.solver import MeshSolver
from oddmem.cli import main

from .conftest import mesh_scene

# folds fast on 16 x 16 (kappa/kT = 0.5): measured with benchmarks/mesh_folds.py, seed 1,
# 11 fold events in 50 time units, each open again within ~0.02 time units
FOLDING = dict(n=(16, 16), lam=10.0, mu=10.0, kappa=0.5, C2=2.88, kT=1.0, dt=0.004,
               steps=12500, equilibrate=0, sample_every=50, block_samples=10,
               barostat=(0.0, 1.0), check_every=5)


def folded_sheet(scene_of):
    """An 8 x 8 flat sheet with one vertex pulled across its neighbour: a folded pair."""
    s = MeshSolver(scene_of(n=(8, 8), dt=0.01))
    s.pos[s.lat.faces[18, 2], :2] = s.pos[9, :2] + [0.5, -0.8]
    return s


def test_thermal_folds_are_counted_and_the_run_goes_on(tmp_path, capsys):
    """The trajectory folds and unfolds many times (a check that stopped at the first fold
    with exit 3 would fail here); it runs to the end, the run file counts the events and
    the summary line reports them."""
    scene = tmp_path / "fold.toml"
    scene.write_text(mesh_scene(**FOLDING))
    out = tmp_path / "fold.h5"
    rc = main(["run", str(scene), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 0, err
    with h5py.File(out) as f:
        assert f.attrs["status"] == "done"
        events, folded = int(f["mesh/fold_events"][()]), int(f["mesh/fold_checks"][()])
        checks = int(f["mesh/checks"][()])
        assert f["mesh/min_dihedral_cos"][()] < FOLD_COS
        assert np.isfinite(f["spectra/ff"][...]).all()
    # every check_every = 5 steps (the driver's first-step test is off that grid; the
    # block-end tests fall on it and count once)
    assert checks == FOLDING["steps"] // FOLDING["check_every"]
    assert 2 <= events <= folded < 0.05 * checks  # folds are rare and open again
    assert f"{events} thermal fold events" in err, err


def test_fold_counts_resume_exactly(tmp_path):
    """The counts are part of the checkpoint: a run resumed half way records the same
    counts as the uninterrupted one (the trajectory is bitwise the same)."""
    scene = tmp_path / "fold.toml"
    scene.write_text(mesh_scene(**dict(FOLDING, steps=5000)))
    full, part = tmp_path / "full.h5", tmp_path / "part.h5"
    assert main(["run", str(scene), "--out", str(full), "--quiet"]) == 0
    assert main(["run", str(scene), "--out", str(part), "--quiet", "--steps", "2500"]) == 0
    assert main(["run", str(scene), "--out", str(part), "--quiet", "--resume"]) == 0
    with h5py.File(full) as a, h5py.File(part) as b:
        for name in ("checks", "fold_checks", "fold_events", "min_dihedral_cos"):
            assert a["mesh/" + name][()] == b["mesh/" + name][()], name
        assert a["mesh/fold_events"][()] > 0


def test_a_fold_fails_only_when_it_persists(scene_of):
    """A folded pair that stays folded for FOLD_PERSIST_TIME over at least
    FOLD_PERSIST_CHECKS checks is an inverted / crumpled sheet: check() names the faces.
    (The configuration is held fixed and only the step counter moves.)"""
    s = folded_sheet(scene_of)
    assert s.check() is None and s.folds.fold_events == 1
    assert s.check() is None and s.folds.checks == 1  # the same step counts once
    every = s.scene.run.check_every
    per_check = every * int(np.ceil(FOLD_PERSIST_TIME / s.dt / (FOLD_PERSIST_CHECKS - 1)
                                    / every))
    for k in range(FOLD_PERSIST_CHECKS - 1):
        s.step_count += per_check
        message = s.check()
        if k < FOLD_PERSIST_CHECKS - 2:
            assert message is None
    assert message and "folded onto face" in message and "crumpled" in message
    assert s.folds.fold_events == 1 and s.folds.fold_checks == FOLD_PERSIST_CHECKS
    s.step_count += 1
    assert s.check() is None  # off the check_every grid: not a counted test


def test_fold_counter_rules():
    c = FoldCounter(dt=0.1)
    assert c.record(1, 0.5, (0, 1)) is None          # no fold
    assert c.record(2, -0.95, (0, 1)) is None         # fold starts: event 1
    assert c.record(3, -0.99, (0, 1)) is None
    assert c.record(4, 0.0, (0, 1)) is None           # open again
    assert c.record(5, -0.91, (2, 3)) is None         # event 2
    assert (c.checks, c.fold_checks, c.fold_events) == (5, 3, 2)
    assert c.min_cos == pytest.approx(-0.99)
    # persistence: 3 checks but only 0.2 time units: counted, no failure
    c2 = FoldCounter(dt=0.1)
    for step in (1, 2, 3):
        assert c2.record(step, -0.95, (0, 1)) is None
    assert c2.record(12, -0.95, (0, 1)) is not None   # 11 steps = 1.1 time units
    # a long interval between two checks is not persistence (only 2 checks)
    c3 = FoldCounter(dt=0.1)
    assert c3.record(1, -0.95, (0, 1)) is None
    assert c3.record(100, -0.95, (0, 1)) is None
    c4 = FoldCounter(dt=0.1, every=10)
    assert c4.record(5, -0.95, (0, 1)) is None and c4.checks == 0  # off the grid
    assert c4.record(10, -0.95, (0, 1)) is None and c4.checks == 1
    restored = FoldCounter(dt=0.1)
    restored.set_state(c.state())
    assert restored.state() == c.state()
    restored.set_state({})  # a checkpoint from before folds were counted: unchanged
    assert restored.state() == c.state()
