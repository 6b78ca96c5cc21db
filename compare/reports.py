"""The result objects behind `oddmem theory | fit` (and their `--json`): plain dicts of
numbers and arrays, built from a scene or a run file. `oddmem.api` returns them; the
command line (`compare.commands`) prints them."""
from __future__ import annotations

import math

import numpy as np

from oddmem.errors import InputError

from . import measure, rg
from . import theory as th_
from .fit import bound_warnings, fit_exponents, fit_inputs, fit_odd_ratio, resolve_tension
from .fit import checks
from .fit.crossover import Q_MIN_MULTIPLE, X_MAX, asymptotic_exponents
from .kappa_shells import running_moduli_bins
from .loader import check_thermal, load_run, partial_note
from .theory import thermal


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
    harmonic = th_.harmonic_curves(q, m, area)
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


def box_summary(run):
    return {"scale": run.box_scale, "source": run.box_source, "area": run.area,
            "lengths": [2 * math.pi / float(np.min(np.abs(a[a != 0])))
                        for a in (run.data.qx, run.data.qy)]}


def fit_report(path, window=None, tension="auto", **fit_options):
    """(run, result) of `oddmem fit`; result["warnings"] lists exponents that ended at
    their fit bounds, a barostat run whose fixed tension -P is not zero within its error
    (compare.fit.zero_tension_check), a run shorter than MIN_RELAXATION_TIMES relaxation
    times of the window's slowest mode (compare.fit.checks.relaxation_times) and says
    when the file is partial (an unfinished run); result["relaxation_times"] and
    result["systematics"]: compare.fit.checks; result["odd_ratio"]: the slope of
    odd^R / mu^R on the same radial cut and window (compare.fit.fit_odd_ratio; None
    without odd moduli). Mesh runs
    are fitted in their actual (barostat) box; tension and fit_options (model,
    window_fraction): fit_exponents'."""
    check_tension(tension)
    run = load_run(path, need_blocks=FIT_MIN_BLOCKS, purpose="fit (errors from block "
                   "means)", box="actual")
    check_thermal(run, "fit")
    m = run.moduli
    th = thermal(m)
    sp = measure.radial_spectrum(run)
    check_window(window, sp.q)
    inputs = {**fit_inputs(run, tension), **fit_options}
    res = fit_exponents(sp, m, run.area, th["q_th"], window=window, q_iso=sp.q.max(),
                        **inputs)

    def refit(spectrum, **changes):   # eta only, without the RG curve (fit.checks)
        kw = {**inputs, "window": window, "rg_cutoff": None, "observables": ("ff",),
              "n_boot": checks.N_BOOT_CHECKS, **changes}
        return fit_exponents(spectrum, m, run.area, th["q_th"], q_iso=sp.q.max(), **kw)
    res["relaxation_times"] = checks.relaxation_times(run, sp, res, refit)
    res["systematics"] = checks.systematics(sp, res, refit, run.pressure)
    res["odd_ratio"] = fit_odd_ratio(measure.odd_ratio_spectrum(sp, m, run.area), m,
                                     run.area, res["window"], rg_cutoff=run.cutoff)
    lo, hi = res["window"]
    axis = measure.axis_spectrum(run)
    eff = measure.effective_moduli(axis, m, run.area, sigma=res["tension"]["value"]
                                   if math.isfinite(res["tension"]["value"]) else 0.0)
    res.update(l_th=th["l_th"], method=run.method, file=str(path), box=box_summary(run),
               pressure=run.pressure,
               n_samples=run.data.n_samples,
               effective_moduli={k: v for k, v in eff.items()},
               bare={"lam": m.lam, "mu": m.mu, "kappa": m.kappa, "K_odd": m.K_odd,
                     "A_odd": m.A_odd})
    note = partial_note(run)
    res["partial"] = note is not None
    zero = res["zero_tension"]["warning"]
    slow = res["relaxation_times"]["warning"]
    res["warnings"] = (bound_warnings(res) + ([zero] if zero else [])
                       + ([slow] if slow else [])
                       + ([note.removeprefix("note: ")] if note else []))
    return run, res


