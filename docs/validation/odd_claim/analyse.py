"""The paper's claim on the odd moduli, from the reduced runs in data/ (reduce_run.py).

    python docs/validation/odd_claim/analyse.py [--data DIR] [--figure PNG] [--json OUT]

Near the Aronovitz-Lubensky point K_odd is irrelevant and A_odd marginal (compare.fit.
odd_ratio): R_K = K_odd^R / mu^R ~ q^(+eta_u) and R_A = A_odd^R / mu^R ~ q^0. Each run's
`oddmem fit` gives the slope of its ratio in the exponents' window with its per-run
error and the one-loop RG slope of the same scene in the same window. Per method, box
and set (K_odd, A_odd, even) this script pools the seeds (mean, and the seed standard
error std / sqrt(n)), forms slope(R_K) - slope(R_A) with its z-score against 0 and
against the RG's value in the same window (the claim: about +eta_u = 0.4
asymptotically; its error the larger of the seed error and the per-run errors over
sqrt(n), since the spread of a few seeds is itself uncertain), and sets eta,
eta_u and theta of the odd sets against the even sheet of the same box.
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib

import numpy as np

from oddmem.jsonsafe import jsonable

HERE = pathlib.Path(__file__).parent
SETS = ("K_odd", "A_odd", "even")
EXPONENTS = ("eta", "eta_u", "u1u2")


def load_runs(data=HERE / "data"):
    return [json.loads(p.read_text()) for p in sorted(pathlib.Path(data).glob("*.json"))]


def set_of(run):
    ratio = run["fit"].get("odd_ratio")
    return "even" if ratio is None else ratio["odd_modulus"]


def run_row(run):
    f = run["fit"]
    row = {"file": run["file"], "method": run["method"], "box": "x".join(map(str, run["n"])),
           "seed": run["seed"], "set": set_of(run), "cpu_s": run.get("cpu_seconds"),
           "relaxation_times": f["relaxation_times"]["value"]}
    for e in EXPONENTS:   # JSON null (e.g. no C_u1u2 exponent of an even sheet): NaN
        val = f.get(e) or {}
        for suffix, key in (("", "value"), ("_error", "error"),
                            ("_window_rg", "predicted_window")):
            v = val.get(key)
            row[e + suffix] = math.nan if v is None else v
    if f.get("odd_ratio"):
        s = f["odd_ratio"]["slope"]
        row.update(slope=s["value"], slope_error=s["error"], slope_window_rg=s[
            "predicted_window"], slope_asymptotic=s["predicted_asymptotic"])
    return row


def seed_mean(rows, key):
    """(mean, seed standard error, n): NaN error with one seed."""
    v = np.array([r[key] for r in rows if np.isfinite(r.get(key, math.nan))])
    if v.size == 0:
        return math.nan, math.nan, 0
    err = float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan
    return float(v.mean()), err, int(v.size)


def groups(rows):
    keys = sorted({(r["method"], r["box"], r["set"]) for r in rows})
    out = {}
    for k in keys:
        sel = [r for r in rows if (r["method"], r["box"], r["set"]) == k]
        g = {"seeds": len(sel), "cpu_s": float(sum(r["cpu_s"] or 0 for r in sel))}
        for key in ("slope", "slope_window_rg") + EXPONENTS:
            g[key], g[key + "_seed_error"], _ = seed_mean(sel, key)
        g["per_run_slope_error"] = seed_mean(sel, "slope_error")[0]
        out["/".join(k)] = g
    return out


def claim(grouped):
    """Per method and box: slope(R_K) - slope(R_A), its seed error and z; the RG's."""
    out = {}
    for key, k_group in grouped.items():
        method, box, which = key.split("/")
        a_key = f"{method}/{box}/A_odd"
        if which != "K_odd" or a_key not in grouped:
            continue
        a_group = grouped[a_key]
        diff = k_group["slope"] - a_group["slope"]
        seed_err = math.hypot(k_group["slope_seed_error"], a_group["slope_seed_error"])
        # with a few seeds their spread is itself uncertain: the per-run errors / sqrt(n)
        # too, and z against the larger of the two
        run_err = math.hypot(k_group["per_run_slope_error"] / math.sqrt(k_group["seeds"]),
                             a_group["per_run_slope_error"] / math.sqrt(a_group["seeds"]))
        err = max(seed_err, run_err) if math.isfinite(seed_err) else run_err
        rg_diff = k_group["slope_window_rg"] - a_group["slope_window_rg"]
        out[f"{method}/{box}"] = {"difference": diff, "seed_error": seed_err,
                                  "per_run_error": run_err, "error": err,
                                  "z": diff / err if err > 0 else math.nan,
                                  "rg_window": rg_diff,
                                  "z_rg": (diff - rg_diff) / err if err > 0 else math.nan,
                                  "asymptotic": 0.4}
    return out


