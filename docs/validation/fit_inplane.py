"""Why the master-curve fit of eta_u failed, on synthetic data (docs/validation/fit.md,
"eta_u"). Synthetic run files with the Fig. 3 spectral data set's moduli (lam + 8 C2 =
43.04, mu = 20, A_odd = 6, kappa = 1) on a 36^2 grid at the two kappa/kT (1 and 10) whose
points reach below 0.3 q_th, with the production runs' noise (100 blocks of 10 samples,
30 relaxation times of the slowest flexural mode), fitted by compare.fit.fit_master with
the C_u1u1 amplitude shared (the former fit) or per run (the default now).

Cases (in-plane spectra; C_ff is the RG's in every case):
  rg          the one-loop RG's running moduli (compare.synthetic.rg_spectra): the runs
              collapse on x = q / q_th as far as the RG does;
  rg_offset   the same, the kappa/kT = 1 run's in-plane spectra times 1.28 (the measured
              ratio of the two real runs' C_u1u1 / H_u1u1 at the same x = 0.15);
  flat_step   harmonic slope inside each run times a constant (the real runs: C_u1u1 /
              H_u1u1 flat within 0.1 in log slope, 2.2 at kappa/kT = 1 and 1.7 at 10).
Truth: the range of the runs' local slopes -d ln(q^2 C_u1u1)/d ln q at their windows'
centres (compare.synthetic.local_slopes); for flat_step 0.

    PYTHONPATH=$PWD python docs/validation/fit_inplane.py OUT.json [SEEDS]
"""
import json
import math
import sys
import tempfile
import warnings

import numpy as np

from compare import fit, synthetic as sy, theory as th
from compare.theory import thermal

MODULI = dict(lam=43.04, mu=20.0, kappa=1.0, K_odd=0.0, A_odd=6.0)
N, BLOCKS, SAMPLES, RELAX = 36, 100, 10, 30.0
OFFSET = 1.28   # real C_u1u1/H at x = 0.15: 2.17 (kappa/kT = 1) / 1.70 (kappa/kT = 10)
FLAT = {1.0: 2.2, 0.1: 1.7}


def spectra(case, kT):
    m = th.Moduli(MODULI["lam"], MODULI["mu"], MODULI["kappa"], MODULI["K_odd"],
                  MODULI["A_odd"], kT=kT)
    ff, frame, _ = sy.rg_spectra(m, float(N * N), math.pi, float(N))
    if case == "rg":
        return m, ff, frame
    if case == "rg_offset":
        scale = OFFSET if kT == 1.0 else 1.0
        return m, ff, lambda q: tuple(scale * c for c in frame(q))
    area = float(N * N)
    harm = lambda q: th.inplane_frame_covariance(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT,
                                                  m.D, m.L, area)
    return m, ff, lambda q: tuple(FLAT[kT] * c for c in harm(q))


def one(case, seed, folder):
    paths, truths = [], []
    for i, kT in enumerate((1.0, 0.1)):
        m, ff, frame = spectra(case, kT)
        path = f"{folder}/{case}-{kT}-{seed}.h5"
        sy.write_synthetic_run(path, sy.scene_text(lam=m.lam, mu=m.mu, A_odd=m.A_odd,
                                                   kT=kT, n=N, barostat=True), ff, frame,
                               n_blocks=BLOCKS, block_samples=SAMPLES,
                               seed=100 * seed + i, n_relax=RELAX, pressure=0.0)
        paths.append(path)
        truths.append((ff, frame, thermal(m)["q_th"]))
    rows = []
    for amplitude in fit.AMPLITUDES:
        res = fit.fit_master(paths, seed=seed, n_boot=100, amplitude=amplitude)
        local = [0.0 if case == "flat_step" else
                 sy.local_slopes(ff, frame, math.sqrt(r["x_range"][0] * r["x_range"][1])
                                 * q_th)["eta_u"]
                 for (ff, frame, q_th), r in zip(truths, res["runs"])]
        v = res["eta_u"]
        lo, hi = min(local), max(local)
        miss = max(lo - v["value"], v["value"] - hi, 0.0)
        rows.append({"case": case, "seed": seed, "amplitude": amplitude,
                     "eta_u": v["value"], "error": v["error"], "chi2_dof": v["chi2_dof"],
                     "truth": [lo, hi], "pull": miss / v["error"] if v["error"] > 0 else None,
                     "n_points": v["n_points"]})
        print(json.dumps(rows[-1]), flush=True)
    return rows


def main(out, n_seeds=3):
    rows = []
    with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for case in ("rg", "rg_offset", "flat_step"):
            for seed in range(n_seeds):
                rows += one(case, seed, folder)
                json.dump(rows, open(out, "w"), indent=1)
    table(rows)


def table(rows):
    print("| case | amplitude | truth (local eta_u) | fitted eta_u +- error (mean over seeds) "
          "| sd over seeds | distance / error | chi2/dof |")
    print("|---|---|---|---|---|---|---|")
    for case in ("rg", "rg_offset", "flat_step"):
        for amplitude in fit.AMPLITUDES:
            r = [x for x in rows if x["case"] == case and x["amplitude"] == amplitude]
            if not r:
                continue
            v = np.array([x["eta_u"] for x in r])
            e = np.array([x["error"] for x in r])
            lo = np.mean([x["truth"][0] for x in r])
            hi = np.mean([x["truth"][1] for x in r])
            pull = np.mean([x["pull"] for x in r])
            chi = np.mean([x["chi2_dof"] for x in r])
            print(f"| {case} | {amplitude} | {lo:.3f}-{hi:.3f} | {v.mean():.3f} +- "
                  f"{e.mean():.3f} | {v.std(ddof=1) if len(v) > 1 else float('nan'):.3f} | "
                  f"{pull:.1f} | {chi:.2f} |")


if __name__ == "__main__":
    if sys.argv[1] == "table":
        table(json.load(open(sys.argv[2])))
    else:
        main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 3)