def check_tension(tension):
    """`--tension`: auto, free or a finite number (InputError naming --tension)."""
    try:
        resolve_tension(tension, None)
    except ValueError as err:
        raise InputError("--tension", str(err).removeprefix("tension ")) from None


FIT_MIN_POINTS = 4   # the C_ff model's 3 parameters + 1 (compare.fit)
FIT_MIN_BLOCKS = 2   # one block mean has no spread: no error, no weighted fit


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


SHEET_KEYS = ("lam", "mu", "kappa", "K_odd", "A_odd", "kT", "codim")


def asymptotic_report(paths, x_max=X_MAX):
    """`oddmem fit --asymptotic`: the asymptotic eta and eta_u of several runs of one
    sheet (box sizes, seeds) from a power law fitted to all their binned running moduli
    at x <= x_max at once, from 3 q_min of each run (compare.fit.crossover.
    asymptotic_exponents; eta_u only for even sheets, where 1 / mu^R comes from C_TT
    alone), with the one-loop RG of the same scenes fitted the same way
    (predicted_window). InputError for fewer than two runs, runs of different sheets or
    methods (the lattice renormalises the bare moduli: one method per fit), x_max
    outside (0, 10], and bins with too few points."""
    if not 0 < x_max <= 10:
        raise InputError("--x-max", f"must be in (0, 10] (got {x_max:g})")
    if len(paths) < 2:
        raise InputError("--asymptotic", "needs at least two runs (its error is the "
                         "jackknife over runs)")
    runs, bins = [], []
    for path in paths:
        run = load_run(path, need_blocks=FIT_MIN_BLOCKS, purpose="fit --asymptotic (errors "
                       "from block means)", box="actual")
        check_thermal(run, "fit")
        runs.append(run)
        bins.append(running_moduli_bins(run))
    sheet = {k: getattr(runs[0].moduli, k) for k in SHEET_KEYS}
    for run in runs[1:]:
        other = {k: getattr(run.moduli, k) for k in SHEET_KEYS}
        if other != sheet:
            raise InputError(str(run.path), f"is another sheet ({other}) than "
                             f"{runs[0].path} ({sheet}); --asymptotic fits runs of one sheet")
        if run.method != runs[0].method:
            raise InputError(str(run.path), f"is a {run.method} run and {runs[0].path} a "
                             f"{runs[0].method} one; --asymptotic fits one method at a time")
    predicted = {"eta": [], "eta_u": []}
    window_status = {"status": "fitted", "rule": "the one-loop RG of each run's scene in "
                     "its box, fitted on the same points with the same weights"}
    try:   # the one-loop RG of each run's scene in its box (as oddmem fit)
        for run in runs:
            flow = rg.scene_flow(run.moduli, run.cutoff, math.sqrt(run.area))
            predicted["eta"].append(lambda q, f=flow: f.at(np.asarray(q, float))["kappa"])
            predicted["eta_u"].append(lambda q, f=flow: 1.0 / f.at(np.asarray(q, float))["mu"])
    except (FloatingPointError, ValueError) as err:
        predicted = None   # no predicted_window where the flow cannot be integrated
        window_status = {"status": f"not computed: the RG flow failed ({err})"}
    try:
        fits = asymptotic_exponents(bins, x_max, predicted)
    except ValueError as err:
        raise InputError("--asymptotic", str(err)) from None
    even = sheet["K_odd"] == 0.0 and sheet["A_odd"] == 0.0
    if not even:
        fits["eta_u"] = {"note": "not computed: with odd moduli 1 / mu^R is not C_TT alone"}
    return {"files": [str(p) for p in paths], "method": runs[0].method, "moduli": sheet,
            "x_max": x_max, "q_min_multiple": Q_MIN_MULTIPLE,
            "model": "M^R = A x^-exponent, x = q / q_th (kappa^R for eta, 1 / mu^R for eta_u)",
            "runs": [{"file": b["file"], "n": b["n"], "seed": b["seed"],
                      "x_min": b["q"][0] / b["q_th"]} for b in bins],
            "predicted_asymptotic": th_.predicted_exponents(sheet["codim"]),
            "predicted_window": window_status, **fits}
