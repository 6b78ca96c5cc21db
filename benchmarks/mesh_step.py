"""Mesh step throughput: vertex-updates per second (vertices x steps / wall s).

    /work/venv/bin/python benchmarks/mesh_step.py [--sizes 36 100 300] [--threads 1 2]
                                                  [--seconds 2]

Full force set: odd moduli (K_odd, A_odd), C2 area potential, dihedral bending,
BAOAB-limit noise, Berendsen barostat. Then the cost of each term: the same run with one
term switched off (its saving is the term's cost), and the time of each pass. Every
number is the best of 5 repeats (the machine is shared).
"""
from __future__ import annotations

import argparse
import time

import numba
import numpy as np

from mesh import kernels as K
from mesh import timestep as T
from mesh.solver import MeshSolver
from oddmem.scene import Scene

# the full force set; each variant switches one term off
SCENE = Scene.from_toml("""
[model]
lam = 2.0
mu = 1.5
kappa = 1.0
K_odd = 0.5
A_odd = 0.3
[noise]
kT = 0.01
[domain]
n = [36, 36]
[run]
method = "mesh"
dt = 0.005
steps = 1
[mesh]
C2 = 0.3
[barostat]
target = 0.0
""")
VARIANTS = {"full": {}, "no odd": {"model.K_odd": 0.0, "model.A_odd": 0.0},
            "no C2": {"mesh.C2": 0.0, "model.lam": 4.4},
            "no noise (T=0)": {"noise.kT": 0.0}, "no barostat": {"barostat": None}}


def solver(n, threads, changes=None):
    return MeshSolver(SCENE.replace({"domain.n": [n, n], "run.threads": threads,
                                     **(changes or {})}))


def rate(s, seconds, repeats=5):
    """Vertex-updates/s: best of `repeats` timings of about seconds / repeats each (the
    machine is shared: the best repeat is the least disturbed one)."""
    s.advance(3)
    steps = 1
    while True:  # calibrate
        t = time.perf_counter()
        s.advance(steps)
        wall = time.perf_counter() - t
        if wall > 0.2 * seconds / repeats:
            break
        steps *= 2
    steps = max(1, int(steps * seconds / repeats / wall))
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        s.advance(steps)
        best = min(best, time.perf_counter() - t)
    return s.n * steps / best


def pass_times(s, reps=50):
    """ns per vertex of each pass (serial kernels, i.e. 1 thread)."""
    lx, ly = s.box0
    nx = s.lat.nx
    K.pack_positions(s.pos, nx, s.P)
    P2 = s.P.copy()
    baoab = s.integrator._replace(noise_mode=T.NOISE_BAOAB)
    still = s.integrator._replace(noise_mode=T.NOISE_NONE)
    calls = {
        "geometry (normals, C2 log)": lambda: K.geometry_pass_serial(
            s.P, nx, lx, ly, s.material, s.work),
        "face (T-scheme+C2+dihedral)": lambda: K.face_pass_serial(
            s.P, nx, lx, ly, s.material, s.work),
        "update+noise": lambda: T.update_pass_serial(
            P2, s.work.FF, nx, baoab, s.noise[0], s.noise[1], s.key, 1, 1.0,
            s.work.uniforms),
        "update, no noise": lambda: T.update_pass_serial(
            P2, s.work.FF, nx, still, s.noise[0], s.noise[1], s.key, 1, 1.0,
            s.work.uniforms),
    }
    out = {}
    for name, call in calls.items():
        call()
        best = np.inf
        for _ in range(5):
            t = time.perf_counter()
            for _ in range(reps):
                call()
            best = min(best, time.perf_counter() - t)
        out[name] = best / reps / s.n * 1e9
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[36, 100, 300])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seconds", type=float, default=2.0)
    a = ap.parse_args()
    print(f"numba {numba.__version__}, {numba.config.NUMBA_NUM_THREADS} threads available")
    print("| vertices | threads | M vertex-updates/s |")
    print("|---|---|---|")
    results = {}
    for n in a.sizes:
        for th in a.threads:
            s = solver(n, th)
            s.parallel = th > 1  # benchmark the kernel the thread count asks for
            results[n, th] = r = rate(s, a.seconds)
            print(f"| {n}x{n} | {th} | {r / 1e6:.2f} |", flush=True)
    if 100 in a.sizes and {1, 2} <= set(a.threads):
        print(f"2-core speed-up at 100x100: {results[100, 2] / results[100, 1]:.2f}x")
    n = 100 if 100 in a.sizes else a.sizes[0]
    print(f"\nCost of each term at {n}x{n}, 1 thread (full-run ns per vertex-update "
          "minus the run without it):")
    full = 1e9 / results.get((n, 1), rate(solver(n, 1), a.seconds))
    for name, over in VARIANTS.items():
        t = full if name == "full" else 1e9 / rate(solver(n, 1, over), a.seconds)
        print(f"  {name:16s} {t:7.1f} ns/vertex-update" +
              ("" if name == "full" else f"   (term costs {full - t:+.1f})"))
    numba.set_num_threads(1)
    print("Per pass, 1 thread:")
    for name, t in pass_times(solver(n, 1)).items():
        print(f"  {name:28s} {t:7.1f} ns/vertex")


if __name__ == "__main__":
    main()
