"""`oddmem theory | fit | plot | compare` and the `run --show` summary (DESIGN 4.3).

Each command returns an exit code; `--json` prints exactly one JSON object on stdout.
"""
from __future__ import annotations

import json
import math
import os
import sys

import numpy as np

from oddmem.errors import EXIT_DISAGREE, EXIT_OK, InputError, StorageError
from oddmem.paths import check_figure_path
from oddmem.scene import load_scene

from . import measure, rg
from . import theory as th_
from .agreement import load_run, partial_note
from .fit import bound_warnings, fit_exponents


def _clean(x):
    """JSON-safe: arrays to lists, nan/inf to None."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def thermal(m):
    """l_th (SI Eq. S106, cited as "(S105)" in the main text; the paper's figure
    definition), its classical and adiabatic variants, and q_th = 2 pi / l_th. Falls back
    to the adiabatic form where S106's bracket is not positive."""
    l_odd = th_.thermal_length_odd(m.kappa, m.kT, m.lam, m.mu, m.K_odd, m.A_odd, m.D,
                                      m.D_f) if m.kT > 0 else float("inf")
    l_ad = th_.thermal_length_adiabatic(m.kappa, m.kT, m.lam, m.mu, m.K_odd, m.A_odd) \
        if m.kT > 0 else float("inf")
    l_cl = th_.thermal_length_classical(m.kappa, m.kT, m.lam, m.mu) \
        if m.kT > 0 else float("inf")
    l_th = l_odd if math.isfinite(l_odd) else l_ad
    return {"l_th": l_th, "q_th": th_.q_thermal(l_th), "l_th_classical": l_cl,
            "l_th_adiabatic": l_ad, "l_th_S105": l_odd,
            "q_th_definition": "q_th = 2 pi / l_th, l_th from SI Eq. S105 (mu_odd read as mu)"}


def scene_q(scene):
    """The scene's own q > 0 along (q, 0): 2 pi fftfreq of the box (mesh: a = 1)."""
    (lx, ly), (hx, hy) = scene.box_lengths, scene.grid_spacing
    a = max(hx, hy) if scene.run.method == "spectral" else 1.0
    qx = 2 * np.pi * np.fft.fftfreq(scene.domain.n[0], hx)
    return np.sort(qx[qx > 0]), lx * ly, math.pi / a


def theory_report(scene):
    m = th_.Moduli.from_scene(scene)
    q, area, cutoff = scene_q(scene)
    th = thermal(m)
    cuts = th_.inplane_qcut(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, area)
    harmonic = {"q": q, "ff": th_.flexural_covariance(q ** 2, m.kappa, m.kT, m.D_f, m.L_f,
                                                          area, m.sigma0), **cuts}
    out = {**th, "exponents": th_.predicted_exponents(m.codim, m.K_odd, m.A_odd),
           "harmonic": harmonic, "area": area,
           "moduli": {"lam": m.lam, "mu": m.mu, "kappa": m.kappa, "K_odd": m.K_odd,
                      "A_odd": m.A_odd, "kT": m.kT, "codim": m.codim, "fd": m.fd},
           "Y": th_.young_modulus(m.lam, m.mu),
           "Y_odd": th_.bending_young_modulus(m.lam, m.mu, m.K_odd, m.A_odd)}
    fp = rg.fixed_point(m.codim)
    out["fixed_point"] = {"lam": fp.x[0], "mu": fp.x[1], "eta": fp.eta, "eta_u": fp.eta_u,
                          "eigenvalues": fp.eigenvalues, "K_odd_eigenvalue": fp.K_eigenvalue,
                          "A_odd_eigenvalue": fp.A_eigenvalue,
                          "units": "kT m / (kappa^2 Lambda^2)"}
    if m.fd and m.kT > 0:
        try:
            flow = rg.scene_flow(m, cutoff, math.sqrt(area))
            out["rg"] = {**rg.predicted_spectra(flow, q, area), "sigma0": flow.moduli.sigma0,
                         "cutoff": cutoff}
        except (FloatingPointError, ValueError) as err:
            out["rg"] = {"error": str(err)}
    return m, out


