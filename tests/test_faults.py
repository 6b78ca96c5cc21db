"""Surviving faults: SIGKILL at a random moment then --resume is bitwise, SIGINT/SIGTERM
checkpoint and exit cleanly, a damaged file resumes from its previous commit, commits
are atomic, one writer per file, a blow-up keeps the last good checkpoint."""
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from oddmem import store
from oddmem.cli import main

from .scenes import SHEET
from .scenes import MESH as BASE_MESH

SPECTRAL = SHEET.replace({
    "model.K_odd": 2.0, "run.steps": 600, "run.equilibrate": 100, "run.sample_every": 10, "run.block_samples": 5, "run.check_every": 50,
    "run.checkpoint_steps": 50, "barostat": {"tau": 5.0}})

MESH = BASE_MESH.replace({
    "model.K_odd": 0.5, "noise.kT": 0.1, "run.steps": 600, "run.equilibrate": 50,
    "run.sample_every": 5, "run.block_samples": 4, "run.check_every": 50,
    "run.checkpoint_steps": 50, "run.seed": 3, "barostat": {"tau": 5.0}})

COMPARED = ("spectra/ff", "spectra/uu", "spectra/blocks/ff", "spectra/blocks/uu")
# the process's FFTW plan cache is a machine fact, not run state
NOT_STATE = ("fftw_wisdom",)


def scene_text(template=SPECTRAL, steps=600, every=50, changes=None):
    """`template` with `steps`, checkpoints every `every` steps and `changes`, as TOML."""
    return template.replace({"run.steps": steps, "run.checkpoint_steps": every,
                             **(changes or {})}).to_toml()


def write_scene(tmp_path, template=SPECTRAL, steps=600, every=50, name="scene.toml"):
    path = tmp_path / name
    path.write_text(scene_text(template, steps, every))
    return path


def assert_same_run(a_path, b_path):
    """Spectra, blocks, sample counts and the whole checkpoint state are bitwise equal."""
    with h5py.File(a_path) as a, h5py.File(b_path) as b:
        for name in COMPARED:
            assert np.array_equal(a[name][...], b[name][...]), name
        assert a["spectra"].attrs["n_samples"] == b["spectra"].attrs["n_samples"]
        ca, cb = a["checkpoint"], b["checkpoint"]
        assert sorted(ca) == sorted(cb)
        for name in ca:
            if name not in NOT_STATE:
                assert np.array_equal(ca[name][...], cb[name][...]), name
        for key in ca.attrs:
            if key != "sha256":
                assert ca.attrs[key] == cb.attrs[key], key
        assert a.attrs["steps_done"] == b.attrs["steps_done"]
        assert a.attrs["status"] == b.attrs["status"] == "done"


@pytest.fixture(autouse=True)
def private_wisdom_cache(tmp_path, monkeypatch):
    """FFTW wisdom shared by this test's processes only (same plans everywhere)."""
    monkeypatch.setenv("ODDMEM_CACHE", str(tmp_path / "cache"))


def cli(*args):
    return [sys.executable, "-m", "oddmem.cli", *map(str, args)]


def reference_run(scene, out, fresh_process=False):
    """An uninterrupted run; returns the wall seconds of its stepping loop. With
    fresh_process, in a new `oddmem run` process like the runs it is compared with
    (a long-lived test process may differ in the last bits; see docs/production.md)."""
    if fresh_process:
        subprocess.run(cli("run", scene, "--out", out, "--quiet"), check=True)
    else:
        assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    return float(h5py.File(out).attrs["wall_seconds"])


def kill_at_random_moment(scene, out, rng, run_seconds, attempts=4):
    """Start `oddmem run` in a subprocess and SIGKILL it at a random moment of its run
    (drawn from rng, after its file exists); on a loaded machine the run may finish
    first, then try again with a shorter delay. Returns the committed step count."""
    for attempt in range(attempts):
        proc = subprocess.Popen(cli("run", scene, "--out", out, "--quiet", "--force"),
                                stderr=subprocess.PIPE)
        deadline = time.monotonic() + 120
        while not os.path.exists(out) and proc.poll() is None and (
                time.monotonic() < deadline):
            time.sleep(0.005)
        time.sleep(rng.uniform(0.05, 0.7) * run_seconds * 0.5 ** attempt)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if proc.returncode == -signal.SIGKILL:
            return int(h5py.File(out).attrs["steps_done"])
        assert proc.returncode == 0, proc.stderr.read().decode()
    pytest.fail("the run always finished before the kill")


