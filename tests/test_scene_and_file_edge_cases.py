"""What a hostile (or just unlucky) user meets: the scene a run file stores
after overrides and resumes, the sweep index of unfinished points and of fits pinned at
a bound, the block group as netCDF, the Python API's argument checks, messages about
files that are not run files, and the pre-run warning for large odd moduli of the same
sign (plus a scene saved with a byte-order mark)."""
from __future__ import annotations

import csv
import json
import math
import os

import h5py
import numpy as np
import pytest

import oddmem
from oddmem import sweep as sw
from oddmem.cli import main
from oddmem.errors import InputError, RunFileError
from oddmem.limits import dt_warning
from oddmem.scene import Scene, SceneError, parse_scene
from tests.scenes import BASE
from tests.test_run_files import flip_byte

SMALL = BASE.replace({"run.steps": 40, "run.check_every": 20})
COMMENTED = "# my membrane: keep this note\n" + SMALL.to_toml().replace(
    "[run]\n", "[run]  # the run table\n")


def stored(path):
    with h5py.File(path, "r") as f:
        return str(f.attrs["scene"]), int(f.attrs["steps_done"])


# --- the scene a run file stores ------------------------------------------------------
def test_override_keeps_the_file_text_and_comments_and_names_the_override(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(COMMENTED)
    out = tmp_path / "run.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet", "--seed", "9",
                 "--steps", "60"]) == 0
    text, done = stored(out)
    assert text.startswith(COMMENTED.splitlines()[0])          # the file's own text
    assert "[run]  # the run table" in text                    # its comments kept
    assert "command-line overrides" in text and "seed = 9" in text
    assert parse_scene(text) == SMALL.replace({"run.seed": 9, "run.steps": 60})
    assert done == SMALL.run.equilibrate + 60


def test_override_of_a_scene_without_a_run_table_header_still_reproduces_the_run():
    inline = Scene.from_toml('model = {lam = 1.0, mu = 1.0, kappa = 1.0}\nnoise = {kT = 0.1}'
                             '\ndomain = {n = [8, 8]}\nrun = {dt = 0.02, steps = 4}\n')
    over = inline.with_run(steps=9)
    assert parse_scene(over.text) == inline.replace({"run.steps": 9})
    assert "# run = {dt = 0.02, steps = 4}" in over.text     # the original, as a comment
    assert "command-line overrides of [run]: steps = 9 (the file: 4)" in over.text
    assert inline.with_run(steps=4, seed=None) is inline     # no change, same text


