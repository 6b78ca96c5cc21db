"""The speed/accuracy trade measured on the science (docs/validation/tradeoff.md, "The
trade on the science"), from the reduced runs in data/ (docs/validation/reduce_run.py).

    python docs/validation/tradeoff_science/analyse.py [--data DIR] [--figure PNG]
                                                       [--json OUT]

The runs (docs/validation/odd_claim/make_scenes.py, tradeoff.queue): the odd-claim
sheet (kappa = 4, kT = 1, lam = mu = 20, K_odd = 6 or A_odd = 6, zero pressure, plain
dynamics) in the 32 x 31.2 box, 9000 time units each. Every setting is one independent
run (seed 11) per odd set; the common reference is the spectral sheet at dt = 0.005
(D_f kappa q_max^4 dt = 0.5), three seeds (21-23) per odd set. Per run four things users
want from such runs, each with its per-run error:

* kappa^R / kappa at small q: kappa_scale / <q^4 C_ff> pooled over the |q| bins with
  x = q / q_th <= 0.5 (the 5 lowest bins, the mode counts as weights), its error from
  the spread of the 20 block means;
* eta: `oddmem fit`'s window slope of C_ff (bootstrap over blocks, scaled by chi2/dof);
* the slope of R = odd^R / mu^R (`odd_ratio`, K_odd runs: R_K, A_odd runs: R_A).

Each is set against the reference of the same odd set (mean of its seeds; error the
larger of the seed standard error and the mean per-run error over sqrt(3)): deviation
and z = deviation / sqrt(err^2 + err_ref^2). Cost: the run's CPU seconds (one thread).
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib

import numpy as np

from oddmem.jsonsafe import jsonable

HERE = pathlib.Path(__file__).parent
QUANTITIES = ("kappa", "eta", "slope")
X_MAX = 0.5


def load_runs(data=HERE / "data"):
    return [json.loads(p.read_text()) for p in sorted(pathlib.Path(data).glob("*.json"))]


def small_q_kappa(run):
    """(kappa^R / kappa, error) over the bins with x <= X_MAX."""
    x = np.array(run["q"]) / run["q_th"]
    sel = x <= X_MAX
    modes = np.array(run["modes"], float)[sel]
    blocks = np.array(run["q4_C_ff_blocks"])[:, sel] @ modes / modes.sum()
    mean = blocks.mean()
    se = blocks.std(ddof=1) / math.sqrt(len(blocks))
    kappa = run["kappa_scale"] / mean / run["fit"]["bare"]["kappa"]
    return float(kappa), float(kappa * se / mean)


def identify(run):
    """(method tag, setting, odd set, seed) from the file name trade_{method}_{setting}_
    {odd}[_s{seed}].h5 (make_scenes.py's names)."""
    stem = run["file"].removesuffix(".h5").removeprefix("trade_")
    if stem.startswith("ref_"):
        odd, seed = stem[len("ref_"):].rsplit("_s", 1)
        return "spectral", "reference (dt 0.005)", odd, int(seed)
    method, rest = stem.split("_", 1)
    setting, odd = rest[:-len("_K_odd")], rest[-len("K_odd"):]
    return {"spec": "spectral", "mesh": "mesh"}[method], setting, odd, run["seed"]


def run_row(run):
    method, setting, odd, seed = identify(run)
    f = run["fit"]
    kappa, kappa_err = small_q_kappa(run)
    return {"file": run["file"], "method": method, "setting": setting, "set": odd,
            "seed": seed, "dt": run["dt"], "cpu_s": run.get("cpu_seconds"),
            "kappa": kappa, "kappa_error": kappa_err,
            "eta": f["eta"]["value"], "eta_error": f["eta"]["error"],
            "slope": f["odd_ratio"]["slope"]["value"],
            "slope_error": f["odd_ratio"]["slope"]["error"]}


def reference(rows, odd):
    """{quantity: (mean, error)} of the reference seeds of one odd set."""
    ref = [r for r in rows if r["set"] == odd and r["setting"].startswith("reference")]
    out = {"seeds": len(ref), "cpu_s": float(np.mean([r["cpu_s"] for r in ref]))}
    for k in QUANTITIES:
        v = np.array([r[k] for r in ref])
        seed_err = v.std(ddof=1) / math.sqrt(v.size) if v.size > 1 else math.nan
        run_err = np.mean([r[k + "_error"] for r in ref]) / math.sqrt(v.size)
        out[k] = (float(v.mean()), float(max(seed_err, run_err)
                                         if math.isfinite(seed_err) else run_err))
    return out


def results(runs):
    rows = [run_row(r) for r in runs]
    refs = {odd: reference(rows, odd) for odd in ("K_odd", "A_odd")
            if any(r["set"] == odd and r["setting"].startswith("reference") for r in rows)}
    for r in rows:
        ref = refs.get(r["set"])
        for k in QUANTITIES:
            if ref is None or r["setting"].startswith("reference"):
                r[k + "_deviation"] = r[k + "_z"] = math.nan
                continue
            v, e = ref[k]
            d = r[k] - v
            r[k + "_deviation"] = d / v if k == "kappa" else d   # kappa: relative
            err = math.hypot(r[k + "_error"], e) / (abs(v) if k == "kappa" else 1.0)
            r[k + "_deviation_error"] = err
            r[k + "_z"] = (r[k + "_deviation"] / err) if err > 0 else math.nan
    return {"runs": rows, "reference": refs}


LABELS = {"kappa": "kappa^R(x <= 0.5): relative deviation", "eta": "eta (window): deviation",
          "slope_K_odd": "slope of R_K = K_odd^R/mu^R: deviation",
          "slope_A_odd": "slope of R_A = A_odd^R/mu^R: deviation"}


def figure(res, path):
    """Cost (CPU s) against the deviation from the common reference, both methods, four
    panels; the grey band: the reference's own error."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    panels = [("kappa", None), ("eta", None), ("slope", "K_odd"), ("slope", "A_odd")]
    colours = {"spectral": "tab:blue", "mesh": "tab:orange"}
    for ax, (k, only) in zip(axes.flat, panels):
        rows = [r for r in res["runs"] if np.isfinite(r[k + "_deviation"])
                and (only is None or r["set"] == only)]
        for r in rows:
            filled = r["set"] == "K_odd"
            ax.errorbar(r["cpu_s"], r[k + "_deviation"], yerr=r[k + "_deviation_error"],
                        fmt="o" if r["method"] == "spectral" else "s", ms=5,
                        color=colours[r["method"]], mfc=None if filled else "none")
            if filled or only is not None:   # both sets share a panel: name K_odd's
                ax.annotate(r["setting"], (r["cpu_s"], r[k + "_deviation"]), fontsize=6,
                            xytext=(3, 3), textcoords="offset points")
        for odd, ref in res["reference"].items():
            if only not in (None, odd):
                continue
            v, e = ref[k]
            e = e / abs(v) if k == "kappa" else e
            ax.axhspan(-e, e, color="0.85", zorder=0)
            ax.plot([ref["cpu_s"]], [0.0], "*", color="k", ms=9)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xscale("log")
        ax.set_xticks([25, 50, 100, 200, 400])
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("CPU seconds per run (9000 time units, one thread)")
        ax.set_ylabel(LABELS[k if only is None else f"{k}_{only}"])
        ax.set_title(("both odd sets (filled: K_odd, open: A_odd)" if only is None
                      else f"{only} runs"), fontsize=9)
    handles = [plt.Line2D([], [], marker="o", ls="", color=colours["spectral"],
                          label="spectral, one run"),
               plt.Line2D([], [], marker="s", ls="", color=colours["mesh"],
                          label="mesh, one run"),
               plt.Line2D([], [], marker="*", ls="", color="k", ms=9,
                          label="reference: spectral dt 0.005, 3 seeds (band: its error)")]
    fig.legend(handles=handles, loc="upper center", ncol=3, fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=130)


def print_table(res):
    print("| method | setting | set | dt | CPU s | kappa^R/kappa | dev. (z) | eta | "
          "dev. (z) | slope of R | dev. (z) |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    order = sorted(res["runs"], key=lambda r: (r["set"] != "K_odd", r["method"] != "spectral",
                                               not r["setting"].startswith("reference"),
                                               r["setting"], r["seed"]))
    for r in order:
        cells = []
        for k in QUANTITIES:
            cells.append(f"{r[k]:.3f} +- {r[k + '_error']:.3f}")
            d = r[k + "_deviation"]
            cells.append("-" if not np.isfinite(d) else
                         f"{d:+.3f} ({r[k + '_z']:+.1f})")
        print(f"| {r['method']} | {r['setting']} | {r['set']} | {r['dt']:g} | "
              f"{r['cpu_s']:.0f} | " + " | ".join(cells) + " |")
    for odd, ref in res["reference"].items():
        cells = [f"{ref[k][0]:.3f} +- {ref[k][1]:.3f} | -" for k in QUANTITIES]
        print(f"| spectral | reference: {ref['seeds']} seeds pooled | {odd} | 0.005 | "
              f"{ref['cpu_s']:.0f} (each) | " + " | ".join(cells) + " |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(HERE / "data"))
    ap.add_argument("--figure", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    res = results(load_runs(a.data))
    print_table(res)
    if a.figure:
        figure(res, a.figure)
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(jsonable(res), indent=1) + "\n")


if __name__ == "__main__":
    main()
