"""`oddmem theory | fit | plot | compare` and the `run --show` summary (DESIGN 4.3): the
printing layer over `oddmem.api`, whose objects `--json` prints (exactly one JSON
object on stdout). Each command returns an exit code.
"""
from __future__ import annotations

import os
import sys

import numpy as np

from oddmem import api
from oddmem.errors import EXIT_DISAGREE, EXIT_OK, InputError, StorageError
from oddmem.jsonsafe import dumps
from oddmem.paths import check_figure_path

from . import agreement as ag
from . import measure, rg
from . import theory as th_
from .lattice import lattice_harmonic
from .loader import check_thermal, load_run, partial_note, run_box
from .plots import spectra_figure
from .reports import FIT_MIN_BLOCKS, fit_report  # noqa: F401 (tests: fit_report)
from .theory import thermal


def theory(args):
    out = api.theory(args.scene)
    if args.json:
        print(dumps(out))
        return EXIT_OK
    ex, m = out["exponents"], out["moduli"]
    print(f"scene {args.scene}: lam={m['lam']:g} mu={m['mu']:g} kappa={m['kappa']:g} "
          f"K_odd={m['K_odd']:g} A_odd={m['A_odd']:g} kT={m['kT']:g} d_c={m['codim']} "
          f"FD={m['fd']}")
    print(f"l_th (S105) = {out['l_th']:.6g}   classical = {out['l_th_classical']:.6g}   "
          f"adiabatic (Y_odd) = {out['l_th_adiabatic']:.6g}")
    print(f"q_th = 2 pi / l_th = {out['q_th']:.6g}")
    print(f"predicted: eta = {ex['eta']:.4g}  eta_u = {ex['eta_u']:.4g}  "
          f"C_u1u2 exponent = {ex['u1u2']}")
    fp = out["fixed_point"]
    print(f"AL fixed point (d_c={m['codim']}): mu* = {fp['mu']:.6g}, lam* = {fp['lam']:.6g}, "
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


def fit(args):
    if args.asymptotic:
        return fit_asymptotic(args)
    if len(args.file) > 1:
        raise InputError("fit", f"{len(args.file)} files given: one run file, or several "
                         "with --asymptotic")
    res = api.fit(args.file[0], args.window, args.tension)
    if args.json:
        print(dumps(res))
        return EXIT_OK
    for w in res["warnings"]:
        print(f"** warning: {w}")
    print(f"{res['file']} ({res['method']}, {res['n_samples']} samples, "
          f"{res['n_blocks']} blocks)")
    print(f"q_th = {res['q_th']:.5g}; fit window q in [{res['window'][0]:.4g}, "
          f"{res['window'][1]:.4g}]" + (" (extended: fewer than 5 points inside the rule)"
                                        if res["window_extended"] else ""))
    print(f"window rule: {res['window_rule']}; tension: {res['tension_rule']}"
          + ("" if res["box"]["scale"] == 1.0 else
             f"; actual box {res['box']['lengths'][0]:.4g} x {res['box']['lengths'][1]:.4g}"
             f" (scale {res['box']['scale']:.4g} of the reference, {res['box']['source']})"))
    z = res["zero_tension"]
    print(f"zero tension: {z['status']}" + ("" if z["status"] == "not checked" else
          f" (P = {z['pressure']:.4g} +- {z['error']:.2g})") + ("" if z["status"] != "not checked"
          else f" ({z['reason']})"))
    print(f"{'quantity':>10s} {'measured':>10s} {'error':>9s} {'RG window':>10s} "
          f"{'z':>6s} {'asymptotic':>10s} {'chi2/dof':>9s} {'p':>7s}")
    for key, fk in (("eta", "ff"), ("eta_u", "u1u1"), ("u1u2", "u1u2"), ("tension", "ff")):
        v = res[key]
        f = res["fits"].get(fk, {})
        p = v.get("predicted_asymptotic") if key != "tension" else 0.0
        print(f"{key:>10s} {v['value']:10.4g} {v['error']:9.3g} "
              f"{v.get('predicted_window', float('nan')):10.4g} {v.get('z', float('nan')):6.2f} "
              f"{'-' if p is None else format(p, '.4g'):>10s} "
              f"{f.get('chi2_dof', float('nan')):9.3g} {f.get('p_value', float('nan')):7.3g}"
              + fit_flags(v))
    print(f"errors: {res['eta'].get('error_kind', '-')}, scaled by sqrt(chi2/dof) where it "
          "exceeds 1; z = (measured - RG window) / error (RG window: the scene's one-loop RG "
          f"curves fitted in the same window; {res['predicted_window']['status']})")
    print(odd_ratio_line(res["odd_ratio"]))
    relax = res["relaxation_times"]
    half = relax["half_to_half"]
    print(f"relaxation times: T / tau_f = {relax['value']:.3g} at q = {relax['q']:.4g} "
          f"(tau_f = {relax['tau_f']:.3g}, {relax['tau_source']})")
    print("half to half: " + (half["note"] if "note" in half else
          f"eta {half['first']['value']:.4g} -> {half['second']['value']:.4g}, change "
          f"{half['difference']:.3g} +- {half['error']:.2g} (z = {half['z']:.2f})"))
    print("systematics (eta refitted):")
    for name, v in res["systematics"].items():
        print(f"  {name:>13s}: " + (v["note"] if "note" in v else
              f"{v['value']:.4g} +- {v['error']:.2g} (shift {v['shift']:+.3g}; {v['rule']})"
              + ("  AT BOUND" if v["at_bound"] else "")))
    eff = res["effective_moduli"]
    print("effective moduli along (q, 0) (kappa^R with the tension term removed):")
    names = ["q", "kappa", "lam", "mu", "K_odd", "A_odd"]
    print("  ".join(f"{n:>10s}" for n in names))
    for i in range(min(len(eff["q"]), 12)):
        print("  ".join(f"{eff[n][i]:10.4g}" for n in names))
    return EXIT_OK


def fit_asymptotic(args):
    if args.window is not None or args.tension != "auto":
        raise InputError("--asymptotic", "fits its own bins (q / q_th <= --x-max) with no "
                         "tension term: --window and --tension are for one run's fit")
    res = api.fit_asymptotic(args.file, args.x_max)
    if args.json:
        print(dumps(res))
        return EXIT_OK
    print(f"{len(res['runs'])} {res['method']} runs of one sheet: "
          + ", ".join(f"{r['file']} ({'x'.join(map(str, r['n']))}, seed {r['seed']}, "
                      f"x_min {r['x_min']:.3g})" for r in res["runs"]))
    print(f"model: {res['model']}, on x <= {res['x_max']:g} from "
          f"{res['q_min_multiple']:g} q_min of each run"
          + (" and below each mesh run's lattice cap" if res["method"] == "mesh" else ""))
    print(f"{'exponent':>9s} {'value':>8s} {'error':>7s} {'fit err':>8s} {'chi2/dof':>9s} "
          f"{'points':>6s} {'RG window':>9s} {'z':>6s} {'asymptotic':>10s}")
    for key in ("eta", "eta_u"):
        r = res[key]
        if "note" in r:
            print(f"{key:>9s} {r['note']}")
            continue
        print(f"{key:>9s} {r['exponent']:8.4f} {r['error']:7.3g} {r['fit_error']:8.3g} "
              f"{r['chi2_dof']:9.3g} {r['n_points']:6d} "
              f"{r.get('predicted_window', float('nan')):9.4g} "
              f"{r.get('z', float('nan')):6.2f} {res['predicted_asymptotic'][key]:10.4g}")
        print("           systematics: " + "; ".join(
            f"{name} {v['value']:.3f} +- {v['error']:.2g}" if "value" in v else
            f"{name}: {v['note']}" for name, v in r["systematics"].items()))
    print("error: the delete-one-run jackknife (seed to seed); fit err: the covariance "
          "error, scaled by sqrt(chi2/dof) where that exceeds 1; RG window: the scenes' "
          "one-loop RG fitted the same way; z = (value - RG window) / error; RG window: "
          f"{res['predicted_window']['status']}")
    return EXIT_OK


def fit_flags(value):
    """The marks after a fitted value: at a fit bound, error scaled by sqrt(chi2/dof)."""
    return (("  AT BOUND" if value.get("at_bound") else "")
            + (f"  error x{value['chi2_scale']:.3g} (sqrt(chi2/dof))"
               if value.get("scaled_by_chi2") else ""))


def odd_ratio_line(ratio):
    """`oddmem fit`'s line on the odd ratio odd^R / mu^R (compare.fit.fit_odd_ratio)."""
    if ratio is None:
        return "odd ratio: none (the scene has no odd modulus)"
    s, f = ratio["slope"], ratio["fit"]
    nan = float("nan")
    return (f"odd ratio {ratio['observable']} ({ratio['cut']} cut, {f.get('n_points', 0)} "
            f"q in the window): slope {s['value']:.4g} +- {s['error']:.2g} (RG window "
            f"{s.get('predicted_window', nan):.4g}, z = {s.get('z', nan):.2f}, asymptotic "
            f"{s.get('predicted_asymptotic', nan):.4g}; chi2/dof {f.get('chi2_dof', nan):.3g})"
            + fit_flags(s))


def plot_entry(path, style="raw"):
    """One run's entry of compare.plots.spectra_figure (the compensated style adds a
    mesh run's lattice-corrected harmonic line)."""
    run = load_run(path, purpose="plot", box="actual")
    check_thermal(run, "plot")
    note = partial_note(run)
    if note:
        print(f"oddmem: {note}", file=sys.stderr)
    m = run.moduli
    th = thermal(m)
    sp = measure.axis_spectrum(run)
    q = np.geomspace(sp.q.min(), sp.q.max(), 200)
    harmonic = th_.harmonic_curves(q, m, run.area)
    stem = os.path.splitext(os.path.basename(path))[0]
    entry = {"label": f"{stem} (kT={m.kT:g}, {run.method})", "spectrum": sp, "moduli": m,
             "area": run.area, "q_th": th["q_th"], "harmonic": harmonic, "rg": None,
             "file": stem, "box": run_box(run), "method": run.method,
             "lattice": lattice_harmonic(run, sp.q) if style == "compensated" else None,
             "fit": fit_report(path)[1]
             if run.data.blocks["ff"].shape[0] >= FIT_MIN_BLOCKS else None}
    if m.fd and m.kT > 0:
        try:
            flow = rg.scene_flow(m, run.cutoff, run.box_length)
            entry["rg"] = rg.predicted_spectra(flow, q, run.area)
        except (FloatingPointError, ValueError):
            pass
    return entry


def plot(args):
    check_figure_path(args.output, "-o", inputs=args.files)
    style = getattr(args, "style", "raw")
    entries = [plot_entry(p, style) for p in args.files]
    write_figure(spectra_figure, entries, args.output, style=style)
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
    if getattr(args, "plot", None):
        check_figure_path(args.plot, "--plot", inputs=(args.a, args.b))
    rep = api.compare(args.a, args.b, confidence=getattr(args, "confidence", None))
    if getattr(args, "plot", None):
        write_figure(ag.agreement_figure, rep, args.plot)
        print(f"oddmem: wrote {args.plot}", file=sys.stderr)
    if args.json:
        print(dumps(rep))
    else:
        print("\n".join(ag.report_lines(rep)))
    return EXIT_OK if rep["agree"] else EXIT_DISAGREE


def print_summary(path):
    """Short table of a run's (q, 0) spectra beside the harmonic theory."""
    run = load_run(path, purpose="the summary")
    m = run.moduli
    sp = measure.axis_spectrum(run)
    q = sp.q
    h = th_.harmonic_curves(q, m, run.area)
    hff = h["ff"]
    print(f"{path}: {run.data.n_samples} samples, spectra along (q, 0) vs harmonic theory")
    cols = ("q", "C_ff", "+-", "harm_ff", "C_u1u1", "+-", "harm_u1u1", "C_u1u2", "harm_u1u2")
    print("  ".join(f"{c:>10s}" for c in cols))
    for i in range(len(q)):
        row = (q[i], sp.mean["ff"][i], sp.se["ff"][i], hff[i], sp.mean["u1u1"][i],
               sp.se["u1u1"][i], h["u1u1"][i], sp.mean["u1u2"][i], h["u1u2"][i])
        print("  ".join(f"{v:10.3e}" for v in row))
