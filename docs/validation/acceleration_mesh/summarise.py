"""python docs/validation/acceleration_mesh/summarise.py CMP.json ...: per observable, over
all |q| bins of an `oddmem compare --json` of two mesh runs (both runs have the same
lattice, so no point is excluded): chi2 / dof of z = (A - B) / sqrt(se_A^2 + se_B^2), its
p-value, max |z|, and B / A - 1 at q_min with its error.

    python summarise.py --q-split 1 2 CMP.json ...   # also per |q| range: [0, 1), [1, 2), [2, ..)
"""
import json
import sys

import numpy as np
from scipy.stats import chi2


def by_q_range(path, edges):
    """Per observable and |q| range: chi2 / bins, its p-value, the mean z and the mean
    B / A - 1 (a systematic offset shows as a mean z away from 0)."""
    c = json.load(open(path))["cuts"]["bins"]
    q, bounds = np.array(c["q"]), [0.0, *edges, np.inf]
    lines = []
    for obs in ("ff", "u1u1", "u1u2", "u2u2"):
        a, b = np.array(c[obs]["a"]), np.array(c[obs]["b"])
        z = (a - b) / np.hypot(c[obs]["se_a"], c[obs]["se_b"])
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            m = (q >= lo) & (q < hi)
            x2 = np.sum(z[m] ** 2)
            lines.append(f"  {obs} |q| in [{lo:g}, {hi:g}): chi2 {x2:.1f}/{m.sum()} (p "
                         f"{chi2.sf(x2, m.sum()):.2g}), mean z {z[m].mean():+.2f}, mean B/A - 1 "
                         f"{100 * np.mean(b[m] / a[m] - 1):+.1f} %")
    return lines


def summary(path):
    d = json.load(open(path))
    cells = []
    for obs in ("ff", "u1u1", "u1u2", "u2u2"):
        c = d["cuts"]["bins"][obs]
        a, b = np.array(c["a"]), np.array(c["b"])
        sa, sb = np.array(c["se_a"]), np.array(c["se_b"])
        z = (a - b) / np.hypot(sa, sb)
        rel = b[0] / a[0] - 1
        rel_err = abs(b[0] / a[0]) * np.hypot(sa[0] / a[0], sb[0] / b[0])
        x2 = np.sum(z ** 2)
        cells.append(f"{obs}: chi2 {x2:.1f}/{len(z)} (p {chi2.sf(x2, len(z)):.2g}), max|z| "
                     f"{np.abs(z).max():.2f}, q_min {100 * rel:+.1f}({100 * rel_err:.1f}) %")
    return cells


args, edges = sys.argv[1:], []
if args and args[0] == "--q-split":
    args = args[1:]
    while args and not args[0].endswith(".json"):
        edges.append(float(args.pop(0)))
for path in args:
    print(path.split("/")[-1], "|", " | ".join(summary(path)))
    if edges:
        print("\n".join(by_q_range(path, edges)))
