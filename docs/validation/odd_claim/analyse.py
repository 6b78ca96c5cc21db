"""The paper's claim on the odd moduli, from the reduced runs in data/ (reduce_run.py).

    python docs/validation/odd_claim/analyse.py [--data DIR] [--compare JSON]
                                                [--figure PNG] [--json OUT]

Near the Aronovitz-Lubensky point K_odd is irrelevant and A_odd marginal (compare.fit.
odd_ratio): R_K = K_odd^R / mu^R ~ q^(+eta_u) and R_A = A_odd^R / mu^R ~ q^0. Each run's
`oddmem fit` gives the slope of its ratio in the exponents' window with its per-run
error and the one-loop RG slope of the same scene in the same window. Per method, box
and set (K_odd, A_odd, even) this script pools the seeds (`pooled`: the mean weighted by
sampled time, its error the larger of the propagated per-run errors and the seeds'
scatter), forms slope(R_K) - slope(R_A) with its z-score against 0 and against the
RG's value in the same windows (the claim: +eta_u = 0.4 asymptotically), and sets eta,
eta_u and theta of the odd sets against the even sheet of the same box. Boxes are
named by their reference edge length (L64: 64 length units). --compare: the
`oddmem compare` verdicts of seed-matched mesh/spectral pairs (compare_pairs.py).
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


def box_of(run):
    """The box's name: its reference edge length along x (L64)."""
    box = run["fit"]["box"]
    return f"L{box['lengths'][0] / box['scale']:.0f}"


def group_order(key):
    """Sort (method, box, set): spectral first, boxes by size, K_odd, A_odd, even."""
    method, box, which = key
    return method != "spectral", int(box[1:]), SETS.index(which)


def run_row(run):
    f = run["fit"]
    row = {"file": run["file"], "method": run["method"], "box": box_of(run),
           "seed": run["seed"], "set": set_of(run), "cpu_s": run.get("cpu_seconds"),
           "sampled_time": f["relaxation_times"]["T"],
           "relaxation_times": f["relaxation_times"]["value"]}
    for e in EXPONENTS:   # JSON null (e.g. no C_u1u2 exponent of an even sheet): NaN
        val = f.get(e) or {}
        for suffix, key in (("", "value"), ("_error", "error"),
                            ("_window_rg", "predicted_window"),
                            ("_asymptotic", "predicted_asymptotic")):
            v = val.get(key)
            row[e + suffix] = math.nan if v is None else v
    if f.get("odd_ratio"):
        s = f["odd_ratio"]["slope"]
        row.update(slope=s["value"], slope_error=s["error"], slope_window_rg=s[
            "predicted_window"], slope_asymptotic=s["predicted_asymptotic"])
    else:
        row.update(slope=math.nan, slope_error=math.nan, slope_window_rg=math.nan,
                   slope_asymptotic=math.nan)
    return row


def pooled(rows, key):
    """The seeds' mean of `key` weighted by their sampled time T (the expected inverse
    variance; a run's own bootstrap error is itself too noisy to weight with): (mean,
    error, chi2/dof of the seeds about it with their per-run errors, weights). The error
    is the larger of the per-run errors propagated, sqrt(sum T^2 e^2) / sum T, and the
    seeds' weighted scatter, sqrt(sum T (v - mean)^2 / ((n - 1) sum T)) (std / sqrt(n)
    for equal T): the scatter of a few seeds is itself uncertain. One seed: its error."""
    ok = [r for r in rows if np.isfinite(r.get(key, math.nan))
          and np.isfinite(r.get(key + "_error", math.nan)) and r[key + "_error"] > 0]
    if not ok:
        return math.nan, math.nan, math.nan, {}
    v = np.array([r[key] for r in ok])
    e = np.array([r[key + "_error"] for r in ok])
    t = np.array([r["sampled_time"] for r in ok], float)
    mean = float(np.sum(t * v) / np.sum(t))
    propagated = float(np.sqrt(np.sum(t ** 2 * e ** 2)) / np.sum(t))
    if v.size == 1:
        return mean, propagated, math.nan, {ok[0]["file"]: 1.0}
    scatter = float(np.sqrt(np.sum(t * (v - mean) ** 2) / ((v.size - 1) * np.sum(t))))
    chi2_dof = float(np.sum((v - mean) ** 2 / e ** 2) / (v.size - 1))
    return mean, max(propagated, scatter), chi2_dof, dict(zip([r["file"] for r in ok], t))


