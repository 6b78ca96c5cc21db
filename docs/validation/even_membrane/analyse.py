"""The even membrane's eta and eta_u from both methods, from the reduced runs in data/.

    python docs/validation/even_membrane/analyse.py [--figure PNG] [--json OUT]

For each method, all its runs (every box size and seed) are fitted at once with the
crossover form

    kappa^R(q) = kappa_0 (1 + (q_c / q)^eta),   1 / mu^R(q) = (1 / mu_0) (1 + (q_u / q)^eta_u)

(least squares in ln kappa^R, each bin weighted by its block error), on the bins with
x = q / q_th <= X_MAX and, for the mesh, q below `oddmem fit`'s q_lattice (where the
harmonic lattice corrections stay below 2 %). The asymptotic exponents are eta and eta_u: the form is a pure
power law at q << q_c, with the constant as the leading correction. Errors: the
delete-one-run jackknife (each run is one seed of one box, so this is the seed-to-seed
error, including what a single large box contributes), next to the fit's covariance
error scaled by sqrt(chi2/dof) where that exceeds 1. Systematics: X_MAX = 0.3 and 1.0,
and the mesh's lattice cap doubled. The fit is `compare.fit.crossover.
asymptotic_exponents`, the same as `oddmem fit --crossover RUN.h5 ...` on the run files.
Prints the tables that docs/validation/even_membrane.md quotes.
"""
from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

from compare.fit.crossover import SYSTEMATICS, asymptotic_exponents, binned_modulus
from oddmem.jsonsafe import jsonable

HERE = pathlib.Path(__file__).parent
COMPENSATE = 0.795  # the figure's compensating exponent: Troster's eta
REFERENCE = {"Troster FMC": 0.795, "SCSA": 0.821, "NPRG": 0.85}


def load_runs(data=HERE / "data"):
    """The reduced runs, ordered by method, box and seed."""
    runs = [json.loads(p.read_text()) for p in pathlib.Path(data).glob("*.json")]
    return sorted(runs, key=lambda r: (r["method"], r["n"][0], r["seed"]))


def run_row(run):
    f = run["fit"]
    eta, rt = f["eta"], f["relaxation_times"]
    return {"method": run["method"], "n": "x".join(map(str, run["n"])), "seed": run["seed"],
            "dt": run["dt"], "cpu_s": run.get("cpu_seconds"),
            "window_x": [w / f["q_th"] for w in f["window"]],
            "eta": eta["value"], "eta_error": eta["error"], "eta_error_kind": eta["error_kind"],
            "eta_window_rg": eta["predicted_window"], "z": eta["z"],
            "eta_u": f["eta_u"]["value"], "eta_u_error": f["eta_u"]["error"],
            "eta_u_window_rg": f["eta_u"]["predicted_window"],
            "relaxation_times": rt["value"], "pressure": run["pressure"],
            **{f"eta_{k}": f["systematics"][k]["value"]
               for k in ("tension_free", "window_0.2", "window_0.4")}}


def size_rows(rows):
    """Window eta per (method, box): seed mean, seed standard error, mean per-run error."""
    out = []
    for key in sorted({(r["method"], r["n"]) for r in rows}, key=lambda k: (k[0], int(
            k[1].split("x")[0]))):
        sel = [r for r in rows if (r["method"], r["n"]) == key]
        v = np.array([r["eta"] for r in sel])
        out.append({"method": key[0], "n": key[1], "seeds": len(sel), "eta": float(v.mean()),
                    "seed_error": float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1
                    else float("nan"),
                    "per_run_error": float(np.mean([r["eta_error"] for r in sel])),
                    "eta_window_rg": float(np.mean([r["eta_window_rg"] for r in sel])),
                    **{k: float(np.mean([r[k] for r in sel]))
                       for k in ("eta_tension_free", "eta_window_0.2", "eta_window_0.4")},
                    "cpu_s": float(sum(r["cpu_s"] or 0 for r in sel))})
    return out


# x from, to 2x: from the 128^2 box's q_min (l_th / 128 = 0.01375) to 0.22; both ends
# inclusive to 0.1 % (the shells at q_min, 2 q_min, 4 q_min ... sit on them)
LOCAL_WINDOWS = tuple(0.01375 * 2 ** (k / 2) for k in range(9))


def run_local_slope(run, x0):
    """(slope, its error) of ln kappa^R against ln x over [x0, 2 x0] (weighted least
    squares on the run's bins; NaN with fewer than 3 bins there)."""
    x, v, rel = binned_modulus(run, "eta")
    m = (x >= x0 * (1 - 1e-3)) & (x <= 2 * x0 * (1 + 1e-3))
    if m.sum() < 3:
        return np.nan, np.nan
    p, cov = np.polyfit(np.log(x[m]), np.log(v[m]), 1, w=1 / rel[m], cov="unscaled")
    return -p[0], float(np.sqrt(cov[0, 0]))


