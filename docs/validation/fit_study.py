"""Issue 15 diagnosis: why the exponent fits pin at their bounds (docs/validation/fit.md).

Synthetic run files (compare.synthetic) with the real runs' noise (64 blocks of 20
samples; 2.1, 70 or infinitely many relaxation times of the slowest flexural mode) and
three crossovers: the fit's own sum form, a smoother shape (s = 2) and the one-loop RG's
running moduli (compare.rg). Each is fitted with every combination of the model
(crossover / power), the tension (free / fixed at 0, the barostat's) and the window's
upper end (1, 0.5, 0.3 q_th). Truth: the input eta, eta_u (sum, shape 2: the asymptotic
exponents) or (rg) the local slopes of the exact spectra at the window's geometric
centre, eta = d ln(q^4 C_ff)/d ln q and eta_u = -d ln(q^2 C_u1u1)/d ln q (also given
for sum and shape 2 as "local"). "exact" is the same fit on the noise-free spectrum
(the model's own bias in that window).

    PYTHONPATH=$PWD nice -n 10 python docs/validation/fit_study.py OUT.json [SEEDS]
    PYTHONPATH=$PWD python docs/validation/fit_study.py table OUT.json [eta eta_u]

Rows are appended to OUT.json as they finish (rerunning skips the finished ones).
"""
import itertools
import json
import math
import os
import sys
import tempfile
import warnings

import numpy as np

from compare import fit, measure, synthetic as sy, theory as th
from compare.theory import thermal

N = 48
DATA = {  # name: (lam, mu, A_odd, kT, grid n)
    "spectral48": (5.0, 5.0, 0.5, 1.0, 48),     # the 48^2 spectral run
    "mesh40": (48.0, 40.0, 0.0, 1.0, 36),       # the lam = mu = 40 mesh run (lam + 8 C2)
}
CROSSOVERS = {"spectral48": ("rg", "sum", "shape2"), "mesh40": ("rg",)}
NOISE = {"independent": None, "70 relax": 70.0, "2.1 relax": 2.1}
VARIANTS = list(itertools.product(("crossover", "power"), ("free", 0.0), (1.0, 0.5, 0.3)))


def spectra(name, crossover):
    lam, mu, A, kT, n = DATA[name]
    m = th.Moduli(lam, mu, 1.0, 0.0, A, kT=kT)
    area = float(n * n)
    q_th = thermal(m)["q_th"]
    theta = 2.4 if A else None
    flow = None
    if crossover == "sum":
        ff, frame = sy.crossover_spectra(m, area, q_th, 0.8, 0.4, theta)
    elif crossover == "shape2":
        ff, frame = sy.shaped_crossover_spectra(m, area, q_th, 0.8, 0.4, theta or 2.0, 2.0)
    else:
        ff, frame, flow = sy.rg_spectra(m, area, math.pi, float(n))
    return m, area, q_th, ff, frame, flow, sy.scene_text(lam=lam, mu=mu, A_odd=A, kT=kT, n=n)


def exact_spectrum(sp, ff, frame):
    """The cut with its means replaced by the exact spectrum (the same errors)."""
    q = sp.q
    ll, lt, tt = frame(q)
    exact = {"ff": ff(q), "u1u1": ll, "u1u2": lt, "u2u2": tt}
    return measure.Spectrum(sp.kind, q, {k: np.asarray(v, float) for k, v in exact.items()},
                            dict(sp.se), {k: np.asarray(v, float)[None] for k, v in
                                          exact.items()}, sp.counts)