def test_resume_with_more_steps_stores_the_new_target(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(COMMENTED)
    out = tmp_path / "run.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    assert parse_scene(stored(out)[0]).run.steps == 40
    assert main(["run", str(scene), "--out", str(out), "--quiet", "--resume",
                 "--steps", "80"]) == 0
    text, done = stored(out)
    assert done == SMALL.run.equilibrate + 80
    assert parse_scene(text).run.steps == 80, "the file's scene still has the old target"
    assert text.startswith("# my membrane")
    with h5py.File(out) as f:
        assert json.loads(f.attrs["events"])[-1]["steps"] == 80
    # a resume with the same values keeps the file's text as it is
    assert main(["run", str(scene), "--out", str(out), "--quiet", "--resume",
                 "--steps", "80"]) == 0
    assert stored(out)[0] == text


# --- the sweep index ---------------------------------------------------------------------
def _sweep_file(root, extra=""):
    (root / "base.toml").write_text(BASE.replace({"run.steps": 4000, "run.check_every": 20})
                                    .to_toml())
    path = root / "sweep.toml"
    path.write_text('[sweep]\nbase = "base.toml"\nname = "t"\nthreads = 1\n' + extra
                    + '[[point]]\n"noise.kT" = 0.1\n')
    return path


def test_an_interrupted_point_shows_the_steps_and_time_its_file_holds(tmp_path):
    point = sw.load_sweep(_sweep_file(tmp_path)).points[0]
    checks = iter(range(10 ** 6))
    row = sw.run_point(point, should_stop=lambda: next(checks) >= 5)
    assert row["status"] == "interrupted"
    with h5py.File(point.path) as f:
        done, wall = int(f.attrs["steps_done"]), float(f.attrs["wall_seconds"])
    assert done > 0 and row["steps"] == done and row["wall_s"] == round(wall, 3) > 0
    # before it runs again, the index lists it as pending with the same progress
    rows, todo = sw.existing_rows(sw.load_sweep(tmp_path / "sweep.toml"))
    assert todo and rows[0]["status"] == "pending" and rows[0]["steps"] == done


def test_fit_rows_flag_values_at_a_fit_bound(tmp_path, monkeypatch):
    from compare import reports
    pinned = {k: {"value": 1.4999999999999998, "error": 3.6e-15, "at_bound": k == "eta"}
              for k in sw.FIT_KEYS}
    pinned["relaxation_times"] = {"value": 50.0}
    monkeypatch.setattr(reports, "fit_report", lambda path: (None, pinned))
    fit = sw.fit_summary("any.h5")
    assert fit["eta"]["at_bound"] is True and fit["eta_u"]["at_bound"] is False
    point = sw.load_sweep(_sweep_file(tmp_path, "fit = true\n")).points[0]
    row = dict(sw.index_row(point, "done", 0), fit=fit)
    (line,) = csv.DictReader(sw.csv_text([row], ["noise.kT"], True).splitlines())
    assert line["eta_at_bound"] == "True" and line["eta_u_at_bound"] == "False"


# --- the block group as netCDF ---------------------------------------------------------
@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("hostile") / "small.h5"
    oddmem.run(SMALL, path, progress=False)
    return path


def test_the_block_group_opens_as_netcdf_with_a_block_axis(small_run):
    import xarray as xr
    ds = xr.open_dataset(small_run, group="spectra/blocks", engine="h5netcdf",
                         phony_dims="access")
    n = SMALL.run.steps // SMALL.run.sample_every // SMALL.run.block_samples
    assert ds["ff"].dims == ("block", "qy", "qx")
    assert ds["uu"].dims == ("block", "qy", "qx", "i", "j")
    assert ds["pressure"].dims == ("block",)
    assert np.array_equal(ds["block"].values, np.arange(n))
    ds.close()


# --- the Python API's arguments -----------------------------------------------------------
def test_from_toml_refuses_a_file_descriptor_and_reads_bytes_as_text(tmp_path):
    fd = os.open(tmp_path / "x", os.O_WRONLY | os.O_CREAT)
    try:
        with pytest.raises(TypeError, match="int"):
            Scene.from_toml(fd)
        os.fstat(fd)  # still open: not read, not closed
    finally:
        os.close(fd)
    assert Scene.from_toml(SMALL.to_toml().encode()) == SMALL
    with pytest.raises(SceneError, match="TOML text: not a TOML scene file: not UTF-8"):
        Scene.from_toml(b"\xff\xfe")


def test_replace_takes_numpy_scalars_and_arrays():
    scene = BASE.replace({"run.steps": np.int64(100), "noise.kT": np.float32(0.5),
                          "domain.n": np.array([16, 12]), "domain.length": np.arange(1, 3)})
    assert scene.run.steps == 100 and type(scene.run.steps) is int
    assert scene.noise.kT == 0.5 and scene.domain.n == (16, 12)
    assert scene.domain.length == (1.0, 2.0)
    assert parse_scene(scene.to_toml()) == scene


def test_compare_confidence_must_lie_strictly_between_0_and_1(small_run):
    for bad in (1.5, 0, 0.0, 1, -0.1, math.nan, "0.9", True):
        with pytest.raises(InputError, match="confidence: must be a number between 0 and 1"):
            oddmem.compare(small_run, small_run, confidence=bad)


def test_fit_window_must_be_two_numbers(small_run):
    for bad in (0.5, "0.1 1.0", (0.1,), (0.1, 0.5, 1.0), ("a", 1.0)):
        with pytest.raises(InputError, match=r"window: must be \(q_min, q_max\)"):
            oddmem.fit(small_run, window=bad)


# --- files that are not run files -----------------------------------------------------
def _foreign(tmp_path):
    plain = tmp_path / "foreign.h5"
    with h5py.File(plain, "w") as f:
        f["data"] = np.arange(3)
    garbage = tmp_path / "garbage.h5"
    with h5py.File(garbage, "w") as f:
        f.create_group("spectra")
        f.attrs["scene"] = "[garbage]\nx = 1\n"
    return plain, garbage


HDF5_INTERNALS = ("Unable to", "errno", "addr", "time =", "synchronously", "H5")


@pytest.mark.parametrize("command", ["fit", "plot", "compare", "export", "open_run"])
def test_files_that_are_not_run_files_are_named_in_plain_words(command, tmp_path, capsys):
    plain, garbage = _foreign(tmp_path)
    (tmp_path / "folder.h5").mkdir()
    cases = {plain: "oddmem run file (no /spectra group", garbage: "not an oddmem run file",
             tmp_path / "missing.h5": "no such file", tmp_path / "folder.h5": "is a folder"}
    for path, words in cases.items():
        if command == "open_run":
            with pytest.raises(InputError) as err:
                oddmem.open_run(path)
            message = str(err.value)
        else:
            argv = {"fit": ["fit", path], "plot": ["plot", path, "-o", tmp_path / "p.png"],
                    "compare": ["compare", path, path],
                    "export": ["export", path, tmp_path / "o.pvd"]}[command]
            assert main([str(a) for a in argv]) == 2
            message = capsys.readouterr().err.strip()
        assert words in message and str(path) in message, message
        assert not any(x in message for x in HDF5_INTERNALS), message
        assert "unknown section" not in message, message


@pytest.mark.parametrize("dataset", ["spectra/ff", "spectra/blocks/ff"])
@pytest.mark.parametrize("command", ["open_run", "fit", "plot", "compare"])
def test_every_reader_refuses_a_run_file_with_a_flipped_byte_naming_the_dataset(
        small_run, command, dataset, tmp_path, capsys):
    """One reader, always verified: oddmem.open_run raises RunFileError and fit, plot and
    compare exit 2 (a damaged file, docs/cli.md), each naming the file and the dataset
    whose checksum does not match."""
    damaged = tmp_path / "damaged.h5"
    damaged.write_bytes(small_run.read_bytes())
    flip_byte(damaged, dataset)
    if command == "open_run":
        with pytest.raises(RunFileError) as err:
            oddmem.open_run(damaged)
        message = str(err.value)
    else:
        argv = {"fit": ["fit", damaged], "plot": ["plot", damaged, "-o", tmp_path / "p.png"],
                "compare": ["compare", small_run, damaged]}[command]
        assert main([str(a) for a in argv]) == 2
        message = capsys.readouterr().err.strip()
        assert message.startswith("oddmem: ") and "\n" not in message, message
    assert f"{damaged}: {dataset}: checksum mismatch" in message, message
    assert not (tmp_path / "p.png").exists()


# --- the pre-run warning for large odd moduli of the same sign ----------------------------
def test_large_odd_moduli_of_the_same_sign_warn_and_exit_3(tmp_path, capsys):
    default = Scene.default()
    assert dt_warning(default) is None
    odd = default.replace({"model.K_odd": 1e6, "run.steps": 2000, "run.equilibrate": 0,
                           "run.sample_every": 10, "run.block_samples": 10})
    warning = dt_warning(odd)
    assert warning is not None and "expect" in warning and "exit 3" in warning
    (tmp_path / "odd.toml").write_text(odd.to_toml())
    assert main(["run", str(tmp_path / "odd.toml"), "--out", str(tmp_path / "odd.h5"),
                 "--quiet"]) == 3
    assert "expect a blow-up (exit 3)" in capsys.readouterr().err


# the default scene (lam = mu = 20, kappa = 2, kT = 1, h = 2) with K_odd = 1000, A_odd = 5:
# measured, 4.5e-3 ran and 5e-3 blew up at the first check; the rule's limit is 4.8e-3
@pytest.mark.parametrize("dt, verdict, code", [(0.004, None, 0), (0.01, "expect", 3)])
def test_the_unrelaxed_odd_stress_limit_matches_the_measured_one(dt, verdict, code,
                                                                 tmp_path, capsys):
    scene = Scene.default().replace({"model.K_odd": 1000.0, "run.dt": dt, "run.steps":
                                     round(4.0 / dt), "run.equilibrate": 0,
                                     "run.sample_every": 10, "run.block_samples": 10})
    warning = dt_warning(scene)
    assert (warning is None) if verdict is None else (verdict in warning), warning
    (tmp_path / "s.toml").write_text(scene.to_toml())
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "s.h5"),
                 "--quiet"]) == code, capsys.readouterr().err


def test_a_scene_saved_with_a_byte_order_mark_reads(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + SMALL.to_toml().encode())
    assert Scene.from_toml(path) == SMALL
    assert parse_scene("\ufeff" + SMALL.to_toml()) == SMALL
    assert not oddmem.Scene.from_toml(path).text.startswith("\ufeff")
    assert main(["theory", str(path), "--json"]) == 0
