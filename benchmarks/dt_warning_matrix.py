"""The matrix of short runs near the time-step limits that calibrates the pre-run dt
warning (oddmem/limits.py, docs/validation/dt_warning.md).

    python benchmarks/dt_warning_matrix.py spectral|mesh|odd [--seeds 2] [--time T] [--json F]

`odd` runs the spectral scenes with large opposite-signed K_odd, A_odd at a dt far below
every limit (0.0005), for `time` time units (default 40; the table used 10-20): the
runaway there does not depend on dt.

Each row is a scene near a limit (the cases of tests/test_extremes.py and the measured
limits of oddmem.limits), run from a flat sheet for `time` time units and checked with
the solver's own `check()` every 100 steps (the driver's default `check_every`). It
prints, per row and seed, whether it blew up (exit 3) and when, next to what
`oddmem.limits.dt_warning` says for that scene, and optionally writes all rows as JSON.
"""
from __future__ import annotations

import argparse
import json
import math
import time

from oddmem.scene import Scene
from mesh.stability import linear_dt_limit_of_scene

# the matrix's base scenes; each row sets the moduli, dt, steps and seed (and kT) with
# `scene_of` (tests/test_dt_warning.py runs the cheap rows)
SPECTRAL = Scene.from_toml("""
[model]
lam = 1.0
mu = 1.0
kappa = 1.0
[noise]
kT = 1.0
[domain]
n = [32, 32]
[run]
dt = 0.01
steps = 1
seed = 1
[barostat]
tau = 2.0
""")
MESH = SPECTRAL.replace({"run.method": "mesh", "domain.n": [16, 16], "barostat.tau": 10.0})
KEYS = dict(lam="model.lam", mu="model.mu", K="model.K_odd", A="model.A_odd",
            kT="noise.kT", dt="run.dt", steps="run.steps", seed="run.seed")


def scene_of(base, **values):
    """`base` with the short names (lam, mu, K, A, kT, dt, steps, seed) set."""
    return base.replace({KEYS[name]: value for name, value in values.items()})


# (label, moduli): spectral rows at kT = kappa = 1; x = kT Y / kappa, x_odd with Y_odd
SPECTRAL_ROWS = [
    ("even lam=mu=5", dict(lam=5.0, mu=5.0, K=0.0, A=0.0)),
    ("even lam=mu=20", dict(lam=20.0, mu=20.0, K=0.0, A=0.0)),
    ("K_odd=10 lam=mu=20", dict(lam=20.0, mu=20.0, K=10.0, A=0.0)),
    ("A_odd=0.9 A_c lam=mu=20 K=1", dict(lam=20.0, mu=20.0, K=1.0, A=0.9 * -1201.0)),
    ("A_odd=0.9 A_c lam=mu=2 K=1", dict(lam=2.0, mu=2.0, K=1.0, A=0.9 * -13.0)),
    ("A_odd=0.5 A_c lam=mu=2 K=1", dict(lam=2.0, mu=2.0, K=1.0, A=0.5 * -13.0)),
]
SPECTRAL_FACTORS = (0.5, 0.8, 1.25, 2.0)   # dt / the rule's limit

# mesh rows: (label, moduli, kT); dt as a fraction of the exact linear limit
MESH_ROWS = [
    ("lam=mu=5 kT=0.2", dict(lam=5.0, mu=5.0, K=0.0, A=0.0), 0.2),
    ("lam=mu=5 kT=0.5", dict(lam=5.0, mu=5.0, K=0.0, A=0.0), 0.5),
    ("lam=mu=20 kT=0.5", dict(lam=20.0, mu=20.0, K=0.0, A=0.0), 0.5),
    ("lam=mu=20 kT=1", dict(lam=20.0, mu=20.0, K=0.0, A=0.0), 1.0),
    ("lam=mu=2 A_odd=0.9 A_c K=1 kT=0.1", dict(lam=2.0, mu=2.0, K=1.0, A=0.9 * -13.0), 0.1),
]
MESH_FACTORS = (0.3, 0.6, 0.9)

