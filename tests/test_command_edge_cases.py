"""What a hostile (or unlucky) user gives the commands and what must come back: a
T = 0 run to fit, plot or compare; a run file reached through a symbolic link; an
output figure named like an input run file; runs of different physics to compare; a
run of one block to fit; a snapshot interval longer than the run.

Every refusal is exit 2 with one line `oddmem: <subject>: <what is wrong>` and leaves
no new file. The run files are tiny real spectral runs (8 x 8, 40 steps).
"""
from __future__ import annotations

import json
import os
import shutil

import h5py
import numpy as np
import pytest

from oddmem.cli import main
from oddmem.driver import run as drive
from oddmem.solvers import build as make_solver
from oddmem.store import RunLocked, run_lock, store_checksums

from .scenes import SMALL_RUN

# 40 steps sampled every step, blocks of 5: 8 blocks
SHORT = SMALL_RUN.replace({"run.steps": 40, "run.check_every": 10})


def make_run(path, changes=None):
    scene = SHORT.replace(changes or {})
    drive(make_solver(scene), scene, str(path), progress=False)
    return str(path)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    return {"cold": make_run(d / "cold.h5", {"noise.kT": 0.0}),
            "warm": make_run(d / "warm.h5"),
            "stiffer": make_run(d / "stiffer.h5", {"model.lam": 3.0}),
            "hotter": make_run(d / "hotter.h5", {"noise.kT": 0.2}),
            "one_block": make_run(d / "one_block.h5", {"run.block_samples": 40})}


def refused(argv, capsys, folder=None):
    """Run argv; assert exit 2, one line on stderr, nothing on stdout and (folder)
    nothing new in folder; return the line."""
    before = sorted(os.listdir(folder)) if folder else None
    code = main(argv)
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, (code, out, err)
    assert len(lines) == 1 and lines[0].startswith("oddmem: "), err
    assert out == ""
    if folder:
        assert sorted(os.listdir(folder)) == before, "the command left files behind"
    return lines[0]


# --- T = 0 runs hold no thermal spectra --------------------------------------------------
@pytest.mark.parametrize("command", ["fit", "plot"])
def test_fit_and_plot_of_a_zero_temperature_run_are_refused(runs, command, tmp_path,
                                                            capsys):
    """A kT = 0 run's spectra are not fluctuations: fit divided by kT (a traceback)."""
    argv = [command, runs["cold"]] + (["-o", str(tmp_path / "c.png")]
                                      if command == "plot" else [])
    line = refused(argv, capsys, tmp_path)
    assert runs["cold"] in line and "kT = 0" in line and "no thermal spectra" in line


def test_compare_of_a_zero_temperature_run_is_refused(runs, capsys):
    """Not "DISAGREE (m = 0 tests)", exit 1: nothing can be compared."""
    line = refused(["compare", runs["cold"], runs["cold"]], capsys)
    assert "kT = 0" in line and "no thermal spectra" in line


# --- a run file reached through a symbolic link -----------------------------------------
@pytest.fixture
def linked(runs, tmp_path, monkeypatch):
    """(scene file, real run file, link to it in another folder)."""
    monkeypatch.setenv("ODDMEM_CACHE", str(tmp_path / "cache"))
    (tmp_path / "store").mkdir()
    (tmp_path / "work").mkdir()
    real = tmp_path / "store" / "real.h5"
    shutil.copyfile(runs["warm"], real)
    link = tmp_path / "work" / "link.h5"
    link.symlink_to(real)
    scene = tmp_path / "short.toml"
    scene.write_text(SHORT.to_toml())
    return scene, real, link


def steps_done(path):
    with h5py.File(path) as f:
        return int(f.attrs["steps_done"])


def test_resume_through_a_link_continues_the_file_it_points_to(linked):
    """The link stays a link, the target holds the continued run (not a regular file
    written in the link's place with the target left behind)."""
    scene, real, link = linked
    assert main(["run", str(scene), "--out", str(link), "--resume", "--steps", "60",
                 "--quiet"]) == 0
    assert link.is_symlink() and os.path.samefile(link, real)
    assert steps_done(real) == SHORT.run.equilibrate + 60
    assert os.listdir(link.parent) == ["link.h5"]  # no lock, .prev or temporary there


def test_force_through_a_link_rewrites_the_file_it_points_to(linked):
    scene, real, link = linked
    with h5py.File(real, "r+") as f:
        f.attrs["marker"] = 1
    assert main(["run", str(scene), "--out", str(link), "--force", "--quiet"]) == 0
    assert link.is_symlink() and os.path.samefile(link, real)
    with h5py.File(real) as f:
        assert "marker" not in f.attrs and f.attrs["status"] == "done"


@pytest.mark.parametrize("flag", [[], ["--force"]])
def test_a_dangling_link_is_written_through(linked, flag):
    """A link to a missing file: the run creates the file the link names (docs/cli.md)."""
    scene, real, link = linked
    real.unlink()
    assert main(["run", str(scene), "--out", str(link), "--quiet", *flag]) == 0
    assert link.is_symlink() and real.is_file() and os.path.samefile(link, real)