def weighted(rows, key, weights):
    """The mean of `key` (e.g. the RG's window value) with the weights of pooled."""
    pairs = [(r[key], weights[r["file"]]) for r in rows if r["file"] in weights
             and np.isfinite(r.get(key, math.nan))]
    if not pairs:
        return math.nan
    v, w = np.array(pairs).T
    return float(np.sum(w * v) / np.sum(w))


def groups(rows):
    """Per method, box and set: the pooled slope of R and exponents, the RG's window
    values with the same weights, the asymptotic values, seeds and CPU seconds."""
    keys = sorted({(r["method"], r["box"], r["set"]) for r in rows}, key=group_order)
    out = {}
    for k in keys:
        sel = [r for r in rows if (r["method"], r["box"], r["set"]) == k]
        g = {"seeds": len(sel), "cpu_s": float(sum(r["cpu_s"] or 0 for r in sel)),
             "sampled_time": float(sum(r["sampled_time"] for r in sel))}
        for key in ("slope",) + EXPONENTS:
            g[key], g[key + "_error"], g[key + "_chi2_dof"], w = pooled(sel, key)
            g[key + "_window_rg"] = weighted(sel, key + "_window_rg", w)
            g[key + "_asymptotic"] = weighted(sel, key + "_asymptotic", w)
        out["/".join(k)] = g
    return out


def claim(grouped):
    """Per method and box: slope(R_K) - slope(R_A), its error (the two pooled errors in
    quadrature) and z against 0 and against the RG's value in the same windows."""
    out = {}
    for key, k_group in grouped.items():
        method, box, which = key.split("/")
        a_key = f"{method}/{box}/A_odd"
        if which != "K_odd" or a_key not in grouped:
            continue
        a_group = grouped[a_key]
        diff = k_group["slope"] - a_group["slope"]
        err = math.hypot(k_group["slope_error"], a_group["slope_error"])
        rg_diff = k_group["slope_window_rg"] - a_group["slope_window_rg"]
        out[f"{method}/{box}"] = {"difference": diff, "error": err,
                                  "z": diff / err if err > 0 else math.nan,
                                  "rg_window": rg_diff,
                                  "z_rg": (diff - rg_diff) / err if err > 0 else math.nan,
                                  "asymptotic": k_group["slope_asymptotic"]
                                  - a_group["slope_asymptotic"],
                                  "seeds": (k_group["seeds"], a_group["seeds"])}
    return {**out, **combined_claim(out)}


def inverse_variance(items, value, error, rg):
    """(mean, error, RG mean): the inverse-variance mean of the items' `value` (errors
    `error`) and, with the same weights, of their RG window values `rg`."""
    w = np.array([c[error] ** -2.0 for c in items])
    mean = float(np.sum(w * [c[value] for c in items]) / np.sum(w))
    rg_mean = float(np.sum(w * [c[rg] for c in items]) / np.sum(w))
    return mean, float(np.sum(w) ** -0.5), rg_mean


def combined_claim(per_box):
    """The boxes' differences combined per method and over both methods: the
    inverse-variance means of the difference and of its excess over the RG's window
    value (the boxes are independent runs; their windows differ, so the combined
    difference is an average over windows, set against the RG's average over the same)."""
    out = {}
    for method in ("spectral", "mesh", "both"):
        sel = [c for k, c in per_box.items() if method in ("both", k.split("/")[0])]
        if len(sel) < 2:
            continue
        diff, err, rg_diff = inverse_variance(sel, "difference", "error", "rg_window")
        out[f"{method}/all boxes"] = {
            "difference": diff, "error": err, "z": diff / err, "rg_window": rg_diff,
            "z_rg": (diff - rg_diff) / err, "asymptotic": sel[0]["asymptotic"],
            "seeds": (sum(c["seeds"][0] for c in sel), sum(c["seeds"][1] for c in sel))}
    return out


