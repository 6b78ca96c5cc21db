"""Fold statistics of the mesh at kappa/kT = 1 (issue 15, docs/validation/mesh_folds.md).

Runs a MeshSolver (no driver, no fold stop) and every `every` steps records the smallest
n_I . n_J over the dihedral pairs, the largest |det g / det gbar - 1|, the energy and the
largest vertex force. A fold *event* is an entry into min cos < FOLD_COS; its exit
(cos back above FOLD_COS) is recorded too, so the script tells whether the sheet
unfolds by itself (a thermal excursion) or runs away (non-finite / degenerate).

    python benchmarks/mesh_folds.py --n 24 24 --lam 20 --mu 20 --C2 2.88 --A_odd 6 \
        --dt 0.0019 --time 2000 --seed 1
prints one JSON line per run.
"""
import argparse
import json
import time

import numpy as np

from oddmem.scene import Scene
from mesh.energy import total_energy
from mesh.folds import FOLD_COS
from mesh.solver import MeshSolver


def scene_for(a):
    return Scene.from_toml(f"""
[model]
lam = {a.lam}
mu = {a.mu}
kappa = {a.kappa}
K_odd = {a.K_odd}
A_odd = {a.A_odd}
[noise]
kT = {a.kT}
[domain]
n = [{a.n[0]}, {a.n[1]}]
[run]
method = "mesh"
dt = {a.dt}
steps = 1
seed = {a.seed}
[mesh]
C2 = {a.C2}
[barostat]
target = 0.0
tau = {a.tau}
""")


def min_cos(solver):
    solver._passes(solver.pos)
    n = solver.face_normal[:, :3]
    ef = solver.lat.edge_faces
    cos = np.einsum("ek,ek->e", n[ef[:, 0]], n[ef[:, 1]])
    e = int(np.argmin(cos))
    det_ratio = 1.0 / (solver.face_normal[:, 3] ** 2 * solver.gbar[3])
    return float(cos[e]), e, float(det_ratio.min())


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, nargs=2, default=[24, 24])
    for k, v in dict(lam=20.0, mu=20.0, kappa=1.0, K_odd=0.0, A_odd=6.0, kT=1.0, C2=2.88,
                     dt=0.0019, tau=1.0).items():
        p.add_argument("--" + k, type=float, default=v)
    p.add_argument("--time", type=float, default=1000.0)
    p.add_argument("--resolution", type=float, default=0.005,
                   help="time between fold tests (same for every dt)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--dump", default="")
    a = p.parse_args()
    s = MeshSolver(scene_for(a))
    a.every = max(1, int(round(a.resolution / a.dt)))
    steps = int(round(a.time / a.dt))
    folded, events, durations, start = False, [], [], 0
    n_checks = n_folded = 0
    worst, e_fold, e_all, fmax_fold, fmax_all = 1.0, [], [], [], []
    t0 = time.process_time()
    status = "ok"
    dumped = False
    for k in range(0, steps, a.every):
        s.advance(a.every)
        if not np.isfinite(s.pos).all():
            status = f"non-finite at step {s.step_count}"
            break
        c, e, det = min_cos(s)
        worst = min(worst, c)
        n_checks += 1
        n_folded += c < FOLD_COS
        if (k // a.every) % 50 == 0:
            e_all.append(total_energy(s))
            fmax_all.append(float(np.abs(s.forces()).max()))
        if c < FOLD_COS and not folded:
            folded, start = True, s.step_count
            events.append(s.step_count)
            e_fold.append(total_energy(s))
            fmax_fold.append(float(np.abs(s.forces()).max()))
            if a.dump and not dumped:
                np.savez(a.dump, pos=s.pos, box_scale=s.box_scale, edge=e,
                         faces=s.lat.edge_faces[e])
                dumped = True
        elif c > FOLD_COS and folded:
            folded = False
            durations.append(s.step_count - start)
        if det < 1e-3:
            status = f"degenerate face at step {s.step_count} (det ratio {det:.2g})"
            break
    cpu = time.process_time() - t0
    t_run = s.step_count * a.dt
    out = dict(n=a.n, lam=a.lam, mu=a.mu, C2=a.C2, A_odd=a.A_odd, K_odd=a.K_odd, kT=a.kT,
               dt=a.dt, seed=a.seed, steps=s.step_count, time=t_run, cpu=round(cpu, 1),
               status=status, folds=len(events), first_fold_step=events[0] if events else None,
               fold_fraction=n_folded / n_checks, checks=n_checks,
               fold_rate_per_time=len(events) / t_run,
               fold_rate_per_vertex_time=len(events) / t_run / s.n,
               mean_fold_duration_time=(float(np.mean(durations)) * a.dt if durations else None),
               still_folded=folded, min_cos=worst, box_scale=s.box_scale,
               E_mean=float(np.mean(e_all)), E_std=float(np.std(e_all)),
               E_at_fold_mean=float(np.mean(e_fold)) if e_fold else None,
               Fmax_mean=float(np.mean(fmax_all)), Fmax_max=float(np.max(fmax_all)),
               Fmax_at_fold_max=float(np.max(fmax_fold)) if fmax_fold else None)
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