def main(out, seeds=3):
    done = []
    if os.path.exists(out):
        done = json.load(open(out))
    keys = {(r["data"], r["crossover"], r["noise"], r["seed"]) for r in done}
    tmp = tempfile.mkdtemp()
    cases = [(name, c) for name in DATA for c in CROSSOVERS[name]]
    for (name, crossover), (noise, n_relax), seed in itertools.product(
            cases, NOISE.items(), range(seeds)):
        if (name, crossover, noise, seed) in keys:
            continue
        m, area, q_th, ff, frame, flow, text = spectra(name, crossover)
        path = os.path.join(tmp, f"{name}-{crossover}-{seed}.h5")
        sy.write_synthetic_run(path, text, ff, frame, n_blocks=64, block_samples=20,
                               seed=100 + seed, n_relax=n_relax)
        run = measure.load(path)
        sp = measure.radial_spectrum(run)
        ex = exact_spectrum(sp, ff, frame)
        rows = []
        for model, tension, frac in VARIANTS:
            kw = dict(q_iso=sp.q.max(), tension=tension, model=model, window_fraction=frac,
                      seed=seed)
            r = fit.fit_exponents(sp, m, area, q_th, **kw)
            e = fit.fit_exponents(ex, m, area, q_th, **kw)
            lo, hi = r["window"]
            local = sy.local_slopes(ff, frame, math.sqrt(lo * hi))
            truth = local if flow is not None else {"eta": 0.8, "eta_u": 0.4}
            row = {"data": name, "crossover": crossover, "noise": noise, "seed": seed,
                   "model": model, "tension": str(tension), "fraction": frac,
                   "window": [lo, hi], "q_th": q_th, "truth": truth, "local": local}
            for key in ("eta", "eta_u"):
                row[key] = [r[key]["value"], r[key]["error"], bool(r[key]["at_bound"])]
                row[key + "_exact"] = e[key]["value"]
            row["chi2_dof"] = r["fits"]["ff"].get("chi2_dof", float("nan"))
            row["n_points"] = r["fits"]["ff"].get("n_points", 0)
            rows.append(row)
        os.remove(path)
        done.extend(rows)
        with open(out + ".tmp", "w") as fh:
            json.dump(done, fh)
        os.replace(out + ".tmp", out)
        print(name, crossover, noise, seed, flush=True)



def table(path, keys=("eta",)):
    """Markdown rows: one per (data, crossover, noise, model, tension, window fraction),
    over the seeds: truth (mean), fitted mean +- mean reported error, sd over seeds,
    mean pull (fitted - truth) / error, the noise-free fit, at-bound count, chi2/dof."""
    rows = json.load(open(path))
    groups = {}
    for r in rows:
        groups.setdefault((r["data"], r["crossover"], r["noise"], r["model"], r["tension"],
                           r["fraction"]), []).append(r)
    lines = ["| data | crossover | noise | model | tension | q_max/q_th | n q | truth | "
             "fitted eta +- se | sd seeds | pull | noise-free fit | at bound | chi2/dof |",
             "|" + "---|" * 14]
    for (data, cross, noise, model, tension, frac), g in groups.items():
        for key in keys:
            truth = np.mean([r["truth"][key] for r in g])
            val = np.array([r[key][0] for r in g])
            se = np.array([r[key][1] for r in g])
            bounded = np.array([r[key][2] for r in g])
            bound = int(bounded.sum())
            free = ~bounded & (se > 0)   # at a bound the error is not a measurement
            pulls = (val - np.array([r["truth"][key] for r in g])) / np.where(se > 0, se, 1)
            pull = f"{np.mean(pulls[free]):+.1f}" if free.any() else "-"
            lines.append(
                f"| {data} | {cross} | {noise} | {model} | {tension} | {frac:g} | "
                f"{np.mean([r['n_points'] for r in g]):.0f} | {truth:.3f} | "
                f"{val.mean():.3f} +- {se.mean():.3f} | {val.std(ddof=1):.3f} | "
                f"{pull} | {np.mean([r[key + '_exact'] for r in g]):.3f} | "
                f"{bound}/{len(g)} | {np.mean([r['chi2_dof'] for r in g]):.2f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    warnings.simplefilter("ignore", RuntimeWarning)
    if sys.argv[1] == "table":
        print(table(sys.argv[2], tuple(sys.argv[3:]) or ("eta",)))
    else:
        main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 3)