def test_the_lock_covers_every_name_of_a_run_file(linked, capsys):
    """Two names of one file exclude each other: a writer holding the real name's lock
    refuses a resume through the link (and the other way round)."""
    scene, real, link = linked
    with run_lock(str(real)):
        line = refused(["run", str(scene), "--out", str(link), "--resume", "--quiet"],
                       capsys)
        assert "being written by another process" in line
    held = []

    def try_the_real_name():   # polled while a run through the link holds its lock
        try:
            with run_lock(str(real)):
                held.append(False)
        except RunLocked:
            held.append(True)
        return False
    scene_obj = SHORT.replace({"run.steps": 60})
    drive(make_solver(scene_obj), scene_obj, str(link), resume=True, progress=False,
          should_stop=try_the_real_name)
    assert held and all(held)


# --- an output figure must not be an input run file -------------------------------------
def test_plot_refuses_an_output_that_is_its_input(runs, tmp_path, capsys):
    run = tmp_path / "run.png"          # a run file with a figure's name
    shutil.copyfile(runs["warm"], run)
    before = run.read_bytes()
    other = tmp_path / "alias.png"
    other.symlink_to(run)
    for out in (run, other):
        line = refused(["plot", str(run), "-o", str(out)], capsys, tmp_path)
        assert line.startswith("oddmem: -o: ") and "would overwrite the input" in line
    assert run.read_bytes() == before


def test_compare_plot_refuses_an_output_that_is_an_input(runs, tmp_path, capsys):
    b = tmp_path / "b.png"
    shutil.copyfile(runs["warm"], b)
    before = b.read_bytes()
    line = refused(["compare", runs["warm"], str(b), "--plot", str(b)], capsys, tmp_path)
    assert line.startswith("oddmem: --plot: ") and "would overwrite the input" in line
    assert b.read_bytes() == before


# --- compare: different physics is unusable input ---------------------------------------
@pytest.mark.parametrize("other, key", [("stiffer", "lam"), ("hotter", "kT")])
def test_compare_of_runs_of_different_moduli_or_noise_is_refused(runs, other, key,
                                                                  tmp_path, capsys):
    """docs/cli.md: exit 2 for different moduli or noise (not 1, "DISAGREE"); with
    --plot no figure is written."""
    png = tmp_path / "cmp.png"
    line = refused(["compare", runs["warm"], runs[other], "--plot", str(png)], capsys,
                   tmp_path)
    assert runs["warm"] in line and runs[other] in line and f"{key}=" in line


# --- fit: one block gives no errors -----------------------------------------------------
def test_fit_of_a_run_with_one_block_is_refused(runs, capsys):
    """One block: no error bar, every exponent NaN. Refused as zero blocks are."""
    line = refused(["fit", runs["one_block"]], capsys)
    assert runs["one_block"] in line and "1 finished blocks" in line
    assert "at least 2 block" in line


def test_fit_says_why_the_zero_tension_check_was_not_made(runs, capsys, tmp_path):
    """A file whose /spectra/blocks/pressure holds values is not a file without block
    pressures: with one finite block pressure (the others NaN, as in a file resumed
    from before they were recorded) the line says so."""
    path = tmp_path / "one_pressure.h5"
    shutil.copyfile(runs["warm"], path)
    with h5py.File(path, "r+") as f:
        f["spectra/blocks/pressure"][1:] = np.nan
        store_checksums(f)
    assert main(["fit", str(path)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("zero tension:"))
    assert "no block pressures" not in line and "1 block pressure" in line, line
    assert main(["fit", str(path), "--json"]) == 0
    z = json.loads(capsys.readouterr().out)["zero_tension"]
    assert z["status"] == "not checked" and z["pressure_blocks"] == 1


# --- snapshot_every counts production steps ---------------------------------------------
def test_snapshot_every_counts_steps_not_samples(tmp_path):
    """sample_every = 5, snapshot_every = 10: a snapshot every 10 production steps
    (counting samples gave one every 50)."""
    scene = SHORT.replace({"run.equilibrate": 7, "run.sample_every": 5,
                           "run.block_samples": 2, "run.snapshot_every": 10})
    out = tmp_path / "snap.h5"
    drive(make_solver(scene), scene, str(out), progress=False)
    with h5py.File(out) as f:
        assert list(f["snapshots/step"][...]) == [17, 27, 37, 47]


def test_a_run_that_will_write_no_snapshot_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("ODDMEM_CACHE", str(tmp_path / "cache"))
    scene = tmp_path / "s.toml"
    scene.write_text(SHORT.replace({"run.snapshot_every": 500}).to_toml())
    assert main(["run", str(scene), "--out", str(tmp_path / "s.h5"), "--quiet"]) == 0
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if "snapshot_every" in x]
    assert len(lines) == 1 and lines[0].startswith("oddmem: [run] snapshot_every"), err
    assert "no snapshot" in lines[0] and "[run] steps = 40" in lines[0]
    with h5py.File(tmp_path / "s.h5") as f:
        assert "snapshots" not in f or not len(f["snapshots/step"])
