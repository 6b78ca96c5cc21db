"""`oddmem sweep`: the sweep format, serial == LocalCluster bitwise, reruns run only
missing or unfinished points, a killed worker's point is retried and resumes bitwise."""
import argparse
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import h5py
import numpy as np
import pytest

from oddmem import sweep as sw
from oddmem.cli import main
from oddmem.scene import parse_scene
from tests.scenes import inline_base
from tests.test_faults import SPECTRAL, assert_same_run, scene_text

SWEEP = """
[sweep]
base = "base.toml"
name = "t"
threads = 1
retries = 1
[grid]
"noise.kT" = [0.5, 1.0]
model = {{K_odd = [0.0, 2.0]}}
{extra}
"""
N_POINTS = 4
STEPS = 2500


def make_sweep(root, extra="", steps=STEPS):
    root.mkdir(parents=True, exist_ok=True)
    (root / "base.toml").write_text(scene_text(steps=steps, every=200))
    path = root / "sweep.toml"
    path.write_text(SWEEP.format(extra=extra))
    return path


def args(path, workers=None, scheduler=None):
    return argparse.Namespace(sweep=str(path), workers=workers, scheduler=scheduler)


def point_files(root):
    return sorted((root / "t").glob("t-*.h5"))


def assert_same_sweep(a_root, b_root):
    a, b = point_files(a_root), point_files(b_root)
    assert [p.name for p in a] == [p.name for p in b] and len(a) == N_POINTS
    for pa, pb in zip(a, b):
        assert_same_run(pa, pb)
        with h5py.File(pa) as fa, h5py.File(pb) as fb:
            same = [sw.comparable(parse_scene(f.attrs["scene"])) for f in (fa, fb)]
            assert same[0] == same[1]


