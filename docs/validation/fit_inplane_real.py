"""eta_u on the production runs (docs/validation/fit.md, "eta_u"): read-only on
runs/paper/{mesh,spectral}/{fig2,fig3}/*.h5 (runs with >= 2 blocks, actual box).

    PYTHONPATH=$PWD python docs/validation/fit_inplane_real.py ratios   # C/H per run
    PYTHONPATH=$PWD python docs/validation/fit_inplane_real.py halves   # block errors
    PYTHONPATH=$PWD python docs/validation/fit_inplane_real.py master 200 OUT.json

ratios: per run, C_u1u1 and C_u2u2 (radial frame projections LL, TT) over the bare
harmonic H(q) of the run's moduli and actual box at each |q| shell of the fit window
(q <= min(0.3 q_th, q_iso / 2, q_lattice)), beside the one-loop RG's (compare.rg).
halves: chi^2 / n of the first against the second half of the blocks per shell (1 when
the errors are right). master: fit_master per figure and method (Fig. 2 also without
K_odd = 285.6), amplitude per run and shared, seed 0.
"""
import glob
import json
import sys
import warnings

import numpy as np

from compare import rg
from compare.fit import fit_inputs, fit_master
from compare.measure import load, mean_and_error, radial_spectrum
from compare.theory import inplane_frame_covariance, thermal

ROOT = "runs/paper"


def runs_of(fig, method):
    out = []
    for path in sorted(glob.glob(f"{ROOT}/{method}/{fig}/*.h5")):
        run = load(path, box="actual")
        if run.data.blocks["ff"].shape[0] >= 2:
            out.append(run)
    return out


def window(run):
    """(q_th, spectrum, mask of the automatic fit window)."""
    q_th = thermal(run.moduli)["q_th"]
    sp = radial_spectrum(run)
    q_max = min(0.3 * q_th, 0.5 * sp.q.max(), fit_inputs(run)["q_lattice"])
    return q_th, sp, sp.q <= q_max * (1 + 1e-12)


def label(run):
    m = run.moduli
    return (f"{run.path.split('/')[-1]} kappa/kT={1 / m.kT:g} K_odd={m.K_odd:g} "
            f"A_odd={m.A_odd:g} box={run.box_scale:.3f} blocks={run.data.blocks['ff'].shape[0]}")


def ratios():
    for fig in ("fig2", "fig3"):
        for method in ("mesh", "spectral"):
            for run in runs_of(fig, method):
                m = run.moduli
                q_th, sp, k = window(run)
                if not k.any():
                    continue
                q = sp.q[k]
                h = inplane_frame_covariance(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D,
                                             m.L, run.area)
                flow = rg.scene_flow(m, run.cutoff, run.box_length).at(q)
                g = inplane_frame_covariance(q, flow["lam"], flow["mu"], flow["K_odd"],
                                             flow["A_odd"], m.kT, m.D, m.L, run.area)
                print(f"{fig} {method} {label(run)}")
                for i in range(len(q)):
                    print(f"   x={q[i] / q_th:.4f} LL/H={sp.mean['u1u1'][k][i] / h[0][i]:.3f}"
                          f" +- {sp.se['u1u1'][k][i] / h[0][i]:.3f}"
                          f" TT/H={sp.mean['u2u2'][k][i] / h[2][i]:.3f}"
                          f"  RG: LL/H={g[0][i] / h[0][i]:.3f} TT/H={g[2][i] / h[2][i]:.3f}")


def halves():
    for fig in ("fig2", "fig3"):
        for method in ("mesh", "spectral"):
            for run in runs_of(fig, method):
                nb = run.data.blocks["ff"].shape[0]
                q_th, sp, k = window(run)
                if nb < 8 or k.sum() < 2:
                    continue
                cells = []
                for name in ("u1u1", "u2u2", "ff"):
                    b = sp.blocks[name][:, k]
                    m1, s1, _ = mean_and_error(b[: nb // 2])
                    m2, s2, _ = mean_and_error(b[nb // 2:])
                    cells.append(f"{name} {np.mean(((m1 - m2) / np.hypot(s1, s2)) ** 2):.2f}")
                print(f"{fig} {method} {label(run)} shells={k.sum()}: " + "; ".join(cells))


def master(n_boot, out):
    rows = []
    for fig in ("fig2", "fig3"):
        for method in ("mesh", "spectral"):
            runs = runs_of(fig, method)
            subsets = {"all": runs}
            if fig == "fig2" and any(r.moduli.K_odd == 285.6 for r in runs):
                subsets["without K_odd = 285.6"] = [r for r in runs
                                                    if r.moduli.K_odd != 285.6]
            for name, subset in subsets.items():
                for amplitude in ("per_run", "shared"):
                    res = fit_master(subset, seed=0, n_boot=n_boot, amplitude=amplitude)
                    v = res["eta_u"]
                    per_run = [(r["file"].split("/")[-1], r["n_points"],
                                r["chi2_points"]["eta_u"]) for r in res["runs"]]
                    rows.append({"figure": fig, "method": method, "subset": name,
                                 "amplitude": amplitude, **v, "window": res["window"],
                                 "n_runs": res["n_runs"], "runs": per_run})
                    print(f"| {fig} | {method} | {name} | {amplitude} | {v['value']:+.3f} +- "
                          f"{v['error']:.3f} | {v['chi2_dof']:.2f} | {v['n_points']} | "
                          f"{res['n_runs']} | "
                          + ", ".join(f"{f[-7:-3]}: {c:.2f}" for f, _, c in per_run) + " |",
                          flush=True)
    json.dump(rows, open(out, "w"), indent=1)


if __name__ == "__main__":
    warnings.simplefilter("ignore", RuntimeWarning)
    {"ratios": lambda: ratios(), "halves": lambda: halves(),
     "master": lambda: master(int(sys.argv[2]), sys.argv[3])}[sys.argv[1]]()
