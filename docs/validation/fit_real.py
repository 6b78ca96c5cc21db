"""Issue 15: a real run file fitted with the former defaults (crossover model, free
tension, window to q_th, the reference box) and with today's (docs/validation/fit.md).

    PYTHONPATH=$PWD python docs/validation/fit_real.py RUN.h5 [RUN.h5 ...]
"""
import sys
import warnings

from compare import fit, measure
from compare.fit import fit_inputs
from compare.theory import thermal


def fits(path):
    out = {}
    for label, box, kw in (
            ("former: crossover, free tension, q <= q_th, reference box", "reference",
             dict(model="crossover", tension="free", window_fraction=1.0)),
            ("crossover, free tension, q <= q_th, actual box", "actual",
             dict(model="crossover", tension="free", window_fraction=1.0)),
            ("crossover, tension auto, q <= 0.3 q_th, actual box", "actual",
             dict(model="crossover", window_fraction=0.3)),
            ("default: power, tension auto, q <= 0.3 q_th, actual box", "actual", {})):
        run = measure.load(path, box=box)
        sp = measure.radial_spectrum(run)
        inputs = fit_inputs(run, kw.pop("tension", "auto"))
        if box == "reference":
            inputs["q_lattice"] = float("inf")
        r = fit.fit_exponents(sp, run.moduli, run.area, thermal(run.moduli)["q_th"],
                              q_iso=sp.q.max(), **inputs, **kw)
        out[label] = r
        cell = lambda k, r=r: (f"{r[k]['value']:.3f} +- {r[k]['error']:.3f}"
                               + (" (bound)" if r[k]["at_bound"] else ""))
        chi2 = r["fits"]["ff"].get("chi2_dof", float("nan"))
        print(f"| {label} | {run.box_scale:.4f} | [{r['window'][0]:.3f}, "
              f"{r['window'][1]:.3f}] | {cell('eta')} | {cell('eta_u')} | {cell('u1u2')} "
              f"| {r['tension']['value']:.4f} | {chi2:.2f} |")
    return out


if __name__ == "__main__":
    warnings.simplefilter("ignore", RuntimeWarning)
    print("| fit | box scale | window q | eta | eta_u | C_u1u2 exponent | tension | "
          "chi2/dof (C_ff) |\n|---|---|---|---|---|---|---|---|")
    for p in sys.argv[1:]:
        print(f"| **{p}** | | | | | | | |")
        fits(p)
