"""Reduce one run file to a small JSON: what the validation analyses (even_membrane/,
odd_claim/) read, so that they rerun on a fresh clone without the run files.

    python docs/validation/reduce_run.py RUN.h5 OUT.json [--cpu-seconds S]

Stores the run's running moduli in logarithmic |q| bins, per block
(`compare.kappa_shells.running_moduli_bins`: what `oddmem fit --asymptotic` fits),
`oddmem fit --json` (the window exponents with their fit fields, and for odd sheets the
odd ratio per q and its slope; without the per-q effective moduli), the run's mean
pressure, dt, steps, its CPU seconds, and the one-loop RG curves (kappa, mu, K_odd,
A_odd) of the scene in its box (`compare.rg.scene_flow`, as `oddmem fit` uses) from
0.55 q_min to q_max.
"""
from __future__ import annotations

import argparse
import json
import math

import numpy as np

import oddmem
from compare import rg
from compare.kappa_shells import running_moduli_bins
from compare.measure import load, pressure_stats
from oddmem.jsonsafe import jsonable


def rg_curves(run, q):
    flow = rg.scene_flow(run.moduli, run.cutoff, math.sqrt(run.area))
    q_rg = np.geomspace(0.55 * q[0], q[-1], 60)
    at = flow.at(q_rg)
    return {"q": q_rg.tolist(), **{k: at[k].tolist() for k in ("kappa", "mu", "K_odd",
                                                                "A_odd")},
            "eta_local": rg.local_exponent(flow, "kappa", q_rg).tolist()}


def reduce_run(path):
    run = load(path, box="actual")
    out = running_moduli_bins(run)
    ps = pressure_stats(path)
    fit = oddmem.fit(path)
    fit.pop("effective_moduli", None)  # per-q moduli: the bins hold them
    fit["file"] = out["file"]          # the name, not the machine's path
    out.update(dt=run.scene.run.dt, steps=run.scene.run.steps, pressure=ps["mean"],
               pressure_error=ps["error"], rg=rg_curves(run, out["q"]), fit=fit)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("out")
    ap.add_argument("--cpu-seconds", type=float, default=None)
    a = ap.parse_args()
    red = reduce_run(a.run)
    red["cpu_seconds"] = a.cpu_seconds
    with open(a.out, "w") as fh:
        json.dump(jsonable(red), fh)


if __name__ == "__main__":
    main()