def theory(args):
    scene = load_scene(args.scene)
    m, out = theory_report(scene)
    if args.json:
        print(json.dumps(_clean(out)))
        return EXIT_OK
    ex = out["exponents"]
    print(f"scene {args.scene}: lam={m.lam:g} mu={m.mu:g} kappa={m.kappa:g} K_odd={m.K_odd:g} "
          f"A_odd={m.A_odd:g} kT={m.kT:g} d_c={m.codim} FD={m.fd}")
    print(f"l_th (S105) = {out['l_th']:.6g}   classical = {out['l_th_classical']:.6g}   "
          f"adiabatic (Y_odd) = {out['l_th_adiabatic']:.6g}")
    print(f"q_th = 2 pi / l_th = {out['q_th']:.6g}")
    print(f"predicted: eta = {ex['eta']:.4g}  eta_u = {ex['eta_u']:.4g}  "
          f"C_u1u2 exponent = {ex['u1u2']}")
    fp = out["fixed_point"]
    print(f"AL fixed point (d_c={m.codim}): mu* = {fp['mu']:.6g}, lam* = {fp['lam']:.6g}, "
          f"eigenvalues {np.round(fp['eigenvalues'], 6).tolist()}")
    rgc = out.get("rg", {})
    if "sigma0" in rgc:
        print(f"RG: stress tuned to vanish at the box scale: sigma0 = {rgc['sigma0']:.4g}")
    h = out["harmonic"]
    cols = ["q", "ff", "u1u1", "u1u2", "u2u2"]
    print("harmonic (q, 0) curves" + (" and RG ff_RG, u1u1_RG" if "ff" in rgc else ""))
    print("  ".join(f"{c:>11s}" for c in cols + (["ff_RG", "u1u1_RG"] if "ff" in rgc else [])))
    for i in range(len(h["q"])):
        row = [h[c][i] for c in cols] + ([rgc["ff"][i], rgc["u1u1"][i]] if "ff" in rgc else [])
        print("  ".join(f"{v:11.4e}" for v in row))
    return EXIT_OK


def fit_report(path, window=None):
    """(run, result) of `oddmem fit`; result["warnings"] lists exponents that ended at
    their fit bounds and says when the file is partial (an unfinished run)."""
    run = load_run(path, purpose="fit")
    m = run.moduli
    th = thermal(m)
    sp = measure.radial_spectrum(run)
    check_window(window, sp.q)
    res = fit_exponents(sp, m, run.area, th["q_th"], window=window, q_iso=sp.q.max())
    lo, hi = res["window"]
    axis = measure.axis_spectrum(run)
    eff = measure.effective_moduli(axis, m, run.area, sigma=res["tension"]["value"]
                                   if math.isfinite(res["tension"]["value"]) else 0.0)
    res.update(l_th=th["l_th"], method=run.method, file=str(path),
               n_samples=run.data.n_samples,
               effective_moduli={k: v for k, v in eff.items()},
               bare={"lam": m.lam, "mu": m.mu, "kappa": m.kappa, "K_odd": m.K_odd,
                     "A_odd": m.A_odd})
    note = partial_note(run)
    res["partial"] = note is not None
    res["warnings"] = bound_warnings(res) + ([note.removeprefix("note: ")] if note else [])
    return run, res


FIT_MIN_POINTS = 4   # the C_ff model's 3 parameters + 1 (compare.fit)


def check_window(window, q):
    """`--window QMIN QMAX`: 0 < QMIN < QMAX and at least FIT_MIN_POINTS measured |q|
    inside (InputError naming --window otherwise)."""
    if window is None:
        return
    lo, hi = window
    if not (0 < lo < hi and math.isfinite(hi)):
        raise InputError("--window", f"needs 0 < QMIN < QMAX (got {lo:g} {hi:g})")
    inside = int(np.sum((q >= lo * (1 - 1e-12)) & (q <= hi * (1 + 1e-12))))
    if inside < FIT_MIN_POINTS:
        raise InputError("--window", f"[{lo:g}, {hi:g}] holds {inside} of the run's |q| "
                         f"(from {q.min():.4g} to {q.max():.4g}); the fits need at least "
                         f"{FIT_MIN_POINTS}")


def fit(args):
    _, res = fit_report(args.file, args.window)
    if args.json:
        print(json.dumps(_clean(res)))
        return EXIT_OK
    for w in res["warnings"]:
        print(f"** warning: {w}")
    print(f"{res['file']} ({res['method']}, {res['n_samples']} samples, "
          f"{res['n_blocks']} blocks)")
    print(f"q_th = {res['q_th']:.5g}; fit window q in [{res['window'][0]:.4g}, "
          f"{res['window'][1]:.4g}]" + (" (extended: fewer than 5 points below q_th)"
                                        if res["window_extended"] else ""))
    pred = res["predicted"]
    print(f"{'quantity':>10s} {'measured':>10s} {'error':>9s} {'predicted':>10s} "
          f"{'chi2/dof':>9s} {'p':>7s}")
    for key, fk in (("eta", "ff"), ("eta_u", "u1u1"), ("u1u2", "u1u2"), ("tension", "ff")):
        v = res[key]
        f = res["fits"].get(fk, {})
        p = pred.get(key) if key != "tension" else 0.0
        print(f"{key:>10s} {v['value']:10.4g} {v['error']:9.3g} "
              f"{'-' if p is None else format(p, '.4g'):>10s} "
              f"{f.get('chi2_dof', float('nan')):9.3g} {f.get('p_value', float('nan')):7.3g}"
              + ("  AT BOUND" if v.get("at_bound") else ""))
    eff = res["effective_moduli"]
    print("effective moduli along (q, 0) (kappa^R with the tension term removed):")
    names = ["q", "kappa", "lam", "mu", "K_odd", "A_odd"]
    print("  ".join(f"{n:>10s}" for n in names))
    for i in range(min(len(eff["q"]), 12)):
        print("  ".join(f"{eff[n][i]:10.4g}" for n in names))
    return EXIT_OK


