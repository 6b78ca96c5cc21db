"""Usable dt and step cost of the exponential in-plane mesh step (issue 15) against the
explicit one, for the Fig. 2 K_odd = 285.6 sheet (oddmem/sweeps/paper/fig2_mesh.toml:
lam = mu = 20, C2 = 2.88, kappa = 1, zero-pressure barostat tau = 1).

    python benchmarks/mesh_inplane_dt.py [--n 12] [--kT 1.0] [--time 200] [--cost]

dt: the largest dt (bisection to 3 %) at which a run over simulated time --time passes
every MeshSolver.check() (mesh.stability.measured_dt_limit), for [mesh] inplane = "explicit"
and "exponential", next to each step's exact linear limit (mesh.stability.step_linear_dt_limit).
--cost: CPU microseconds per step of both steps at the scene's n, interleaved, best of 5.
"""
from __future__ import annotations

import argparse
import time
import tomllib
from importlib import resources

from mesh.stability import measured_dt_limit, step_linear_dt_limit
from mesh.solver import MeshSolver
from oddmem.scene import build_scene


def scene(n, kT, dt, inplane):
    """The sweep file's base scene on an n x n lattice (n = (nx, ny)) with kT, dt and
    the in-plane step."""
    src = resources.files("oddmem") / "sweeps" / "paper" / "fig2_mesh.toml"
    data = {k: dict(v) for k, v in tomllib.loads(src.read_text())["base"].items()}
    data["domain"]["n"] = list(n)
    data["noise"]["kT"] = kT
    data["run"].update(dt=dt, seed=5, threads=1)
    data["mesh"]["inplane"] = inplane
    return build_scene(data)


def cost(n, kT, dt_of, steps=2000, repeats=5):
    solvers = {k: MeshSolver(scene(n, kT, dt, k)) for k, dt in dt_of.items()}
    best = {k: float("inf") for k in solvers}
    for s in solvers.values():
        s.advance(200)  # compile, warm
    for _ in range(repeats):
        for k, s in solvers.items():
            t = time.process_time()
            s.advance(steps)
            best[k] = min(best[k], (time.process_time() - t) / steps)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, nargs=2, default=[12, 12])
    ap.add_argument("--kT", type=float, default=1.0)
    ap.add_argument("--time", type=float, default=200.0)
    ap.add_argument("--cost", action="store_true")
    ap.add_argument("--steps", nargs="+", default=["exponential", "explicit"])
    a = ap.parse_args()
    n = tuple(a.n)
    print(f"n = {n}, kT = {a.kT}, t = {a.time}", flush=True)
    found = {}
    for inplane in a.steps:
        lin = step_linear_dt_limit(scene(n, a.kT, 1e-4, inplane))
        ok, fail = measured_dt_limit(lambda dt, inplane=inplane: scene(n, a.kT, dt, inplane),
                                     0.5 * lin,
                                     time=a.time)
        found[inplane] = ok
        print(f"| {inplane} | {lin:.4g} | {ok:.4g} | {fail:.4g} |", flush=True)
    if a.cost:
        us = cost(n, a.kT, {k: 0.5 * v for k, v in found.items()})
        print("us/step:", {k: round(1e6 * v, 1) for k, v in us.items()}, flush=True)


if __name__ == "__main__":
    main()
