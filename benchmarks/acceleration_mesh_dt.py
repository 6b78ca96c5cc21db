"""Usable dt of the Fourier-accelerated mesh step at kappa/kT = 1 (issue 13, "stiffness").

    nice python benchmarks/acceleration_mesh_dt.py [--sizes 16 32] [--time 200]

Largest dt (bisection to 3 %) at which a run over simulated time `--time` passes every
MeshSolver.check() (mesh.stability.measured_dt_limit), plain against accelerated ([acceleration]
reference = "bare", and capped by max_factor), next to each one's exact linear limit.
Scene: lam = mu = 20, C2 = 1, kappa = kT = 1, zero-pressure barostat (tau = 10);
"measured" adapts its factors over the first 8000 steps (equilibrate) and then keeps them.
"""
from __future__ import annotations

import argparse

import numpy as np

from mesh.precondition import accelerated_dt_limit, factors_of_scene, lattice_symbols
from acceleration_mesh import SCENE as MESH_SHEET
from mesh.stability import measured_dt_limit

# the sheet of benchmarks/acceleration_mesh.py, with this measurement's run settings
SCENE = MESH_SHEET.replace({"run.dt": 1e-3, "run.seed": 5, "run.equilibrate": 8000,
                           "barostat.tau": 10.0})


def scene(n, dt, acceleration=None, kT=1.0, K_odd=0.0, A_odd=0.0):
    """SCENE on an n x n lattice with dt, kT, the odd moduli and the [acceleration]
    table `acceleration` (None: plain dynamics)."""
    return SCENE.replace({"domain.n": [n, n], "run.dt": dt, "noise.kT": kT,
                          "model.K_odd": K_odd, "model.A_odd": A_odd,
                          "acceleration": acceleration})


def linear_limit(sc):
    H = lattice_symbols(sc)
    one = np.ones(H.shape[:2])
    a_u, a_f = factors_of_scene(sc, H) if sc.acceleration is not None else (one, one)
    return accelerated_dt_limit(H, a_u, a_f, sc.noise.D, sc.noise.D_f)


BARE = {"reference": "bare"}
VARIANTS = {"plain": None, "bare": BARE, "bare, max_factor 100": dict(BARE, max_factor=100.0),
            "bare, flexural only": dict(BARE, inplane=False),
            "measured": {"reference": "measured"}}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[16, 32])
    ap.add_argument("--time", type=float, default=200.0)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS))
    args = ap.parse_args()
    print("| n | dynamics | linear limit | measured limit (kT/kappa = 1, t = "
          f"{args.time:g}) | measured / linear |")
    print("|---|---|---|---|---|")
    for n in args.sizes:
        for name in args.variants:
            acc = VARIANTS[name]
            lin = linear_limit(scene(n, 1e-3, acc))
            ok, fail = measured_dt_limit(lambda dt, n=n, acc=acc: scene(n, dt, acc), 1.2 * lin,
                                         time=args.time)
            print(f"| {n} | {name} | {lin:.4g} | {ok:.4g} (fails at {fail:.4g}) | "
                  f"{ok / lin:.2f} |", flush=True)


if __name__ == "__main__":
    main()