def plot_entry(path):
    run = load_run(path, purpose="plot")
    note = partial_note(run)
    if note:
        print(f"oddmem: {note}", file=sys.stderr)
    m = run.moduli
    th = thermal(m)
    sp = measure.axis_spectrum(run)
    q = np.geomspace(sp.q.min(), sp.q.max(), 200)
    cuts = th_.inplane_qcut(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, run.area)
    harmonic = {"q": q, "ff": th_.flexural_covariance(q ** 2, m.kappa, m.kT, m.D_f, m.L_f,
                                                          run.area), **cuts}
    entry = {"label": f"kT={m.kT:g} ({run.method})", "spectrum": sp, "moduli": m,
             "area": run.area, "q_th": th["q_th"], "harmonic": harmonic, "rg": None,
             "fit": fit_report(path)[1] if run.data.n_samples else None}
    if m.fd and m.kT > 0:
        try:
            flow = rg.scene_flow(m, run.cutoff, run.box_length)
            entry["rg"] = rg.predicted_spectra(flow, q, run.area)
        except (FloatingPointError, ValueError):
            pass
    return entry


def plot(args):
    from .plots import spectra_figure
    check_figure_path(args.output, "-o")
    entries = [plot_entry(p) for p in args.files]
    write_figure(spectra_figure, entries, args.output,
                 title=", ".join(os.path.basename(p) for p in args.files))
    print(f"oddmem: wrote {args.output}", file=sys.stderr)
    return EXIT_OK


def write_figure(draw, *args, **kw):
    """draw(*args, **kw) saving a figure; a failed write is StorageError (exit 4) and
    leaves no partial file."""
    out = args[1]
    try:
        draw(*args, **kw)
    except OSError as err:
        if os.path.exists(out):
            os.unlink(out)
        raise StorageError(f"{out}: cannot write the figure ({err.strerror or err})") from None




def compare(args):
    """`oddmem compare A.h5 B.h5`: exit 0 if the runs agree at the stated confidence,
    1 if not, 2 for unusable input (compare/agreement.py states the rule)."""
    from . import agreement as ag
    if getattr(args, "plot", None):
        check_figure_path(args.plot, "--plot")
    rep = ag.agreement(args.a, args.b,
                       confidence=getattr(args, "confidence", None) or ag.DEFAULT_CONFIDENCE)
    if getattr(args, "plot", None):
        write_figure(ag.agreement_figure, rep, args.plot)
        print(f"oddmem: wrote {args.plot}", file=sys.stderr)
    if args.json:
        print(json.dumps(_clean(rep)))
    else:
        print("\n".join(ag.report_lines(rep)))
    return EXIT_OK if rep["agree"] else EXIT_DISAGREE


def print_summary(path):
    """Short table of a run's (q, 0) spectra beside the harmonic theory."""
    run = load_run(path, purpose="the summary")
    m = run.moduli
    sp = measure.axis_spectrum(run)
    q = sp.q
    h = th_.inplane_qcut(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, run.area)
    hff = th_.flexural_covariance(q ** 2, m.kappa, m.kT, m.D_f, m.L_f, run.area, m.sigma0)
    print(f"{path}: {run.data.n_samples} samples, spectra along (q, 0) vs harmonic theory")
    cols = ("q", "C_ff", "+-", "harm_ff", "C_u1u1", "+-", "harm_u1u1", "C_u1u2", "harm_u1u2")
    print("  ".join(f"{c:>10s}" for c in cols))
    for i in range(len(q)):
        row = (q[i], sp.mean["ff"][i], sp.se["ff"][i], hff[i], sp.mean["u1u1"][i],
               sp.se["u1u1"][i], h["u1u1"][i], sp.mean["u1u2"][i], h["u1u2"][i])
        print("  ".join(f"{v:10.3e}" for v in row))
