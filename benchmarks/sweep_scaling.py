"""Sweep scaling: 8 points run serially in one process, then on an embedded Dask
LocalCluster of 2 single-threaded workers; the issue's target is ratio <= 1.15.

    python benchmarks/sweep_scaling.py [--points 8] [--workers 2] [--n 32] [--steps 8000]

Prints the serial time, the cluster time (including starting the cluster and its
workers' imports: what a user waits for) and ratio = cluster / (serial / workers).
Both sweeps use threads = 1 per point and give bitwise identical files (checked).
The machine may be shared: run it on an otherwise idle machine for the number that
counts.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import h5py
import numpy as np

from oddmem import sweep as sw
from oddmem.scene import Scene

BASE = Scene.from_toml("""
[model]
lam = 20.0
mu = 20.0
kappa = 1.0
K_odd = 2.0
[noise]
kT = 1.0
[domain]
n = [32, 32]
[run]
dt = 0.005
steps = 1000
equilibrate = 200
sample_every = 10
block_samples = 20
check_every = 100
seed = 5
[barostat]
tau = 5.0
""")


def write_sweep(root, points, n, steps):
    """A sweep of `points` temperatures of the base scene under root."""
    os.makedirs(root, exist_ok=True)
    with open(os.path.join(root, "base.toml"), "w") as fh:
        fh.write(BASE.replace({"domain.n": [n, n], "run.steps": steps}).to_toml())
    temps = ", ".join(f"{0.5 + 0.1 * i:.2f}" for i in range(points))
    path = os.path.join(root, "bench.toml")
    with open(path, "w") as fh:
        fh.write(f'[sweep]\nbase = "base.toml"\nname = "b"\nthreads = 1\n'
                 f'[grid]\n"noise.kT" = [{temps}]\n')
    return path


def timed_sweep(path, workers):
    """Wall seconds of one whole `oddmem sweep` (workers = 0: serial, in process)."""
    args = argparse.Namespace(sweep=path, workers=workers, scheduler=None)
    t0 = time.perf_counter()
    code = sw.run_sweep(sw.load_sweep(path, workers), args, log=lambda *a, **k: None)
    elapsed = time.perf_counter() - t0
    assert code == 0, f"sweep failed (exit {code})"
    return elapsed


def point_seconds(out_dir):
    """Sums of the points' own run-loop wall and CPU seconds (from their files)."""
    wall = cpu = 0.0
    for name in os.listdir(out_dir):
        if name.endswith(".h5"):
            with h5py.File(os.path.join(out_dir, name)) as f:
                wall += float(f.attrs["wall_seconds"])
                cpu += float(f.attrs["cpu_seconds"])
    return wall, cpu


def same_results(a_dir, b_dir):
    names = sorted(f for f in os.listdir(a_dir) if f.endswith(".h5"))
    for name in names:
        with h5py.File(os.path.join(a_dir, name)) as a, h5py.File(
                os.path.join(b_dir, name)) as b:
            for key in ("spectra/ff", "spectra/uu", "spectra/blocks/ff", "checkpoint/f"):
                if not np.array_equal(a[key][...], b[key][...]):
                    return False
    return True


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--points", type=int, default=8)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--n", type=int, default=32)
    p.add_argument("--steps", type=int, default=8000)
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("ODDMEM_CACHE", os.path.join(tmp, "cache"))
        serial = write_sweep(os.path.join(tmp, "serial"), a.points, a.n, a.steps)
        cluster = write_sweep(os.path.join(tmp, "cluster"), a.points, a.n, a.steps)
        t_serial = timed_sweep(serial, 0)
        t_cluster = timed_sweep(cluster, a.workers)
        ratio = t_cluster / (t_serial / a.workers)
        dirs = os.path.join(tmp, "serial", "b"), os.path.join(tmp, "cluster", "b")
        same = same_results(*dirs)
        loops = [point_seconds(d) for d in dirs]
    print(f"{a.points} points, {a.n}x{a.n} spectral, {a.steps} steps each, threads = 1")
    print(f"serial time            {t_serial:8.2f} s")
    print(f"{a.workers}-worker time          {t_cluster:8.2f} s  (LocalCluster start included)")
    print(f"ratio to serial/{a.workers}       {ratio:8.3f}  (target <= 1.15)")
    print(f"bitwise identical      {same}")
    print(f"points' run loops      wall: serial {loops[0][0]:.2f} s, cluster "
          f"{loops[1][0]:.2f} s; CPU: serial {loops[0][1]:.2f} s, cluster "
          f"{loops[1][1]:.2f} s")
    print("(equal CPU but more cluster wall = the workers waited for cores other "
          f"processes held; load average now {os.getloadavg()[0]:.1f})")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
