"""kappa^R per |q| shell of run files, and spectral / mesh ratios on common x = q / q_th.

The quantities (kappa^R per exact |q| shell in the box the barostat held, the
interpolated ratio, its "tension" reading and the pooled means) are
compare.kappa_shells'; this script prints and stores them.

Usage: python shells.py A.h5 [B.h5 ...] [--n 8] [--json OUT.json]
       python shells.py --ratio SPECTRAL.h5 MESH.h5 [--n 8] [--json OUT.json]
"""
import argparse
import json

from compare.kappa_shells import kappa_ratio as ratio, kappa_shells as shells, pooled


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
