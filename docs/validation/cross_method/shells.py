"""kappa^R per |q| shell of run files, and spectral / mesh ratios on common x = q / q_th.

kappa^R(q) = kT / (area q^4 C_ff(q)) on the exact |q| shells of compare.measure
(radial_spectrum), in the box the barostat held (mesh: s L_ref; box="actual"); the
error is the block error of C_ff propagated (relative error of kappa = that of C_ff).
q_th = 2 pi / l_th with the classical l_th of the run's continuum moduli.

Usage: python shells.py A.h5 [B.h5 ...] [--n 8] [--json OUT.json]
       python shells.py --ratio SPECTRAL.h5 MESH.h5 [--n 8] [--json OUT.json]
The ratio interpolates (extrapolates by at most 10 % in q) log kappa^R of the second run linearly in log q at the first
run's shells (within the second run's q range); its error adds both relative errors in
quadrature (the interpolated one from the two neighbouring shells, the larger).
"tension" is (kappa_a - kappa_b) q^2: constant in q if the two differ by a tension term
sigma / q^2; "pooled" gives the inverse-variance means of the ratio and of it.
"""
import argparse
import json
import math

import numpy as np

from compare.measure import load, pressure_stats, radial_spectrum
from compare.theory import thermal_length_classical


def shells(path, n):
    run = load(path, box="actual")
    m = run.moduli
    sp = radial_spectrum(run)
    q, ff, se = sp.q[:n], sp.mean["ff"][:n], sp.se["ff"][:n]
    kap = m.kT * m.L_f / (run.area * m.D_f * q ** 4 * ff)
    l_th = thermal_length_classical(m.kappa, m.kT, m.lam, m.mu)
    ps = pressure_stats(path)
    return {"file": str(path).split("/")[-1], "method": run.method,
            "box_scale": run.box_scale, "area": run.area, "l_th": l_th,
            "q_th": 2 * math.pi / l_th, "n_blocks": int(sp.blocks["ff"].shape[0]),
            "pressure": ps["mean"], "pressure_error": ps["error"],
            "q": q.tolist(), "x": (q * l_th / (2 * math.pi)).tolist(),
            "modes": sp.counts[:n].tolist(), "kappa": kap.tolist(),
            "kappa_error": (kap * se / ff).tolist()}


def ratio(a, b):
    qa, qb = np.array(a["q"]), np.array(b["q"])
    ka, kb = np.array(a["kappa"]), np.array(b["kappa"])
    ra = np.array(a["kappa_error"]) / ka
    rb = np.array(b["kappa_error"]) / kb
    rows = []
    for i, q in enumerate(qa):
        if q < qb[0] * 0.9 or q > qb[-1]:
            continue
        j = int(np.clip(np.searchsorted(qb, q) - 1, 0, len(qb) - 2))
        t = (math.log(q) - math.log(qb[j])) / (math.log(qb[j + 1]) - math.log(qb[j]))
        kbq = math.exp((1 - t) * math.log(kb[j]) + t * math.log(kb[j + 1]))
        rel = math.hypot(ra[i], max(rb[j], rb[j + 1]))
        r = ka[i] / kbq
        dk_err = math.hypot(ra[i] * ka[i], max(rb[j], rb[j + 1]) * kbq)
        rows.append({"q": q, "x": a["x"][i], "kappa_a": ka[i], "kappa_b": kbq,
                     "ratio": r, "ratio_error": r * rel,
                     "tension": (ka[i] - kbq) * q * q, "tension_error": dk_err * q * q})
    return rows


def pooled(rows, key, q_lo=0.0, q_hi=np.inf):
    """Inverse-variance weighted mean of rows[key] over q_lo <= q <= q_hi, its error, and
    chi^2/dof about it."""
    sel = [r for r in rows if q_lo <= r["q"] <= q_hi]
    v = np.array([r[key] for r in sel])
    e = np.array([r[key + "_error"] for r in sel])
    w = 1 / e ** 2
    m = float(np.sum(w * v) / np.sum(w))
    chi2 = float(np.sum(w * (v - m) ** 2) / max(len(v) - 1, 1))
    return {"mean": m, "error": float(np.sum(w) ** -0.5), "chi2_dof": chi2, "n": len(v),
            "q_range": [float(sel[0]["q"]), float(sel[-1]["q"])]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--ratio", action="store_true")
    ap.add_argument("--json")
    a = ap.parse_args()
    res = [shells(p, a.n) for p in a.runs]
    for r in res:
        print(f"{r['file']} ({r['method']}, s = {r['box_scale']:.4f}, P = "
              f"{r['pressure']:.4f} +- {r['pressure_error']:.4f}, {r['n_blocks']} blocks, "
              f"l_th = {r['l_th']:.3f})")
        for q, x, k, e, c in zip(r["q"], r["x"], r["kappa"], r["kappa_error"], r["modes"]):
            print(f"  q = {q:.4f}  x = {x:.3f}  modes {c:3d}  kappa^R = {k:7.3f} +- {e:.3f}")
    out = {"runs": res}
    if a.ratio:
        rows = ratio(res[0], res[1])
        out["ratio"] = rows
        out["pooled"] = {k: pooled(rows, k) for k in ("ratio", "tension")}
        print(f"ratio {res[0]['file']} / {res[1]['file']}")
        for r in rows:
            print(f"  q = {r['q']:.4f}  x = {r['x']:.3f}  {r['kappa_a']:7.3f} / "
                  f"{r['kappa_b']:7.3f} = {r['ratio']:.3f} +- {r['ratio_error']:.3f}"
                  f"   (kappa_a - kappa_b) q^2 = {r['tension']:.3f} +- {r['tension_error']:.3f}")
        for k, v in out["pooled"].items():
            print(f"  pooled {k}: {v['mean']:.3f} +- {v['error']:.3f} (chi2/dof {v['chi2_dof']:.2f},"
                  f" {v['n']} shells, q {v['q_range'][0]:.3f}-{v['q_range'][1]:.3f})")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