def combined_slopes(grouped):
    """Each odd set's slope of R over all boxes of a method and of both methods: the
    inverse-variance mean of the boxes' pooled slopes and of the RG's window values with
    the same weights, z against 0 and against the RG."""
    out = {}
    for which in ("K_odd", "A_odd"):
        for method in ("spectral", "mesh", "both"):
            sel = [g for k, g in grouped.items() if k.endswith("/" + which)
                   and method in ("both", k.split("/")[0]) and np.isfinite(g["slope"])]
            if len(sel) < 2:
                continue
            slope, err, rg_slope = inverse_variance(sel, "slope", "slope_error",
                                                    "slope_window_rg")
            out[f"{method}/{which}"] = {"slope": slope, "error": err, "z": slope / err,
                                        "rg_window": rg_slope,
                                        "z_rg": (slope - rg_slope) / err,
                                        "asymptotic": sel[0]["slope_asymptotic"],
                                        "boxes": len(sel)}
    return out


def against_even(grouped):
    """eta, eta_u of each odd set minus the even sheet of the same method and box, with
    the pooled errors in quadrature."""
    out = {}
    for key, g in grouped.items():
        method, box, which = key.split("/")
        even = grouped.get(f"{method}/{box}/even")
        if which == "even" or even is None:
            continue
        for e in ("eta", "eta_u"):
            d = g[e] - even[e]
            err = math.hypot(g[e + "_error"], even[e + "_error"])
            out[f"{key}/{e}"] = {"difference": d, "error": err,
                                 "z": d / err if err > 0 else math.nan}
    return out


def between_methods(grouped):
    """Per box and set measured by both methods: mesh minus spectral for the slope of R
    and the window exponents, with the pooled errors in quadrature and z."""
    out = {}
    for key, mesh in grouped.items():
        method, box, which = key.split("/")
        spectral = grouped.get(f"spectral/{box}/{which}")
        if method != "mesh" or spectral is None:
            continue
        for k in ("slope",) + EXPONENTS:
            d = mesh[k] - spectral[k]
            err = math.hypot(mesh[k + "_error"], spectral[k + "_error"])
            if math.isfinite(d):
                out[f"{box}/{which}/{k}"] = {"difference": d, "error": err,
                                             "z": d / err if err > 0 else math.nan}
    return out