@pytest.mark.parametrize("template,kill_seed", [(SPECTRAL, 1), (SPECTRAL, 2), (MESH, 3)],
                         ids=["spectral-1", "spectral-2", "mesh"])
def test_sigkill_at_random_moment_then_resume_is_bitwise(tmp_path, template, kill_seed):
    steps = 3000 if template is SPECTRAL else 1500
    scene = write_scene(tmp_path, template, steps=steps, every=100)
    ref, killed = tmp_path / "ref.h5", tmp_path / "killed.h5"
    run_seconds = reference_run(scene, ref, fresh_process=True)
    rng = np.random.default_rng(kill_seed)
    committed = kill_at_random_moment(scene, killed, rng, run_seconds)
    with h5py.File(killed) as f:
        # killed mid-run: not finished, and what it committed is a consistent checkpoint
        # on the checkpoint grid (every 100 steps), not the whole run
        assert f.attrs["status"] == "running"
        assert 0 <= committed < steps, committed
        assert committed % 100 == 0, committed
        if committed:
            assert int(f["checkpoint"].attrs["step"]) == committed
    subprocess.run(cli("run", scene, "--out", killed, "--quiet", "--resume"), check=True)
    assert_same_run(ref, killed)
    assert not list(tmp_path.glob("killed.h5.tmp-*"))
    assert not (tmp_path / "killed.h5.prev").exists()  # dropped once the run is done
    with h5py.File(killed) as f:
        reasons = f["checkpoint_history"][:, -1]
        assert store.REASONS["resume"] in reasons
        assert "resume" in f.attrs["events"]


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_checkpoints_and_exits_cleanly_with_message(tmp_path, sig, code):
    scene = write_scene(tmp_path, steps=200000, every=0)
    out = tmp_path / "sig.h5"
    proc = subprocess.Popen(cli("run", scene, "--out", out, "--quiet"),
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not os.path.exists(out) and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.5)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert sig.name in err and "--resume" in err and "checkpoint written" in err
    with h5py.File(out) as f:
        assert f.attrs["status"] == "interrupted"
        step = int(f["checkpoint"].attrs["step"])
        assert step > 0 and f.attrs["steps_done"] == step
        assert f["checkpoint_history"][-1, -1] == store.REASONS["signal"]