def local_slopes(runs):
    """Per method, box and window [x0, 2 x0]: the local exponent -d ln kappa^R / d ln x,
    mean over the seeds with the seed standard error (one seed: its fit error)."""
    out = []
    for method, n in sorted({(r["method"], r["n"][0]) for r in runs}):
        sel = [r for r in runs if r["method"] == method and r["n"][0] == n]
        for x0 in LOCAL_WINDOWS:
            vals = [run_local_slope(r, x0) for r in sel]
            v = np.array([a for a, _ in vals if np.isfinite(a)])
            if v.size == 0:
                continue
            err = (v.std(ddof=1) / np.sqrt(v.size) if v.size > 1 else
                   [e for a, e in vals if np.isfinite(a)][0])
            out.append({"method": method, "n": n, "x_from": x0, "x_to": 2 * x0,
                        "slope": float(v.mean()), "error": float(err), "seeds": int(v.size)})
    return out


def print_tables(res):
    rows, sizes, results = res["runs"], res["sizes"], res["asymptotic"]
    print("| method | box | x from | to | local exponent | error | seeds |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for r in res["local_slopes"]:
        print(f"| {r['method']} | {r['n']} | {r['x_from']:.3f} | {r['x_to']:.3f} | "
              f"{r['slope']:.3f} | {r['error']:.3f} | {r['seeds']} |")
    print()
    print("| method | box | seed | dt | window x | T / tau_f | eta (window) | its RG | eta_u "
          "(window) | its RG | CPU s |")
    print("|---|---|---:|---:|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['method']} | {r['n']} | {r['seed']} | {r['dt']:g} | "
              f"{r['window_x'][0]:.3f}-{r['window_x'][1]:.2f} | {r['relaxation_times']:.0f} | "
              f"{r['eta']:.3f} +- {r['eta_error']:.3f} | {r['eta_window_rg']:.3f} | "
              f"{r['eta_u']:.3f} +- {r['eta_u_error']:.3f} | {r['eta_u_window_rg']:.3f} | "
              f"{r['cpu_s'] or float('nan'):.0f} |")
    print("\n| method | box | seeds | eta (window), seed mean | seed error | mean per-run "
          "error | RG in the window | tension free | window end 0.2 q_th | 0.4 q_th | CPU s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for s in sizes:
        print(f"| {s['method']} | {s['n']} | {s['seeds']} | {s['eta']:.3f} | "
              f"{s['seed_error']:.3f} | {s['per_run_error']:.3f} | {s['eta_window_rg']:.3f} "
              f"| {s['eta_tension_free']:.3f} | {s['eta_window_0.2']:.3f} | "
              f"{s['eta_window_0.4']:.3f} | {s['cpu_s']:.0f} |")
    print("\n| method | exponent | value | jackknife error | fit error | chi2/dof | points | "
          "RG, same fit | z vs RG | z vs 0.795(10) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for key, r in results.items():
        method, obs = key.split("/")
        z = (r["exponent"] - 0.795) / np.hypot(r["error"], 0.010) if obs == "eta" else np.nan
        print(f"| {method} | {obs} | {r['exponent']:.3f} | {r['error']:.3f} | "
              f"{r['fit_error']:.3f} | {r['chi2_dof']:.2f} | {r['n_points']} | "
              f"{r['predicted_window']:.3f} | {r['z']:+.1f} | {z:+.1f} |")
    print("\n| method | exponent | " + " | ".join(name for name, *_ in SYSTEMATICS) + " |")
    print("|---|---|" + "---:|" * len(SYSTEMATICS))
    for key, r in results.items():
        method, obs = key.split("/")
        cells = [f"{v['value']:.3f} +- {v['error']:.3f}" if "value" in v else "too few points"
                 for v in r["systematics"].values()]
        print(f"| {method} | {obs} | " + " | ".join(cells) + " |")


def figure(runs, results, path, slopes=()):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    sizes = sorted({(r["method"], r["n"][0]) for r in runs})
    markers = {"spectral": "o", "mesh": "s"}
    cmap = plt.get_cmap("viridis")
    ns = sorted({n for _, n in sizes})
    for method, n in sizes:
        sel = [r for r in runs if r["method"] == method and r["n"][0] == n]
        bins = [binned_modulus(r, "eta") for r in sel]
        x = bins[0][0]
        m = min(len(b[0]) for b in bins)
        v = np.mean([b[1][:m] for b in bins], 0)
        err = np.sqrt(np.sum([(b[1][:m] * b[2][:m]) ** 2 for b in bins], 0)) / len(bins)
        x = x[:m]
        color = cmap(ns.index(n) / max(len(ns) - 1, 1))
        label = f"{method} {n}x{sel[0]['n'][1]} ({len(sel)} seed{'s' * (len(sel) > 1)})"
        for ax, comp in ((axes[0], 1.0), (axes[1], x ** COMPENSATE)):
            ax.errorbar(x, v * comp, yerr=err * comp, fmt=markers[method], ms=3.5, color=color,
                        mfc="none" if method == "mesh" else color, lw=0.8, label=label)
    for method, ls in (("spectral", "-"), ("mesh", "--")):
        if f"{method}/eta" not in results:
            continue
        r = results[f"{method}/eta"]
        xx = np.geomspace(0.01, r["x_max"], 50)
        curve = r["amplitude"] * xx ** -r["exponent"]
        lab = (f"{method}: eta = {r['exponent']:.3f} +- {r['error']:.3f} "
               f"(power law, x <= {r['x_max']:g}, from {r['q_min_multiple']:g} q_min)")
        axes[0].plot(xx, curve, "k" + ls, lw=1.2, label=lab)
        axes[1].plot(xx, curve * xx ** COMPENSATE, "k" + ls, lw=1.2, label=lab)
        axes[2].fill_between(xx, r["exponent"] - r["error"], r["exponent"] + r["error"],
                             color="0.3" if method == "spectral" else "0.7", alpha=0.5,
                             label=f"{method} fit +- its error")
    big = max((r for r in runs if r["method"] == "spectral"), key=lambda r: r["n"][0],
              default=None)
    if big is not None:
        xr = np.array(big["rg"]["q"]) / big["q_th"]
        axes[0].plot(xr, big["rg"]["kappa"], color="tab:red", lw=1,
                     label=f"one-loop RG, {big['n'][0]}^2 box")
        axes[2].plot(xr[1:-1], big["rg"]["eta_local"][1:-1], color="tab:red", lw=1,
                     label=f"one-loop RG, {big['n'][0]}^2 box")
    for r in slopes:
        color = cmap(ns.index(r["n"]) / max(len(ns) - 1, 1))
        axes[2].errorbar(np.sqrt(r["x_from"] * r["x_to"]), r["slope"], yerr=r["error"],
                         fmt=markers[r["method"]], color=color, ms=4,
                         mfc="none" if r["method"] == "mesh" else color)
    for name, val in REFERENCE.items():
        axes[2].axhline(val, color="0.6", lw=0.8, ls=":")
        axes[2].text(0.25, val + 0.004, f"{name} {val}", fontsize=7, color="0.4")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("x = q / q_th")
    axes[0].set_yscale("log")
    axes[1].set_yscale("log")
    axes[0].set_ylabel("kappa^R(q) / kappa")
    axes[1].set_ylabel(f"(kappa^R / kappa) x^{COMPENSATE}")
    axes[2].set_ylabel("local exponent -d ln kappa^R / d ln q")
    axes[2].set_ylim(0.3, 1.05)
    axes[0].set_title("renormalised bending rigidity")
    axes[1].set_title(f"compensated: flat where kappa^R ~ q^-{COMPENSATE}")
    axes[2].set_title("local exponent: data on [x, 2x] (points), fits")
    axes[0].legend(fontsize=6, loc="lower left")
    axes[1].legend(fontsize=6.5, loc="lower left")
    axes[1].set_ylim(0.2, 1.2)
    axes[2].legend(fontsize=7, loc="lower left")
    fig.suptitle("Even membrane, kappa = kT = 1, lam = mu = 20 (continuum), zero pressure, "
                 "Fourier-accelerated, both methods; seeds pooled per box", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def rg_modulus(run, key):
    """q -> the run's one-loop RG kappa^R ("kappa") or 1 / mu^R ("mu"), interpolated in
    ln q on the reduced curve (reduce_run.py: 60 points from 0.55 q_min to q_max)."""
    lq, val = np.log(run["rg"]["q"]), np.log(run["rg"][key])
    sign = -1.0 if key == "mu" else 1.0
    return lambda q: np.exp(sign * np.interp(np.log(q), lq, val))


def results(runs):
    """{"runs": per-run rows, "sizes": per-box seed means, "asymptotic": {"METHOD/eta",
    "METHOD/eta_u": the crossover fits}}: what results.json holds."""
    rows = [run_row(r) for r in runs]
    asymptotic = {}
    for method in sorted({r["method"] for r in runs}):
        sel = [r for r in runs if r["method"] == method]
        fits = asymptotic_exponents(sel, predicted={"eta": [rg_modulus(r, "kappa") for r in sel],
                                                    "eta_u": [rg_modulus(r, "mu") for r in sel]})
        asymptotic.update({f"{method}/{e}": res for e, res in fits.items()})
    return {"runs": rows, "sizes": size_rows(rows), "asymptotic": asymptotic,
            "local_slopes": local_slopes(runs)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(HERE / "data"))
    ap.add_argument("--figure", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    runs = load_runs(a.data)
    res = results(runs)
    print_tables(res)
    if a.figure:
        figure(runs, res["asymptotic"], a.figure, res["local_slopes"])
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(jsonable(res), indent=1) + "\n")


if __name__ == "__main__":
    main()