# odd rows: (lam, mu, K_odd, A_odd, kT) at dt = ODD_DT
ODD_ROWS = [(20.0, 20.0, 1.0, -200.0, 1.0), (20.0, 20.0, 1.0, -250.0, 1.0),
            (20.0, 20.0, 1.0, -300.0, 1.0), (20.0, 20.0, 1.0, -300.0, 0.3),
            (20.0, 20.0, 2.0, -300.0, 1.0), (20.0, 20.0, 1.0, 300.0, 1.0),
            (20.0, 20.0, 0.0, 300.0, 1.0), (5.0, 5.0, 1.0, -40.0, 1.0),
            (5.0, 5.0, 1.0, -60.0, 1.0), (80.0, 80.0, 1.0, -1200.0, 1.0),
            (2.0, 2.0, 1.0, -11.7, 1.0), (2.0, 2.0, 1.0, -11.7, 0.1)]
ODD_DT = 0.0005


def outcome(scene, check_every=100):
    """(blew up?, time of the failing check or None, message, steps run, wall s)."""
    from oddmem.solvers import build as make_solver
    solver = make_solver(scene)
    total, t0 = scene.run.steps, time.perf_counter()
    for step in range(1, total + 1):
        solver.step()
        if step % check_every == 0 or step == total:
            problem = solver.check()
            if problem:
                return True, step * scene.run.dt, problem, step, time.perf_counter() - t0
    return False, None, "", total, time.perf_counter() - t0


def rows(method, seeds, t_total):
    from oddmem.limits import dt_limit, dt_warning
    if method == "spectral":
        for label, mod in SPECTRAL_ROWS:
            probe = scene_of(SPECTRAL, dt=1e-3, steps=1, seed=1, **mod)
            lim = dt_limit(probe)
            for factor in SPECTRAL_FACTORS:
                dt = factor * lim
                steps = int(math.ceil(t_total / dt))
                for seed in range(1, seeds + 1):
                    scene = scene_of(SPECTRAL, dt=dt, steps=steps, seed=seed, **mod)
                    yield dict(method=method, label=label, factor=factor, dt=dt, limit=lim,
                               seed=seed, time=t_total,
                               warning=dt_warning(scene) or "",
                               **dict(zip(("blew_up", "t_fail", "message", "steps",
                                           "wall_s"), outcome(scene))))
    elif method == "odd":
        for lam, mu, K, A, kT in ODD_ROWS:
            scene = scene_of(SPECTRAL, lam=lam, mu=mu, K=K, A=A, kT=kT, dt=ODD_DT,
                             steps=int(math.ceil(t_total / ODD_DT)), seed=1)
            yield dict(method="spectral", label=f"lam={lam:g} mu={mu:g} K={K:g} A={A:g} "
                       f"kT={kT:g}", factor=float("nan"), dt=ODD_DT, limit=None, seed=1,
                       time=t_total, warning=dt_warning(scene) or "",
                       **dict(zip(("blew_up", "t_fail", "message", "steps", "wall_s"),
                                  outcome(scene))))
    else:
        for label, mod, kT in MESH_ROWS:
            probe = scene_of(MESH, dt=1e-3, steps=1, seed=1, kT=kT, **mod)
            lin = linear_dt_limit_of_scene(probe)
            for factor in MESH_FACTORS:
                dt = factor * lin
                steps = int(math.ceil(t_total / dt))
                for seed in range(1, seeds + 1):
                    scene = scene_of(MESH, dt=dt, steps=steps, seed=seed, kT=kT, **mod)
                    yield dict(method=method, label=label, factor=factor, dt=dt, limit=lin,
                               seed=seed, time=t_total, kT=kT,
                               warning=dt_warning(scene) or "",
                               **dict(zip(("blew_up", "t_fail", "message", "steps",
                                           "wall_s"), outcome(scene))))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("method", choices=("spectral", "mesh", "odd"))
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--time", type=float, default=40.0)
    p.add_argument("--json")
    a = p.parse_args()
    out = []
    print("| row | dt / limit | dt | seed | outcome | warning |")
    print("|---|---|---|---|---|---|")
    for r in rows(a.method, a.seeds, a.time):
        out.append(r)
        what = f"exit 3 at t = {r['t_fail']:.3g}" if r["blew_up"] else f"ran {a.time:g}"
        print(f"| {r['label']} | {r['factor']:g} | {r['dt']:.4g} | {r['seed']} | {what} | "
              f"{r['warning'][:60]} |", flush=True)
        if a.json:
            with open(a.json, "w") as fh:
                json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
