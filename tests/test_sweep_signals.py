"""SIGTERM/SIGINT end any sweep within seconds with its points checkpointed
(exit 143/130, the index says interrupted or pending, a rerun resumes them), whatever
phase the sweep is in: a running point in this process (`--workers 0`), the set-up of a
point, or the start of the embedded Dask cluster. (A running point on a cluster:
tests/test_sweep.py::test_sigterm_stops_a_cluster_sweep_cleanly_and_a_rerun_finishes_it.)
Bad `--workers` / `--scheduler` / `out`: tests/test_bad_inputs.py.

Each test starts `python -m oddmem.cli sweep` as a subprocess, waits for a given line on
its stderr (or for the first point's file), sends the signal and requires the exit within
STOP_SECONDS.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import h5py
import pytest


from .scenes import SMALL_RUN

SCENE = SMALL_RUN.replace({"run.steps": 1})
SWEEP = '[sweep]\nbase = "base.toml"\nname = "s"\nthreads = 1\n[grid]\n"noise.kT" = [0.1, 0.2]\n'
STOP_SECONDS = 30.0   # from the signal to the exit (measured: 1-3 s serial, ~5 s cluster)
pytestmark = pytest.mark.timeout(240)


def make_sweep(root, steps=10 ** 7):
    (root / "base.toml").write_text(SCENE.replace({"run.steps": steps}).to_toml())
    (root / "sweep.toml").write_text(SWEEP)
    return root / "sweep.toml"


def start(path, *flags):
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-m", "oddmem.cli", "sweep", str(path), *flags],
                            stderr=subprocess.PIPE, text=True, env=env)


def wait_for_line(proc, fragment, timeout=120):
    """Read proc's stderr until a line containing fragment; returns what was read."""
    seen, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        seen.append(line)
        if fragment in line:
            return seen
    raise AssertionError(f"no line with {fragment!r} in: {''.join(seen)}")


def wait_for_file(path, timeout=120):
    deadline = time.monotonic() + timeout
    while not os.path.exists(path) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert os.path.exists(path), path


def stop(proc, sig):
    """Send sig; (exit code, rest of stderr, seconds to the exit)."""
    t0 = time.monotonic()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=STOP_SECONDS + 60)
    return proc.returncode, err, time.monotonic() - t0


def statuses(root):
    doc = json.loads((root / "s" / "s-index.json").read_text())
    return [p["status"] for p in doc["points"]]


def finish_with_fewer_steps(root, path):
    """Rerun with fewer steps than already done: the interrupted points resume and end."""
    (root / "base.toml").write_text(SCENE.to_toml())  # steps = 1
    rerun = subprocess.run([sys.executable, "-m", "oddmem.cli", "sweep", str(path),
                            "--workers", "0"], capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    assert statuses(root) == ["done", "done"]


def test_sigterm_stops_a_serial_sweep_running_a_point(tmp_path):
    path = make_sweep(tmp_path)
    proc = start(path, "--workers", "0")
    first = tmp_path / "s" / "s-0000.h5"
    wait_for_file(first)
    time.sleep(1.0)  # let it pass a few checks
    code, err, seconds = stop(proc, signal.SIGTERM)
    assert code == 143, err
    assert seconds < STOP_SECONDS
    assert "rerun" in err
    assert statuses(tmp_path) == ["interrupted", "pending"]
    with h5py.File(first) as f:
        assert f.attrs["status"] == "interrupted" and f.attrs["steps_done"] > 0
    finish_with_fewer_steps(tmp_path, path)


def test_sigint_during_point_set_up_stops_it_at_its_first_check(tmp_path):
    """The signal lands while the point's solver is built (before the driver installs its
    own handler): the sweep's handler keeps it and the point stops at its first check."""
    path = make_sweep(tmp_path)
    proc = start(path, "--workers", "0")
    wait_for_line(proc, "to run")
    code, err, seconds = stop(proc, signal.SIGINT)
    assert code == 130, err
    assert seconds < STOP_SECONDS
    assert statuses(tmp_path)[1] == "pending"
    assert statuses(tmp_path)[0] in ("interrupted", "pending")
    finish_with_fewer_steps(tmp_path, path)


def test_sigterm_during_cluster_start_up(tmp_path):
    path = make_sweep(tmp_path)
    proc = start(path, "--workers", "1")
    wait_for_line(proc, "to run")
    code, err, seconds = stop(proc, signal.SIGTERM)
    assert code == 143, err
    assert seconds < STOP_SECONDS
    assert set(statuses(tmp_path)) <= {"pending", "interrupted"}
    finish_with_fewer_steps(tmp_path, path)
