"""Per-q table of `oddmem compare A.h5 B.h5` along (q, 0), as markdown
(docs/validation/acceleration_odd.md).

For each q of the axis cut: X = area q^4 C_ff and area q^2 C_uu (compare.agreement's
normalisation) of both runs with their block errors, B/A - 1 for C_ff, and the z-score
of every observable; then the verdict line (agree, max |z| against the Sidak threshold,
where it sits). `--bands` adds B/A - 1 per observable over bands of the |q| bins: the
unweighted mean of X over the bins in the band, errors combined as independent (the
bins hold disjoint modes), which resolves shifts too small for any single point.

    python benchmarks/compare_table.py A.h5 B.h5 [--q-max 2.5] [--bands 0 0.7 1.4 2.2 3.2]
"""
from __future__ import annotations

import argparse

import numpy as np

from compare.agreement import agreement

OBSERVABLES = ("ff", "u1u1", "u1u2", "u2u2")


def value(x, se):
    """0.1236(76)-style: the value and its error in units of the last two digits."""
    if not np.isfinite(se) or se <= 0:
        return f"{x:.4g}"
    digits = max(0, 1 - int(np.floor(np.log10(se))))
    return f"{x:.{digits}f}({round(se * 10 ** digits):d})"


def where_max(rep):
    """(observable, cut, q) of the largest retained |z|."""
    best = (0.0, None, None, None)
    for cut, data in rep["cuts"].items():
        for obs in OBSERVABLES:
            z = np.array(data[obs]["z"], float)
            keep = ~np.array(data[obs]["excluded"], bool) & np.isfinite(z)
            if keep.any():
                i = int(np.argmax(np.where(keep, np.abs(z), -1)))
                if abs(z[i]) > best[0]:
                    best = (abs(z[i]), obs, cut, data["q"][i])
    return best


def table(rep, q_max):
    axis = rep["cuts"]["axis"]
    lines = ["| q | X_ff A | X_ff B | B/A - 1 | z_ff | X_u1u1 A | X_u1u1 B | z_u1u1 | "
             "X_u1u2 A | X_u1u2 B | z_u1u2 | z_u2u2 |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for i, q in enumerate(axis["q"]):
        if q > q_max:
            continue
        ff, ll, lt, tt = (axis[o] for o in OBSERVABLES)
        ratio = ff["b"][i] / ff["a"][i] - 1
        ratio_se = abs(ff["b"][i] / ff["a"][i]) * np.hypot(ff["se_a"][i] / ff["a"][i],
                                                          ff["se_b"][i] / ff["b"][i])
        lines.append(
            f"| {q:.3f} | {value(ff['a'][i], ff['se_a'][i])} | "
            f"{value(ff['b'][i], ff['se_b'][i])} | {100 * ratio:+.1f} +- "
            f"{100 * ratio_se:.1f} % | {ff['z'][i]:+.2f} | "
            f"{value(ll['a'][i], ll['se_a'][i])} | {value(ll['b'][i], ll['se_b'][i])} | "
            f"{ll['z'][i]:+.2f} | {value(lt['a'][i], lt['se_a'][i])} | "
            f"{value(lt['b'][i], lt['se_b'][i])} | {lt['z'][i]:+.2f} | {tt['z'][i]:+.2f} |")
    zmax, obs, cut, q = where_max(rep)
    lines.append("")
    lines.append(f"agree: {rep['agree']}; max |z| = {rep['max_abs_z']:.2f} ({obs}, {cut}, "
                 f"q = {q:.3f}) against z* = {rep['z_threshold']:.2f} over "
                 f"{rep['n_tests']} points; chi2/dof: " + ", ".join(
                     f"{o} {rep['observables'][o]['chi2']:.0f}/{rep['observables'][o]['dof']}"
                     for o in OBSERVABLES))
    return "\n".join(lines)


def band_table(rep, edges):
    """B/A - 1 of the band means of X over the |q| bins, per observable."""
    bins = rep["cuts"]["bins"]
    q = np.array(bins["q"])
    lines = ["| band of abs(q) | bins | " + " | ".join(OBSERVABLES) + " |",
             "|---|---:|" + "---:|" * len(OBSERVABLES)]
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (q >= lo) & (q < hi)
        if not m.any():
            continue
        cells = []
        for obs in OBSERVABLES:
            d = {k: np.array(bins[obs][k], float)[m] for k in ("a", "se_a", "b", "se_b")}
            a, b = d["a"].mean(), d["b"].mean()
            sa, sb = (np.sqrt((d[k] ** 2).sum()) / m.sum() for k in ("se_a", "se_b"))
            se = abs(b / a) * np.hypot(sa / a, sb / b)
            cells.append(f"{100 * (b / a - 1):+.1f} +- {100 * se:.1f} %")
        lines.append(f"| [{lo:g}, {hi:g}) | {m.sum()} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--q-max", type=float, default=np.inf)
    ap.add_argument("--bands", type=float, nargs="+", help="band edges in |q|")
    args = ap.parse_args()
    rep = agreement(args.a, args.b)
    print(table(rep, args.q_max))
    if args.bands:
        print()
        print(band_table(rep, args.bands))


if __name__ == "__main__":
    main()
