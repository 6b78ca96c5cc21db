"""Per-mode comparison of mesh run files against a reference run (issue 15, dt bias of
the exponential in-plane step; docs/validation/mesh_inplane_step.md):

    python benchmarks/mesh_inplane_bias.py REF.h5 RUN.h5 [RUN.h5 ...]

For C_ff, C_u1u1 (and Re C_u1u2: z only): the ratio run / reference of the block means
at q_min = (2 pi / n_x, 0) and its mean and range over the modes q != 0, chi2 per mode
and max |z| of the difference (block standard errors), and the mean box area s^2.
"""
import sys

import h5py
import numpy as np


def load(path):
    with h5py.File(path, "r") as h:
        ff, uu = h["spectra/blocks/ff"][...], h["spectra/blocks/uu"][...]
        s2 = float(h["means/area_scale"][0]) if "means" in h else float("nan")
    return {"ff": ff, "u11": uu[..., 0, 0].real, "u12": uu[..., 0, 1].real}, s2


def compare(ref, run):
    out = {}
    for name in ("ff", "u11", "u12"):
        a, b = ref[name], run[name]
        ma, mb = a.mean(0), b.mean(0)
        ea, eb = (x.std(0, ddof=1) / np.sqrt(len(x)) for x in (a, b))
        keep = np.ones(ma.shape, bool)
        keep[0, 0] = False
        keep &= np.hypot(ea, eb) > 0
        z = (mb - ma)[keep] / np.hypot(ea, eb)[keep]
        row = {"chi2/n": float(np.mean(z ** 2)), "max|z|": float(np.abs(z).max())}
        if name != "u12":
            r = (mb / ma)[keep]
            row.update(ratio_qmin=(mb[0, 1] / ma[0, 1],
                                   np.hypot(ea[0, 1] / ma[0, 1], eb[0, 1] / mb[0, 1])),
                       ratio_mean=float(r.mean()), ratio_range=(float(r.min()),
                                                                float(r.max())))
        out[name] = row
    return out


def main(paths):
    ref, s2_ref = load(paths[0])
    print(f"reference {paths[0]}: s^2 = {s2_ref:.4f}")
    for path in paths[1:]:
        run, s2 = load(path)
        print(f"{path}: s^2 = {s2:.4f}")
        for name, row in compare(ref, run).items():
            text = f"chi2/n = {row['chi2/n']:.2f}, max|z| = {row['max|z|']:.1f}"
            if "ratio_mean" in row:
                (r, e), (lo, hi) = row["ratio_qmin"], row["ratio_range"]
                text += (f", ratio(q_min) = {r:.3f} +- {e:.3f}, mean {row['ratio_mean']:.3f}"
                         f" [{lo:.3f}, {hi:.3f}]")
            print(f"    {name}: {text}")


if __name__ == "__main__":
    main(sys.argv[1:])
