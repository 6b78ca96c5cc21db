"""Which Fig. 2 runs drive the spectral eta = 1.30 (chi2/dof 20) of the exponent table?
fit_master (compare.fit, unchanged) on each run alone, on the pooled set without each
run, and on groups (by kappa/kT, by K_odd), tension auto (fixed at -P) and free; the
pooled fit's normalised residuals per run. docs/validation/paper.md, "Fig. 2: what
drives the methods' disagreement".

    PYTHONPATH=$PWD python docs/validation/paper_final/fig2_fits.py RUNS_DIR > out.json

RUNS_DIR: runs/paper (its {mesh,spectral}/fig2 and fig2_* run files). Bootstrap: 100
replicates, seed 0 (the table uses 200)."""
import glob
import json
import os
import sys

import numpy as np

from compare.fit import fit_master, master_set
from compare.fit.master import _master_fit
from compare.measure import load

N_BOOT = 100


def summary(res):
    return {k: {"value": round(res[k]["value"], 4), "error": round(res[k]["error"], 4),
                "chi2_dof": round(res[k]["chi2_dof"], 3), "at_bound": res[k]["at_bound"]}
            for k in ("eta", "eta_u", "u1u2")} | {"n_points": res["n_points"],
                                                   "window": [round(w, 4) for w in res["window"]]}


def label(run):
    m = run.moduli
    return f"kappa/kT={m.kappa / m.kT:g} K_odd={m.K_odd:g}"


def residuals(runs, tension):
    """chi2 per run and per observable of the pooled best fit (power model)."""
    sets = [master_set(r, tension) for r in runs]
    sets = [s for s in sets if len(s["x"])]
    out = {}
    for name, kind in (("eta", "ff"), ("eta_u", "u1u1")):
        res = _master_fit(kind, sets, "power")[0]
        i = 0
        for s in sets:
            ok = np.isfinite(s[kind]["mean"]) & (s[kind]["se"] > 0)
            r = res.fun[i:i + int(ok.sum())]
            i += int(ok.sum())
            out.setdefault(os.path.basename(s["file"]), {})[name] = {
                "chi2": round(float(np.sum(r ** 2)), 1), "n": int(ok.sum()),
                "mean_resid": round(float(np.mean(r)), 2),
                "x": [round(float(s["x"].min()), 3), round(float(s["x"].max()), 3)]}
    return out


def main(root):
    out = {}
    for method in ("spectral", "mesh"):
        paths = sorted(glob.glob(os.path.join(root, method, "fig2", "*.h5"))
                       + glob.glob(os.path.join(root, method, "fig2_*", "*.h5")))
        runs = []
        for p in paths:
            try:
                r = load(p, box="actual")
                s = master_set(r)
            except Exception as err:  # unreadable here (another branch's scene keys), failed
                print(f"skipped {p}: {err}", file=sys.stderr)
                continue
            if s["x"].size and np.isfinite(s["ff"]["mean"]).any():
                runs.append(r)
        names = {r.path: f"{os.path.basename(r.path)} ({label(r)})" for r in runs}
        res = {"pooled": summary(fit_master(runs, n_boot=N_BOOT)),
               "pooled_free_tension": summary(fit_master(runs, n_boot=N_BOOT, tension="free")),
               "residuals": residuals(runs, "auto"), "alone": {}, "without": {}, "groups": {}}
        for r in runs:
            res["alone"][names[r.path]] = summary(fit_master([r], n_boot=N_BOOT))
            rest = [x for x in runs if x is not r]
            res["without"][names[r.path]] = summary(fit_master(rest, n_boot=N_BOOT))
        groups = {}
        for r in runs:
            m = r.moduli
            groups.setdefault(f"kappa/kT={m.kappa / m.kT:g}", []).append(r)
            groups.setdefault(f"K_odd={m.K_odd:g}", []).append(r)
        for g, rs in groups.items():
            res["groups"][g] = summary(fit_master(rs, n_boot=N_BOOT))
        out[method] = res
        print(f"{method} done", file=sys.stderr, flush=True)
    json.dump(out, sys.stdout, indent=1)


if __name__ == "__main__":
    main(sys.argv[1])