def results(runs, verdicts=None):
    rows = [run_row(r) for r in runs]
    grouped = groups(rows)
    return {"runs": rows, "groups": grouped, "claim": claim(grouped),
            "combined_slopes": combined_slopes(grouped),
            "against_even": against_even(grouped),
            "between_methods": between_methods(grouped), "compare": verdicts or {}}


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
    """R_K and R_A against x = q / q_th: seed-pooled points per method and box (colour:
    box; filled circles spectral, open squares mesh), each with the one-loop RG curve
    of its scene (solid spectral, dashed mesh), and the asymptotic slopes as guides."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    edges = np.geomspace(0.05, 2.0, 19)
    boxes = sorted({box_of(r) for r in runs}, key=lambda b: int(b[1:]))
    colours = dict(zip(boxes, plt.cm.viridis(np.linspace(0.0, 0.85, len(boxes)))))
    for ax, which in zip(axes, ("K_odd", "A_odd")):
        sel = [r for r in runs if set_of(r) == which]
        if not sel:
            ax.text(0.5, 0.5, f"no {which} runs in the data", ha="center",
                    transform=ax.transAxes)
        keys = sorted({(r["method"], box_of(r)) for r in sel},
                      key=lambda k: (k[0] != "spectral", int(k[1][1:])))
        for method, box in keys:
            these = [r for r in sel if r["method"] == method and box_of(r) == box]
            x, m, s = binned_ratio(these, edges)
            ok = np.isfinite(m)
            spectral = method == "spectral"
            shift = 1.0 if spectral else 1.03   # keep overlapping error bars apart
            ax.errorbar(x[ok] * shift, m[ok], yerr=s[ok], fmt="o" if spectral else "s",
                        ms=4, color=colours[box], mfc=None if spectral else "none",
                        label=f"{method} {box} ({len(these)} seed{'s' * (len(these) > 1)})")
            big = these[0]
            xr = np.array(big["rg"]["q"]) / big["q_th"]
            ax.plot(xr, np.array(big["rg"][which]) / np.array(big["rg"]["mu"]),
                    "-" if spectral else "--", lw=1, color=colours[box])
        slope = 0.4 if which == "K_odd" else 0.0
        xg = np.array([0.05, 0.25])
        ax.plot(xg, 0.17 * (xg / 0.1) ** slope, ":", color="k", lw=1.5,
                label=f"asymptotic slope {slope:g} (guide)")
        ax.plot([], [], "-", color="grey", lw=1, label="one-loop RG, same scene (spectral)")
        ax.plot([], [], "--", color="grey", lw=1, label="one-loop RG, same scene (mesh)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(0.07, 0.33)
        ax.set_yticks([0.08, 0.1, 0.15, 0.2, 0.25, 0.3])
        ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%.2f"))
        ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("x = q / q_th")
        ax.set_ylabel(f"R = {which}^R(q) / mu^R(q)  (log scale)")
        ax.set_title(f"{which}/mu: predicted asymptotic slope "
                     f"{'+eta_u = 0.4 (irrelevant)' if which == 'K_odd' else '0 (marginal)'}")
        ax.axhline(0.3, color="0.8", lw=0.8, zorder=0)
        ax.text(1.9, 0.303, "bare value 6/20", ha="right", va="bottom", fontsize=7,
                color="0.5")
        if sel:
            ax.legend(fontsize=7, ncol=2, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def _pm(v, err):
    return f"{v:.3f} +- {err:.3f}" if math.isfinite(v) else "-"


def group_table(res):
    lines = ["| method | box | set | seeds | time units | slope of R | error | seeds' "
             "chi2/dof | RG in the window | CPU s |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for key, g in res["groups"].items():
        method, box, which = key.split("/")
        if which == "even":
            continue
        lines.append(f"| {method} | {box} | {which} | {g['seeds']} | {g['sampled_time']:.0f}"
                     f" | {g['slope']:.3f} | {g['slope_error']:.3f} | "
                     f"{g['slope_chi2_dof']:.2f} | {g['slope_window_rg']:.3f} | "
                     f"{g['cpu_s']:.0f} |")
    return lines


def claim_table(res):
    lines = ["| method | box | seeds (K, A) | slope(R_K) - slope(R_A) | error | z (vs 0) | "
             "RG in the windows | z vs RG | asymptotic |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|"]
    for key, c in res["claim"].items():
        method, box = key.split("/")
        lines.append(f"| {method} | {box} | {c['seeds'][0]}, {c['seeds'][1]} | "
                     f"{c['difference']:.3f} | {c['error']:.3f} | {c['z']:+.1f} | "
                     f"{c['rg_window']:.3f} | {c['z_rg']:+.1f} | {c['asymptotic']:g} |")
    return lines


def combined_table(res):
    lines = ["| method | set | boxes | slope of R | error | z (vs 0) | RG in the windows | "
             "z vs RG | asymptotic |", "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for key, c in res["combined_slopes"].items():
        method, which = key.split("/")
        lines.append(f"| {method} | {which} | {c['boxes']} | {c['slope']:.3f} | "
                     f"{c['error']:.3f} | {c['z']:+.1f} | {c['rg_window']:.3f} | "
                     f"{c['z_rg']:+.1f} | {c['asymptotic']:g} |")
    return lines


def exponent_table(res):
    """The window exponents with their fit fields: the seeds' pooled value +- error
    (pooled: per-run bootstrap-over-blocks errors or the seeds' scatter, the larger),
    the RG in the same window (the same weights) and z against it."""
    lines = ["| method | box | set | seeds | eta | RG window | eta_u | RG window | theta "
             "(C_u1u2) | RG window | z vs RG window (eta, eta_u, theta) |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for key, g in res["groups"].items():
        method, box, which = key.split("/")
        cells, zs = [], []
        for e in EXPONENTS:
            cells += [_pm(g[e], g[e + "_error"]), f"{g[e + '_window_rg']:.3f}"
                      if math.isfinite(g[e + "_window_rg"]) else "-"]
            z = (g[e] - g[e + "_window_rg"]) / g[e + "_error"]
            zs.append(f"{z:+.1f}" if math.isfinite(z) else "-")
        lines.append(f"| {method} | {box} | {which} | {g['seeds']} | " + " | ".join(cells)
                     + f" | {', '.join(zs)} |")
    return lines


def even_table(res):
    lines = ["| method | box | set | eta - eta(even) | z | eta_u - eta_u(even) | z |",
             "|---|---|---|---:|---:|---:|---:|"]
    keys = sorted({k.rsplit("/", 1)[0] for k in res["against_even"]},
                  key=lambda k: group_order(tuple(k.split("/"))))
    for key in keys:
        d = {e: res["against_even"][f"{key}/{e}"] for e in ("eta", "eta_u")}
        lines.append(f"| {' | '.join(key.split('/'))} | " + " | ".join(
            f"{_pm(d[e]['difference'], d[e]['error'])} | {d[e]['z']:+.1f}"
            for e in ("eta", "eta_u")) + " |")
    return lines


def methods_table(res):
    lines = ["| box | set | quantity | mesh - spectral | z |", "|---|---|---|---:|---:|"]
    for key, d in res["between_methods"].items():
        box, which, k = key.split("/")
        name = {"slope": "slope of R", "u1u2": "theta"}.get(k, k)
        lines.append(f"| {box} | {which} | {name} | {_pm(d['difference'], d['error'])} | "
                     f"{d['z']:+.1f} |")
    return lines


def compare_table(res):
    lines = ["| box | set | seed | verdict | max abs z | z* | tests | max abs z: C_ff, "
             "C_u1u1, C_u1u2, C_u2u2 | mesh / spectral, q <= 0.45: C_ff, C_u1u1, C_u1u2, "
             "C_u2u2 |", "|---|---|---:|---|---:|---:|---:|---|---|"]
    obs = ("ff", "u1u1", "u1u2", "u2u2")
    for key, v in res["compare"].items():
        box, which, seed = key.split("/")
        per = ", ".join(f"{v['max_abs_z'].get(o, math.nan):.1f}" for o in obs)
        ratio = ", ".join(f"{v['low_q_ratio'][o][0]:.3f} +- {v['low_q_ratio'][o][1]:.3f}"
                          if o in v["low_q_ratio"] and (o != "u1u2" or which != "even")
                          else "-" for o in obs)   # an even sheet has no C_u1u2 signal
        lines.append(f"| {box} | {which} | {seed} | {'AGREE' if v['agree'] else 'DISAGREE'}"
                     f" | {v['max_abs_z_all']:.2f} | {v['z_threshold']:.2f} | "
                     f"{v['n_tests']} | {per} | {ratio} |")
    return lines


def print_tables(res):
    for table in (group_table, claim_table, combined_table, exponent_table, even_table,
                  methods_table,
                  compare_table):
        print("\n".join(table(res)) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(HERE / "data"))
    ap.add_argument("--compare", default=None,
                    help="the verdicts of compare_pairs.py (default: none)")
    ap.add_argument("--figure", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    runs = load_runs(a.data)
    verdicts = json.loads(pathlib.Path(a.compare).read_text()) if a.compare else None
    res = results(runs, verdicts)
    print_tables(res)
    if a.figure:
        figure([r for r in runs if set_of(r) != "even"], a.figure)
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(jsonable(res), indent=1) + "\n")


if __name__ == "__main__":
    main()
