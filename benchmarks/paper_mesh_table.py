"""Cost table of the mesh paper runs (docs/validation/paper_mesh_runs.md): per run file,
the data set, status, steps, dt, simulated time, CPU seconds, us per step, the slowest
relaxation time and how many of them were sampled, the error reached at q_min, folds.

    python benchmarks/paper_mesh_table.py /work/runs/paper/mesh

Slowest relaxation time: plain runs, the flexural q_min mode with the measured
kappa^R = kT / (A C_ff q^4) (actual box: q / s, A s^2; the slower of q_min along x and
y): tau_f = 1 / (D_f kappa^R q^4); accelerated (flexural factors), the slowest in-plane
mode 1 / (D mu q_min^2) or the barostat's tau, whichever is longer.
"""
import glob
import sys
import tomllib

import h5py
import numpy as np


def row(path):
    with h5py.File(path, "r") as f:
        sc = tomllib.loads(f.attrs["scene"])
        sp = f["spectra"]
        qx, qy, ff, bl = sp["qx"][...], sp["qy"][...], sp["ff"][...], sp["blocks/ff"][...]
        area, n = float(sp.attrs["area"]), int(sp.attrs["n_samples"])
        s = float(f["checkpoint"].attrs["box_scale"])
        steps, cpu = int(f.attrs["steps_done"]), float(f.attrs["cpu_seconds"])
        status = f.attrs["status"]
        folds = tuple(int(f[f"mesh/{k}"][()]) for k in ("fold_events", "fold_checks", "checks"))
    m, nz, r = sc["model"], sc["noise"], sc["run"]
    kT, dt, eq = nz["kT"], r["dt"], r.get("equilibrate", 0)
    acc = "acceleration" in sc
    taus, errs = [], []
    for iy, ix in ((0, 1), (1, 0)):
        q = np.hypot(qx[ix], qy[iy]) / s
        c = ff[iy, ix]
        kap = kT / (area * s * s * c * q ** 4) if c > 0 else np.nan
        taus.append(1.0 / (nz.get("D_f", 1.0) * kap * q ** 4))
        if len(bl) > 1:
            errs.append(bl[:, iy, ix].std(ddof=1) / np.sqrt(len(bl)) / c)
    if acc:
        q_min = min(abs(qx[1]), abs(qy[1])) / s
        tau = max(1.0 / (nz.get("D", 1.0) * m["mu"] * q_min ** 2), sc["barostat"]["tau"])
    else:
        tau = max(taus)
    prod = max(0, steps - eq) * dt
    return dict(file=path.split("/")[-1], kappa_kT=m["kappa"] / kT, K=m.get("K_odd", 0.0),
                A=m.get("A_odd", 0.0), acc=acc, status=status, steps=steps, dt=dt,
                time=steps * dt, cpu=cpu, us=1e6 * cpu / max(steps, 1), tau=tau,
                n_tau=prod / tau, err=max(errs) if errs else np.nan, samples=n,
                box=s, folds=folds)


def main(root):
    print("| file | kappa/kT | K_odd | A_odd | dynamics | status | steps | dt | time | CPU s "
          "| us/step | slowest tau | taus sampled | rel. err C_ff(q_min) | box s | fold events "
          "(folded tests / tests) |")
    print("|---|---:|---:|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for p in sorted(glob.glob(f"{root}/fig*/*.h5")):
        try:
            d = row(p)
        except (KeyError, OSError, ValueError) as err:
            print(f"| {p.split('/')[-1]} | unreadable: {err} |")
            continue
        print(f"| {d['file']} | {d['kappa_kT']:g} | {d['K']:g} | {d['A']:g} | "
              f"{'accel. (flexural)' if d['acc'] else 'plain'} | {d['status']} | "
              f"{d['steps']} | {d['dt']:g} | {d['time']:.0f} | {d['cpu']:.0f} | "
              f"{d['us']:.0f} | {d['tau']:.3g} | {d['n_tau']:.1f} | {d['err']:.2g} | "
              f"{d['box']:.3f} | {d['folds'][0]} ({d['folds'][1]} / {d['folds'][2]}) |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "/work/runs/paper/mesh")
