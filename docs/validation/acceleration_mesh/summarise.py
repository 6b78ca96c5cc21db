"""python docs/validation/acceleration_mesh/summarise.py CMP.json ...: per observable, over
all |q| bins of an `oddmem compare --json` of two mesh runs (both runs have the same
lattice, so no point is excluded): chi2 / dof of z = (A - B) / sqrt(se_A^2 + se_B^2), its
p-value, max |z|, and B / A - 1 at q_min with its error."""
import json
import sys

import numpy as np
from scipy.stats import chi2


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


for path in sys.argv[1:]:
    print(path.split("/")[-1], "|", " | ".join(summary(path)))