def against_even(grouped):
    """eta, eta_u, theta of each odd set minus the even sheet of the same method and box."""
    out = {}
    for key, g in grouped.items():
        method, box, which = key.split("/")
        even = grouped.get(f"{method}/{box}/even")
        if which == "even" or even is None:
            continue
        for e in ("eta", "eta_u"):
            d = g[e] - even[e]
            err = math.hypot(g[e + "_seed_error"], even[e + "_seed_error"])
            out[f"{key}/{e}"] = {"difference": d, "error": err,
                                 "z": d / err if err > 0 else math.nan}
    return out


def results(runs):
    rows = [run_row(r) for r in runs]
    grouped = groups(rows)
    return {"runs": rows, "groups": grouped, "claim": claim(grouped),
            "against_even": against_even(grouped)}


def binned_ratio(runs, edges):
    """Seed-pooled R(q) in bins of x = q / q_th: (x, mean, error) from each run's per-q
    values (inverse-variance within a run, then the mean over runs)."""
    per_run = []
    for run in runs:
        o = run["fit"]["odd_ratio"]
        x = np.array(o["q"]) / run["q_th"]
        v, e = np.array(o["value"], float), np.array(o["error"], float)
        idx = np.digitize(x, edges) - 1
        m, s = np.full(len(edges) - 1, np.nan), np.full(len(edges) - 1, np.nan)
        for b in range(len(edges) - 1):
            ok = (idx == b) & np.isfinite(v) & np.isfinite(e) & (e > 0)
            if ok.any():
                w = 1 / e[ok] ** 2
                m[b], s[b] = np.sum(w * v[ok]) / np.sum(w), np.sum(w) ** -0.5
        per_run.append((m, s))
    m = np.nanmean([p[0] for p in per_run], 0)
    s = np.sqrt(np.nansum([p[1] ** 2 for p in per_run], 0)) / len(per_run)
    return np.sqrt(edges[1:] * edges[:-1]), m, s


def figure(runs, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    edges = np.geomspace(0.02, 2.0, 22)
    markers = {"spectral": "o", "mesh": "s"}
    for ax, which in zip(axes, ("K_odd", "A_odd")):
        sel = [r for r in runs if set_of(r) == which]
        if not sel:
            ax.text(0.5, 0.5, f"no {which} runs in the data", ha="center",
                    transform=ax.transAxes)
        for method, box in sorted({(r["method"], tuple(r["n"])) for r in sel}):
            these = [r for r in sel if r["method"] == method and tuple(r["n"]) == box]
            x, m, s = binned_ratio(these, edges)
            ok = np.isfinite(m)
            ax.errorbar(x[ok], m[ok], yerr=s[ok], fmt=markers[method], ms=4,
                        mfc="none" if method == "mesh" else None,
                        label=f"{method} {box[0]}x{box[1]} ({len(these)} seed{'s' * (len(these) > 1)})")
            big = these[0]
            xr = np.array(big["rg"]["q"]) / big["q_th"]
            ax.plot(xr, np.array(big["rg"][which]) / np.array(big["rg"]["mu"]), lw=1,
                    label=f"one-loop RG, {method} {box[0]}x{box[1]}")
        ax.set_xscale("log")
        ax.set_xlabel("x = q / q_th")
        ax.set_ylabel(f"R = {which}^R(q) / mu^R(q)")
        ax.set_title(f"{which}: predicted slope {'+eta_u = 0.4' if which == 'K_odd' else '0'}"
                     " (asymptotic)")
        if sel:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def print_tables(res):
    print("| method | box | set | seeds | slope of R | seed error | mean per-run error | "
          "RG in the window | eta | eta_u | theta | CPU s |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for key, g in res["groups"].items():
        method, box, which = key.split("/")
        print(f"| {method} | {box} | {which} | {g['seeds']} | {g['slope']:.3f} | "
              f"{g['slope_seed_error']:.3f} | {g['per_run_slope_error']:.3f} | "
              f"{g['slope_window_rg']:.3f} | {g['eta']:.3f} +- {g['eta_seed_error']:.3f} | "
              f"{g['eta_u']:.3f} +- {g['eta_u_seed_error']:.3f} | {g['u1u2']:.3f} | "
              f"{g['cpu_s']:.0f} |")
    print("\n| method | box | slope(R_K) - slope(R_A) | seed error | per-run errors / sqrt(n) "
          "| z (vs 0) | RG in the window | z vs RG | asymptotic |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for key, c in res["claim"].items():
        method, box = key.split("/")
        print(f"| {method} | {box} | {c['difference']:.3f} | {c['seed_error']:.3f} | "
              f"{c['per_run_error']:.3f} | {c['z']:+.1f} | {c['rg_window']:.3f} | "
              f"{c['z_rg']:+.1f} | {c['asymptotic']} |")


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
        figure([r for r in runs if set_of(r) != "even"], a.figure)
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(jsonable(res), indent=1) + "\n")


if __name__ == "__main__":
    main()