def wait_for_commit(proc, out, step, timeout=120):
    """Wait until `oddmem run` (proc) has published a commit at or beyond `step`."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if os.path.exists(out):
            try:
                with h5py.File(out, "r") as f:
                    if int(f.attrs["steps_done"]) >= step:
                        return
            except (OSError, KeyError):  # between create and the first commit
                pass
        time.sleep(0.01)
    pytest.fail(f"no commit at step {step} before the run ended (rc {proc.poll()})")


def test_signal_then_resume_is_bitwise(tmp_path):
    """SIGTERM at a known point (after the commit at step 200 of 6000; the other 5800
    steps take seconds): the run must stop with 143 and resume bitwise. A handler that
    ignores SIGTERM runs to the end and fails here (it cannot skip)."""
    scene = write_scene(tmp_path, steps=6000, every=100)
    ref, out = tmp_path / "ref.h5", tmp_path / "int.h5"
    reference_run(scene, ref, fresh_process=True)
    proc = subprocess.Popen(cli("run", scene, "--out", out, "--quiet"),
                            stderr=subprocess.PIPE)
    wait_for_commit(proc, out, 200)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    assert proc.returncode == 143, (proc.returncode, proc.stderr.read().decode())
    with h5py.File(out) as f:
        assert f.attrs["status"] == "interrupted"
        assert 200 <= f.attrs["steps_done"] < 6000
    subprocess.run(cli("run", scene, "--out", out, "--quiet", "--resume"), check=True)
    assert_same_run(ref, out)


def commit_then_damage(tmp_path, out, damage):
    """A good previous commit (step 500) as FILE.prev and a damaged FILE."""
    part = write_scene(tmp_path, steps=400, every=100, name="part.toml")
    assert main(["run", str(part), "--out", str(out), "--quiet"]) == 0
    prev = str(out) + ".prev"
    os.replace(out, prev)
    damage(prev, out)


def torn(prev, out):
    """An HDF5 signature and nothing sensible after it (a write cut short)."""
    out.write_bytes(b"\x89HDF\r\n\x1a\n" + np.random.default_rng(0).bytes(2000))


def scribbled(prev, out):
    """The same commit with garbage written over its middle."""
    data = bytearray(open(prev, "rb").read())
    mid = len(data) // 3
    data[mid:mid + 4096] = np.random.default_rng(1).bytes(4096)
    out.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", [torn, scribbled])
def test_damaged_file_resumes_from_previous_commit(tmp_path, damage):
    scene = write_scene(tmp_path, steps=1000, every=100)
    ref, out = tmp_path / "ref.h5", tmp_path / "dmg.h5"
    reference_run(scene, ref)
    commit_then_damage(tmp_path, out, damage)
    assert main(["run", str(scene), "--out", str(out), "--quiet", "--resume"]) == 0
    assert_same_run(ref, out)


def test_unreadable_file_without_previous_commit_is_a_clear_error(tmp_path, capsys):
    scene = write_scene(tmp_path, steps=200, every=0)
    out = tmp_path / "bad.h5"
    out.write_bytes(os.urandom(1000))
    assert main(["run", str(scene), "--out", str(out), "--quiet", "--resume"]) == 2
    assert "no readable checkpoint" in capsys.readouterr().err


def test_failed_commit_leaves_the_file_at_the_previous_commit(tmp_path, monkeypatch):
    scene = write_scene(tmp_path, steps=300, every=50)
    out = tmp_path / "a.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    before = out.read_bytes()

    def crash(*args, **kwargs):
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(store.writer, "_write_checkpoint", crash)
    writer = store.RunWriter(out)
    with pytest.raises(OSError):
        writer.flush(0.0, 0.0, 0, [], {"arrays": {}, "attrs": {"step": 1}}, 0.0)
    assert out.read_bytes() == before
    assert not list(tmp_path.glob("a.h5.tmp-*"))


def test_checksum_detects_a_changed_checkpoint(tmp_path):
    scene = write_scene(tmp_path, steps=100, every=0)
    out = tmp_path / "a.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    with h5py.File(out, "a") as f:
        f["checkpoint/f"][0, 1, 1] += 1e-12
    with pytest.raises(store.RunFileDamaged, match="checksum"):
        store.read_verified_checkpoint(out)


def test_a_second_writer_of_the_same_file_is_refused(tmp_path, capsys):
    scene = write_scene(tmp_path, steps=100, every=0)
    out = tmp_path / "a.h5"
    with store.run_lock(out):
        assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
        assert "another process" in capsys.readouterr().err
        with pytest.raises(store.RunLocked):
            with store.run_lock(out):
                pass
    assert not (tmp_path / "a.h5.lock").exists()
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0


def test_blow_up_marks_the_file_failed_and_keeps_the_good_checkpoint(tmp_path):
    scene = tmp_path / "hot.toml"
    scene.write_text(scene_text(steps=600, every=0,
                                changes={"noise.kT": 50.0, "run.dt": 0.05}))
    out = tmp_path / "hot.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 3
    with h5py.File(out) as f:
        assert f.attrs["status"] == "failed" and "numerical failure" in f.attrs["message"]
        assert np.all(np.isfinite(f["checkpoint/f"][...]))
    store.read_verified_checkpoint(out)


def test_resume_of_a_file_killed_before_its_first_commit_starts_afresh(tmp_path, capsys):
    scene = write_scene(tmp_path, steps=300, every=100)
    ref, out = tmp_path / "ref.h5", tmp_path / "new.h5"
    reference_run(scene, ref)
    from oddmem.scene import load_scene
    from oddmem.solvers import build as make_solver
    sc = load_scene(scene)
    solver = make_solver(sc)
    store.RunWriter.create(out, sc, solver.qx, solver.qy, solver.area, 0.05, 1)
    assert main(["run", str(scene), "--out", str(out), "--quiet", "--resume"]) == 0
    assert "starting it afresh" in capsys.readouterr().err
    assert_same_run(ref, out)
