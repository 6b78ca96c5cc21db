"""Master-curve fits (the captions of the paper's Figs. 2-3): one figure's data sets of
one method, every spectrum against x = q / q_th in units of its harmonic value at q_th,
fitted together below q_th (`fit_master`, docs/theory.md section 5)."""
from __future__ import annotations

import math

import numpy as np
from scipy.special import chdtrc

from ..measure import Run, load, radial_spectrum
from ..theory import inplane_qcut, thermal
from .rules import (DEFAULT_MODEL, EXPONENT_BOUNDS, MODELS, N_BOOT, WINDOW_FRACTION, _lsq,
                    _nan, _tau, bound_reached, fit_inputs, resolve_tension,
                    zero_tension_check)

MASTER_OBSERVABLES = (("eta", "ff"), ("eta_u", "u1u1"), ("u1u2", "u1u2"))


def moving_block_indices(rng, nb, ell):
    """nb block indices of one moving-block bootstrap replicate (block length ell)."""
    ell = int(min(max(1, ell), max(nb // 2, 1)))
    pick = rng.integers(0, nb - ell + 1, math.ceil(nb / ell))
    return (pick[:, None] + np.arange(ell)[None, :]).ravel()[:nb]


def master_set(run, tension="auto", window=None, window_fraction=WINDOW_FRACTION):
    """One run's points of the master curve (the captions of the paper's Figs. 2-3): x =
    q / q_th, every spectrum in units of its harmonic value at q_th (C_ff: kT / (area
    kappa q_th^4), C_u1u1 and C_u1u2: paper Eq. 8 at q_th), so that the harmonic parts
    are x^-4 and x^-2 for every run. Points: window = (x_lo, x_hi) if given, else q <=
    min(window_fraction q_th, q_iso / 2, q_lattice) (auto_window's rule)."""
    m = run.moduli
    q_th = thermal(m)["q_th"]
    sp = radial_spectrum(run)
    inputs = fit_inputs(run, tension)
    sigma, rule = resolve_tension(tension, inputs["barostat_target"], inputs["pressure"])
    zero = zero_tension_check(inputs["barostat_target"], inputs["pressure"],
                              inputs["pressure_error"], tension, inputs["pressure_blocks"])
    x = sp.q / q_th
    if window is None:
        q_max = min(window_fraction * q_th, 0.5 * sp.q.max(), inputs["q_lattice"])
        keep = sp.q <= q_max * (1 + 1e-12)
    else:
        keep = (x >= window[0] * (1 - 1e-12)) & (x <= window[1] * (1 + 1e-12))
    sp = sp.select(keep)
    harm = inplane_qcut(q_th, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, run.area)
    unit = {"ff": m.kT * m.L_f / (run.area * m.D_f * m.kappa * q_th ** 4),
            "u1u1": float(harm["u1u1"]), "u1u2": float(harm["u1u2"])}
    out = {"x": sp.q / q_th, "file": run.path, "q_th": float(q_th), "rule": rule,
           "zero_tension": zero,
           "tension": None if sigma is None else sigma / (m.kappa * q_th ** 2),
           "sigma": sigma, "kappa_qth2": m.kappa * q_th ** 2,
           "odd": m.K_odd != 0.0 or m.A_odd != 0.0,
           "scene_key": (m.lam, m.mu, m.kappa, m.K_odd, m.A_odd, m.kT, m.codim,
                         float(run.area), run.method)}
    for name in ("ff", "u1u1", "u1u2"):
        u = unit[name] if unit[name] != 0.0 else 1.0
        out[name] = {"mean": sp.mean[name] / u, "se": np.abs(sp.se[name] / u),
                     "blocks": sp.blocks[name] / u}
    nb = sp.blocks["ff"].shape[0]
    out["ell"] = (math.ceil(2 * float(np.nanmax(_tau(sp.blocks["ff"]))))
                  if nb >= 8 and len(out["x"]) else 1)
    return out


AMPLITUDES = ("per_run", "shared")
DEFAULT_AMPLITUDE = "per_run"   # eta_u: docs/validation/fit.md, "Why the eta_u fit failed"


def _master_model(kind, sets, model, amplitude="shared"):
    """(model(p, x) over the stacked points of `sets`, p0, x_scale). C_ff: 1/Y = b x^4 +
    c x^(4 - eta) + t_r x^2 (t_r = sigma_r / (kappa q_th^2): fixed, or one free parameter
    per run); in-plane: Y = b x^-2 + c x^-(2 + eta_u) or b x^-2 + c x^-theta; b = 1
    (model "crossover": the harmonic part) or 0 ("power"). amplitude "per_run" (C_u1u1
    only): one c per run, p = (c_0, eta_u, c_1, ...), so that only the slopes inside the
    runs determine eta_u (a power law's exponent does not change when a run's x or Y
    is rescaled: a wrong harmonic unit, x-scale or method offset moves c, not eta_u)."""
    b = 1.0 if model == "crossover" else 0.0
    run_of = np.repeat(np.arange(len(sets)), [len(s["x"]) for s in sets])
    if kind == "ff":
        free = [i for i, s in enumerate(sets) if s["tension"] is None]
        fixed_t = np.array([0.0 if s["tension"] is None else s["tension"] for s in sets])

        def fitted(p, x):
            c = math.exp(min(p[0], 700.0))
            t = fixed_t.copy()
            t[free] = p[2:]
            return 1.0 / (b * x ** 4 + c * x ** (4 - p[1]) + t[run_of] * x ** 2)
        return fitted, [0.0, 0.8] + [0.0] * len(free), [1.0, 0.1] + [1.0] * len(free)
    offset, start = (2.0, 0.4) if kind == "u1u1" else (0.0, 2.4)
    if kind == "u1u1" and amplitude == "per_run":
        def fitted(p, x):
            c = np.concatenate([p[:1], p[2:]])[run_of]
            return b * x ** -2 + c * x ** -(offset + p[1])
        n_extra = len(sets) - 1
        return fitted, [1.0, start] + [1.0] * n_extra, [1.0, 0.1] + [1.0] * n_extra

    def fitted(p, x):
        return b * x ** -2 + p[0] * x ** -(offset + p[1])
    return fitted, [1.0, start], [1.0, 0.1]


RUN_MISFIT_P = 1e-3   # a run's points whose chi^2 is this improbable get a warning


def _run_chi2(res, sets, ok):
    """(chi^2 / n_points, p-value of chi^2 at n_points) of each run's points in a master
    fit (which run breaks it; the p-value ignores the few shared parameters)."""
    counts = [len(s["x"]) for s in sets]
    run_of = np.repeat(np.arange(len(sets)), counts)[ok]
    chi2 = np.bincount(run_of, res.fun ** 2, minlength=len(sets))
    n = np.bincount(run_of, minlength=len(sets))
    return [(float(c / k), float(chdtrc(k, c))) if k else (float("nan"), float("nan"))
            for c, k in zip(chi2, n)]


def _master_fit(kind, sets, model, amplitude="shared"):
    """(least_squares result, points used, parameters, finite-point mask) of one
    observable."""
    fitted, start, x_scale = _master_model(kind, sets, model, amplitude)
    x = np.concatenate([s["x"] for s in sets])
    y = np.concatenate([s[kind]["mean"] for s in sets])
    se = np.concatenate([s[kind]["se"] for s in sets])
    ok = np.isfinite(y) & np.isfinite(se) & (se > 0)
    if ok.sum() < len(start) + 1:
        return None, int(ok.sum()), len(start), ok
    res = _lsq(lambda p, _: fitted(p, x)[ok], start, x[ok], y[ok], se[ok], x_scale,
               (1, EXPONENT_BOUNDS[kind]))
    return res, int(ok.sum()), len(start), ok


def _master_replicate(sets, rng):
    """Runs drawn with replacement, each with its blocks moving-block resampled."""
    out = []
    for i in rng.integers(0, len(sets), len(sets)):
        s = sets[i]
        nb = s["ff"]["blocks"].shape[0]
        idx = moving_block_indices(rng, nb, s["ell"])
        out.append({**s, **{k: {**s[k], "mean": s[k]["blocks"][idx].mean(0)}
                            for k in ("ff", "u1u1", "u1u2")}})
    return out


def master_error_kind(sets):
    """What the bootstrap over runs of fit_master measures: the spread between seeds
    where every run is one scene (the same moduli, kT, box and method), the spread
    between runs of different scenes otherwise, the blocks alone for one run."""
    if len(sets) == 1:
        return "bootstrap over blocks (one run)"
    if len({s["scene_key"] for s in sets}) == 1:
        return f"seed-to-seed ({len(sets)} seeds of one scene, bootstrap over runs and blocks)"
    return (f"between-run spread ({len(sets)} runs of different scenes, bootstrap over runs "
            "and blocks): not a seed-to-seed error")


def fit_master(runs, window=None, seed=0, tension="auto", n_boot=N_BOOT, model=None,
               window_fraction=None, amplitude=None):
    """eta, eta_u and the C_u1u2 exponent of one figure's data sets of one method, fitted
    together on the master curve below q_th (paper Figs. 2-3: every spectrum against
    x = q / q_th in units of its harmonic value at q_th; master_set). runs: paths or
    compare.measure.Run objects (different kT or moduli; mesh runs in their actual box).
    window: (x_lo, x_hi) in q / q_th, default each run's automatic window. tension: as in
    fit_exponents, per run; model: "crossover" or "power" (default DEFAULT_MODEL);
    window_fraction: the automatic window's x_hi (default WINDOW_FRACTION); amplitude:
    C_u1u1's amplitude "per_run" (default DEFAULT_AMPLITUDE: eta_u from the slopes inside
    the runs) or "shared" (one amplitude: the runs must collapse; _master_model).
    Errors: the standard deviation over `n_boot` bootstrap replicates that redraw the
    runs with replacement and each run's blocks (moving blocks of length ceil(2 tau_int)).
    Returns {"eta"|"eta_u"|"u1u2": {value, error, at_bound, chi2_dof, n_points},
    "window": [x_lo, x_hi], "n_runs", "n_points", "chi2_dof": {exponent: chi2/dof},
    "error_method", "error_kind" (master_error_kind; also in each exponent), "model",
    "amplitude", "tension": {"rule", "per_run"}, "runs" (each
    with chi2_points: its points' chi^2 per point in each fit, so a run that breaks a
    fit is named), "warnings" (a run's points with p < RUN_MISFIT_P; a barostat run whose
    P is not zero within its error: zero_tension_check)}; u1u2 is NaN unless every run has an odd modulus."""
    model = DEFAULT_MODEL if model is None else model
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS} (got {model!r})")
    amplitude = DEFAULT_AMPLITUDE if amplitude is None else amplitude
    if amplitude not in AMPLITUDES:
        raise ValueError(f"amplitude must be one of {AMPLITUDES} (got {amplitude!r})")
    runs = [r if isinstance(r, Run) else load(r, box="actual") for r in runs]
    fraction = WINDOW_FRACTION if window_fraction is None else window_fraction
    sets = [s for s in (master_set(r, tension, window, fraction) for r in runs)
            if len(s["x"])]
    if not sets:
        raise ValueError("fit_master: no run has points in the window")
    rng = np.random.default_rng(seed)
    kinds = [(n, k) for n, k in MASTER_OBSERVABLES
             if k != "u1u2" or all(s["odd"] for s in sets)]
    best = {name: _master_fit(kind, sets, model, amplitude) for name, kind in kinds}
    boot = {name: [] for name, _ in kinds}
    for _ in range(n_boot):
        rep = _master_replicate(sets, rng)
        for name, kind in kinds:
            if best[name][0] is not None:
                rb = _master_fit(kind, rep, model, amplitude)[0]
                if rb is not None:
                    boot[name].append(rb.x[1])
    x_all = np.concatenate([s["x"] for s in sets])
    kind_text = master_error_kind(sets)
    out = {"n_runs": len(sets), "n_points": int(x_all.size),
           "window": [float(x_all.min()), float(x_all.max())],
           "error_method": "bootstrap over runs and blocks", "error_kind": kind_text,
           "n_boot": int(n_boot),
           "model": model, "amplitude": amplitude, "window_fraction": fraction,
           "chi2_dof": {},
           "tension": {"rule": str(tension),
                       "per_run": [{"file": s["file"], "rule": s["rule"], "sigma": s["sigma"],
                                    "zero_tension": s["zero_tension"]} for s in sets]},
           "warnings": [f"{s['file']}: {s['zero_tension']['warning']}" for s in sets
                        if s["zero_tension"]["warning"]],
           "runs": [{"file": s["file"], "q_th": s["q_th"], "n_points": len(s["x"]),
                     "x_range": [float(s["x"].min()), float(s["x"].max())]} for s in sets]}
    for name, kind in MASTER_OBSERVABLES:
        res, n_points, n_par, ok = best.get(name, (None, 0, 0, None))
        if res is None:
            out[name] = {**_nan(), "chi2_dof": float("nan"), "n_points": n_points}
            out["chi2_dof"][name] = float("nan")
            continue
        dof = n_points - n_par
        side = bound_reached(kind, float(res.x[1]), int(res.active_mask[1]))
        err = float(np.std(boot[name], ddof=1)) if len(boot[name]) > 1 else float("nan")
        out[name] = {"value": float(res.x[1]), "error": err, "at_bound": side is not None,
                     "chi2_dof": float(np.sum(res.fun ** 2)) / dof if dof else float("nan"),
                     "n_points": n_points, "error_kind": kind_text}
        if side:
            out[name]["bound"] = EXPONENT_BOUNDS[kind][side == "upper"]
        out["chi2_dof"][name] = out[name]["chi2_dof"]
        for row, (c, p) in zip(out["runs"], _run_chi2(res, sets, ok)):
            row.setdefault("chi2_points", {})[name] = c
            if p < RUN_MISFIT_P:
                out["warnings"].append(
                    f"{row['file']}: its {row['n_points']} points are not described by the "
                    f"{name} fit (chi2 per point {c:.3g}, p = {p:.1e}): the model (one "
                    "power law, its amplitude rule) does not fit this run")
    if best["eta"][0] is not None:   # the fitted tensions of the runs fitted freely
        free = [row for row, s in zip(out["tension"]["per_run"], sets) if s["tension"] is None]
        scales = [s["kappa_qth2"] for s in sets if s["tension"] is None]
        for row, t, scale in zip(free, best["eta"][0].x[2:], scales):
            row["sigma_fitted"] = float(t) * scale
    return out