def index_rows(root):
    with open(root / "t" / "t-index.csv") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def wisdom_cache(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    old = os.environ.get("ODDMEM_CACHE")
    os.environ["ODDMEM_CACHE"] = str(cache)
    yield cache
    if old is None:
        os.environ.pop("ODDMEM_CACHE")
    else:
        os.environ["ODDMEM_CACHE"] = old


def oddmem(*argv, check=True):
    """`oddmem ARGV` in a fresh process (bitwise comparisons are between fresh
    processes: a long-lived test process may differ in the last bits)."""
    return subprocess.run([sys.executable, "-m", "oddmem.cli", *map(str, argv)],
                          check=check, capture_output=True, text=True)


@pytest.fixture(scope="module")
def serial(tmp_path_factory, wisdom_cache):
    """The reference: the sweep run point after point in one process (--workers 0)."""
    root = tmp_path_factory.mktemp("serial")
    oddmem("sweep", make_sweep(root), "--workers", "0")
    return root


@pytest.fixture(scope="module")
def cluster(wisdom_cache):
    from distributed import Client
    c = sw.local_cluster(2, 1)
    client = Client(c)
    yield c, client
    client.close()
    c.close()


# --- the format --------------------------------------------------------------------------
def test_grid_and_point_rows_make_a_cartesian_product_with_distinct_streams(tmp_path):
    path = make_sweep(tmp_path, extra='[[point]]\n"model.A_odd" = 0.0\n'
                                      '[[point]]\n"model.A_odd" = 1.0\n"run.seed" = 9\n')
    s = sw.load_sweep(path)
    assert len(s.points) == 8
    assert s.points[5].params == {"model.A_odd": 1.0, "run.seed": 9, "noise.kT": 0.5,
                                  "model.K_odd": 2.0}
    scenes = [p.scene for p in s.points]
    assert [sc.run.stream for sc in scenes] == list(range(8))
    assert scenes[5].model.A_odd == 1.0 and scenes[5].run.seed == 9
    assert all(sc.run.threads == 1 for sc in scenes)
    assert os.path.basename(s.points[7].path) == "t-0007.h5"
    # the stored text is a complete scene that parses to the same thing
    assert "# sweep t point 5" in s.points[5].scene_text


def test_inline_base_and_explicit_stream(tmp_path):
    text = ('[sweep]\nname = "x"\n' + inline_base(SPECTRAL.replace({"run.steps": 10}))
            + '[grid]\n"run.stream" = [7, 3]\n')
    (tmp_path / "s.toml").write_text(text)
    s = sw.load_sweep(tmp_path / "s.toml", workers=2)
    assert [p.scene.run.stream for p in s.points] == [7, 3]
    assert s.points[0].scene.run.threads == max(1, sw.cores() // 2)
    assert sw.default_threads(None) == 1 and sw.default_threads(0) == sw.cores()
    assert sw.default_threads(3, scheduler=True) == 1


@pytest.mark.parametrize("extra,where", [
    ('[grid]\n"noise.kTT" = [1.0]\n', "noise.kTT"),
    ('[gird]\n', "[gird]"),
    ('[[point]]\n"model.kappa" = -1.0\n', "sweep point 0"),
])
def test_bad_sweep_exits_2_naming_the_problem(tmp_path, capsys, extra, where):
    root = tmp_path
    (root / "base.toml").write_text(scene_text(steps=10, every=0))
    text = '[sweep]\nbase = "base.toml"\nname = "t"\n' + extra
    (root / "sweep.toml").write_text(text)
    assert main(["sweep", str(root / "sweep.toml"), "--workers", "0"]) == 2
    assert where in capsys.readouterr().err
    assert not (root / "t").exists()


# --- execution ---------------------------------------------------------------------------
def test_serial_sweep_writes_files_and_index(serial):
    rows = index_rows(serial)
    assert [r["status"] for r in rows] == ["done"] * N_POINTS
    assert rows[3]["noise.kT"] == "1.0" and rows[3]["model.K_odd"] == "2.0"
    assert all(int(r["steps"]) == STEPS + 100 and r["exit_code"] == "0" for r in rows)
    doc = json.loads((serial / "t" / "t-index.json").read_text())
    assert doc["points"][1]["params"] == {"noise.kT": 0.5, "model.K_odd": 2.0}
    assert not list((serial / "t").glob("*.prev")) and not list((serial / "t").glob("*tmp*"))


def test_local_cluster_sweep_equals_serial_sweep_bitwise(tmp_path, serial, cluster):
    c, _ = cluster
    path = make_sweep(tmp_path)
    assert sw.main(args(path, scheduler=c.scheduler_address)) == 0
    assert_same_sweep(serial, tmp_path)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]  # noqa
    assert strip(index_rows(serial)) == strip(index_rows(tmp_path))


def test_embedded_cluster_from_the_command_line(tmp_path, serial):
    path = make_sweep(tmp_path, steps=200)
    assert main(["sweep", str(path), "--workers", "2"]) == 0
    assert [r["status"] for r in index_rows(tmp_path)] == ["done"] * N_POINTS


def test_rerun_runs_only_missing_or_unfinished_points(tmp_path, serial):
    root = tmp_path
    shutil.copytree(serial / "t", root / "t")
    path = make_sweep(root)
    s = sw.load_sweep(path)
    os.remove(s.points[1].path)  # missing
    p2 = s.points[2]  # unfinished: only 800 of its steps were run
    scene2 = root / "p2.toml"
    scene2.write_text(p2.scene_text)
    oddmem("run", scene2, "--out", p2.path, "--steps", "800", "--force", "--quiet")
    assert sw.point_state(p2)[0] == "resume"
    untouched = {p.id: os.stat(p.path).st_ino for p in (s.points[0], s.points[3])}
    err = oddmem("sweep", path, "--workers", "0").stderr
    assert "2 already finished, 2 to run" in err
    assert {p.id: os.stat(p.path).st_ino for p in (s.points[0], s.points[3])} == untouched
    assert_same_sweep(serial, root)
    with h5py.File(p2.path) as f:
        assert "resume" in f.attrs["events"]
    # nothing left to do
    assert "0 to run" in oddmem("sweep", path, "--workers", "0").stderr


def test_a_file_of_another_scene_is_refused(tmp_path, serial, capsys):
    shutil.copytree(serial / "t", tmp_path / "t")
    path = make_sweep(tmp_path)
    path.write_text(path.read_text().replace("[0.5, 1.0]", "[0.5, 1.5]"))
    assert main(["sweep", str(path), "--workers", "0"]) == 2
    assert "holds another scene" in capsys.readouterr().err


def worker_running(client, key_part):
    """(address, pid) of the worker processing a task whose key contains key_part."""
    for addr, keys in client.processing().items():
        if any(key_part in str(k) for k in keys):
            return addr, client.run(os.getpid, workers=[addr])[addr]
    return None


def test_killing_a_worker_mid_point_still_completes_identically(tmp_path, serial, cluster):
    c, client = cluster
    path = make_sweep(tmp_path)
    s = sw.load_sweep(path)
    result = {}
    thread = threading.Thread(target=lambda: result.update(
        code=sw.main(args(path, scheduler=c.scheduler_address))))
    thread.start()
    victim = s.points[0]
    deadline = time.monotonic() + 120
    killed = None
    while killed is None and time.monotonic() < deadline and thread.is_alive():
        if os.path.exists(victim.path):
            with h5py.File(victim.path) as f:
                started = f.attrs["steps_done"] > 0
            target = worker_running(client, "-0-") if started else None
            if target:
                os.kill(target[1], signal.SIGKILL)
                killed = target
        time.sleep(0.05)
    thread.join(timeout=300)
    assert killed, "no worker was killed"
    assert result["code"] == 0
    assert_same_sweep(serial, tmp_path)
    with h5py.File(victim.path) as f:
        assert "resume" in f.attrs["events"]  # the retried point resumed its checkpoint
    assert [r["status"] for r in index_rows(tmp_path)] == ["done"] * N_POINTS


def test_stop_event_checkpoints_a_running_point(tmp_path, cluster):
    """What Ctrl-C on `oddmem sweep` does to running points: a Dask Event asks them to
    checkpoint and stop; the point is 'interrupted' and resumable."""
    from distributed import Event
    _, client = cluster
    path = make_sweep(tmp_path, steps=10 ** 6)
    point = sw.load_sweep(path).points[0]
    stop = Event(f"oddmem-stop-test-{os.getpid()}", client=client)
    future = client.submit(sw.run_point, point, False, stop.name, pure=False)
    deadline = time.monotonic() + 120
    while not os.path.exists(point.path) and time.monotonic() < deadline:
        time.sleep(0.05)
    stop.set()
    row = future.result(timeout=120)
    assert row["status"] == "interrupted" and row["exit_code"] == 143
    with h5py.File(point.path) as f:
        assert f.attrs["status"] == "interrupted" and f.attrs["steps_done"] > 0
    assert sw.point_state(point)[0] == "resume"


def test_fit_summary_goes_into_the_index(tmp_path, capsys):
    root = tmp_path
    # 3000 steps: at 1500 the fit of this short run sat at its bound eta = 1.5 (error 0) for
    # 3 of seeds 1-5 with a numpy noise stream and for this test's point with the
    # counter-based noise; at 3000, 1 of seeds 1-8 (counter-based noise)
    (root / "base.toml").write_text(scene_text(steps=3000, every=0))
    (root / "sweep.toml").write_text('[sweep]\nbase = "base.toml"\nname = "t"\nthreads = 1\n'
                                     'fit = true\n[[point]]\n"noise.kT" = 1.0\n')
    assert sw.main(args(root / "sweep.toml", workers=0)) == 0
    row = index_rows(root)[0]
    assert {"eta", "eta_err", "eta_u", "u1u2", "tension", "tension_err"} <= set(row)
    doc = json.loads((root / "t" / "t-index.json").read_text())
    fit = doc["points"][0]["fit"]
    assert "error" not in fit, fit["error"]  # a fit that fails is not a summary
    assert set(fit) == set(sw.FIT_KEYS) | {"relaxation_times"}
    # the index holds what `oddmem fit --json` says about the same file
    (path,) = point_files(root)
    capsys.readouterr()
    assert main(["fit", str(path), "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)
    for key in sw.FIT_KEYS:
        for part in ("value", "error"):
            want = cli[key][part]
            got = fit[key][part]
            assert (got is None and want is None) or got == pytest.approx(want, rel=1e-12), (
                key, part, got, want)
    assert np.isfinite(fit["eta"]["value"]) and fit["eta"]["error"] > 0
    assert float(row["eta"]) == pytest.approx(cli["eta"]["value"], rel=1e-9)
    # what the fit measured: the error's kind, the RG curve in the window, the run length
    assert row["eta_error_kind"] == fit["eta"]["error_kind"] == cli["eta"]["error_kind"]
    for column, want in (("eta_predicted_window", cli["eta"]["predicted_window"]),
                         ("eta_z", cli["eta"]["z"]),
                         ("relaxation_times", cli["relaxation_times"]["value"])):
        want = float("nan") if want is None else want   # JSON null: NaN in the CSV
        assert float(row[column]) == pytest.approx(want, rel=1e-9, nan_ok=True), column


def test_sigterm_stops_a_cluster_sweep_cleanly_and_a_rerun_finishes_it(tmp_path):
    path = make_sweep(tmp_path, steps=10 ** 6)
    s = sw.load_sweep(path)
    proc = subprocess.Popen([sys.executable, "-m", "oddmem.cli", "sweep", str(path),
                             "--workers", "2"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not all(os.path.exists(p.path) for p in s.points[:2]) and (
            time.monotonic() < deadline):
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 143, err
    assert "SIGTERM" in err and "rerun" in err
    rows = index_rows(tmp_path)
    assert [r["status"] for r in rows[:2]] == ["interrupted"] * 2
    assert {r["status"] for r in rows[2:]} <= {"pending"}
    for p in s.points[:2]:
        with h5py.File(p.path) as f:
            assert f.attrs["status"] == "interrupted" and f.attrs["steps_done"] > 0
    # finish it quickly: fewer steps than already done (10 = sample_every: the pending
    # points take the one sample a run must take)
    (tmp_path / "base.toml").write_text(scene_text(steps=10, every=200))
    assert sw.main(args(path, workers=0)) == 0
    assert [r["status"] for r in index_rows(tmp_path)] == ["done"] * N_POINTS


def test_separate_scheduler_and_worker_processes(tmp_path, serial, wisdom_cache):
    """`dask scheduler` and `dask worker` started as their own processes (as on a
    cluster), the sweep submitted by `oddmem sweep --scheduler` from a third: the same
    files as the serial sweep, bitwise."""
    exe = os.path.join(os.path.dirname(sys.executable), "dask")
    if not os.path.exists(exe):
        pytest.skip("the dask command-line entry point is not installed")
    env = dict(os.environ, ODDMEM_CACHE=str(wisdom_cache))
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([exe, "scheduler", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched_file)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(600):
            if sched_file.exists() and sched_file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        procs.append(subprocess.Popen([exe, "worker", address, "--nworkers", "2",
                                       "--nthreads", "1", "--no-dashboard"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        path = make_sweep(tmp_path / "sweep")
        done = oddmem("sweep", path, "--scheduler", address, check=False)
        assert done.returncode == 0, done.stderr
        assert_same_sweep(serial, tmp_path / "sweep")
    finally:
        for p in reversed(procs):
            p.terminate()
            p.wait(timeout=30)
