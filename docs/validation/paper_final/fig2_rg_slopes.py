"""The exponents a power law fitted over each Fig. 2 run's own window would give on the
RG prediction itself (compare.paper.theory_curves: the one-loop flow, stress tuned to
zero at the box), beside the run's data: does the RG expect the K_odd = 285.6 set's
eta ~ 1.4, eta_u ~ -0.7 in that window? docs/validation/paper.md.

    PYTHONPATH=$PWD python docs/validation/paper_final/fig2_rg_slopes.py RUNS_DIR

Least squares of log C against log x over the run's window points (master_set's rule):
eta = 4 + d log C_ff / d log x, eta_u = -2 - d log C_u1u1 / d log x."""
import glob
import os
import sys

import numpy as np

from compare.fit import master_set
from compare.measure import load
from compare.paper import group, theory_curves


def slope(x, y):
    ok = np.isfinite(y) & (y > 0)
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0]) if ok.sum() >= 2 else float("nan")


def main(root):
    for method in ("spectral", "mesh"):
        runs = [load(p, box="actual") for p in sorted(glob.glob(os.path.join(root, method, "fig2", "*.h5")))]
        for ds in group(runs):
            r = ds.runs[0]
            s = master_set(r)
            if not s["x"].size or not np.isfinite(s["ff"]["mean"]).any():
                continue
            x = s["x"]
            th = theory_curves(ds, x)
            if th["rg"] is None:
                continue
            m = r.moduli
            print(f"{method:8s} {os.path.basename(r.path):24s} kappa/kT={m.kappa / m.kT:<6g} "
                  f"K_odd={m.K_odd:<6g} x=[{x.min():.3f},{x.max():.3f}] n={x.size:3d} | "
                  f"data: eta={4 + slope(x, s['ff']['mean']):.3f} "
                  f"eta_u={-2 - slope(x, s['u1u1']['mean']):.3f} | "
                  f"RG: eta={4 + slope(x, th['rg']['ff']):.3f} "
                  f"eta_u={-2 - slope(x, th['rg']['u1u1']):.3f} | "
                  f"harmonic: eta_u={-2 - slope(x, th['harmonic']['u1u1']):.3f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1])
