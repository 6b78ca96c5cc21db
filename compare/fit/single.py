"""Exponent fits of one run below q_th: eta (C_ff), eta_u (C_u1u1) and theta
(C_u1u2 ~ q^-theta).

Models (harmonic part from the scene's bare moduli, the anomalous part fitted, so the
crossover at q_th is part of the model rather than a bias; docs/theory.md section 5):

    1/C_ff  = (area D_f / (kT L_f)) [kappa q^4 + c_f q^(4 - eta) + sigma_R q^2]
    C_u1u1  = H_u1u1(q) + c_u q^-(2 + eta_u)
    C_u1u2  = H_u1u2(q) + c_o q^-theta            (only with odd moduli)

sigma_R is the residual tension term of C_ff (DESIGN 3.5). Weighted least squares
(scipy.optimize.least_squares) with the autocorrelation-corrected standard errors;
errors from a seeded moving-block bootstrap over the block means (block length
ceil(2 tau_int)); goodness of fit chi^2/dof and its p-value. The window and tension
rules: compare.fit.rules.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.special import chdtrc

from .. import rg
from ..measure import Spectrum
from ..theory import inplane_qcut, predicted_exponents
from .rules import (BOUNDED_PARAMETER, DEFAULT_MODEL, EXPONENT_BOUNDS, MODELS, N_BOOT,
                    SLOPE_PARAMETER, WINDOW_FRACTION, _lsq, _nan, _tau, auto_window,
                    bound_reached, resolve_tension, window_rule_text, zero_tension_check)


def _ff_model(m, area, sigma=None, model="crossover"):
    """1/C_ff model with parameters (log c, eta, sigma_R), or (log c, eta) where sigma_R
    is fixed at `sigma`. model "crossover": kappa^R(q) = kappa + c q^-eta (harmonic
    above the crossover); "power": kappa^R(q) = c q^-eta (the local slope, for windows
    well below q_th)."""
    pre = area * m.D_f / (m.kT * m.L_f)
    bare = m.kappa if model == "crossover" else 0.0

    def fitted(p, q):
        log_c, eta = p[0], p[1]
        sig = p[2] if sigma is None else sigma
        # exp capped: the optimiser may probe huge log_c on short, noisy runs
        c = math.exp(min(log_c, 700.0))
        return 1.0 / (pre * (bare * q ** 4 + c * q ** (4 - eta) + sig * q ** 2))
    return fitted


def _inplane_model(m, area, which, exponent_offset, model="crossover"):
    """C = H(q) + c q^-(offset + exponent) ("crossover": H the bare harmonic cut) or
    c q^-(offset + exponent) ("power"); returns (model, the subtracted part)."""
    def harmonic(q):
        return inplane_qcut(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, area)[which]
    weight = 1.0 if model == "crossover" else 0.0

    def fitted(p, q):
        amp, expo = p
        return weight * harmonic(q) + amp * q ** -(exponent_offset + expo)
    return fitted, (harmonic if weight else (lambda q: 0.0 * q))

class FitResult(dict):
    """{'value', 'error', 'chi2', 'dof', 'p_value', 'params', 'n_points', ...}."""


# the error's kind, per error method of _fit_one (the errors of one run)
ERROR_KINDS = {"moving-block bootstrap": "bootstrap over blocks (per run)",
               "least-squares covariance": "least-squares covariance (per run)"}


def chi2_scale(chi2, dof):
    """sqrt(chi^2/dof) where it exceeds 1, else 1: the factor the errors of a fit that
    the model does not describe within the statistical errors are scaled by (the
    Birge ratio; a bootstrap over blocks sees the scatter of the points, not the misfit
    of the model)."""
    ratio = chi2 / dof if dof > 0 else float("nan")
    return float(math.sqrt(ratio)) if ratio > 1.0 else 1.0


def _fit_one(kind, q, y, se, blocks, model, p0, x_scale, report, rng, tau, n_boot=N_BOOT):
    ok = np.isfinite(y) & np.isfinite(se) & (se > 0)
    q, y, se, blocks = q[ok], y[ok], se[ok], blocks[:, ok]
    n_par = len(p0)
    if len(q) < n_par + 1:
        return FitResult(value=float("nan"), error=float("nan"), n_points=int(len(q)),
                         note="too few points")
    bounds = (1, EXPONENT_BOUNDS[kind])
    res = _lsq(model, p0, q, y, se, x_scale, bounds)
    dof = len(q) - n_par
    chi2 = float(np.sum(res.fun ** 2))
    values = report(res.x)
    nb = blocks.shape[0]
    boot = []
    if nb >= 8:
        ell = int(min(max(1, math.ceil(2 * np.nanmax(tau))), nb // 2))
        starts = nb - ell + 1
        n_chunks = math.ceil(nb / ell)
        for _ in range(n_boot):
            pick = rng.integers(0, starts, n_chunks)
            idx = (pick[:, None] + np.arange(ell)[None, :]).ravel()[:nb]
            yb = blocks[idx].mean(0)
            rb = _lsq(model, res.x, q, yb, se, x_scale, bounds)
            boot.append(report(rb.x))
        scale = chi2_scale(chi2, dof)
        errors = {k: scale * float(np.std([b[k] for b in boot], ddof=1)) for k in values}
        method = "moving-block bootstrap"
    else:  # too few blocks: Gauss-Newton covariance, scaled by chi^2/dof
        Jm = res.jac
        cov = np.linalg.pinv(Jm.T @ Jm) * max(chi2 / max(dof, 1), 1.0)
        eps = 1e-6
        grads = {}
        for k in values:
            g = np.empty(n_par)
            for i in range(n_par):
                d = np.zeros(n_par)
                d[i] = eps * max(1.0, abs(res.x[i]))
                g[i] = (report(res.x + d)[k] - report(res.x - d)[k]) / (2 * d[i])
            grads[k] = g
        errors = {k: float(np.sqrt(grads[k] @ cov @ grads[k])) for k in values}
        method = "least-squares covariance"
        scale = chi2_scale(chi2, dof)
    out = FitResult(chi2=chi2, dof=int(dof), chi2_dof=chi2 / dof if dof else float("nan"),
                    p_value=float(chdtrc(dof, chi2)) if dof else float("nan"),
                    n_points=int(len(q)), error_method=method, params=[float(v) for v in res.x],
                    kind=kind, at_bound=bool(np.any(res.active_mask != 0)))
    kind_text = ERROR_KINDS[method]
    for k, v in values.items():
        out[k] = {"value": float(v), "error": errors[k], "at_bound": False,
                  "error_kind": kind_text, "scaled_by_chi2": scale > 1.0,
                  "chi2_scale": scale}
    side = bound_reached(kind, float(res.x[1]), int(res.active_mask[1]))
    if side:
        name = SLOPE_PARAMETER[kind]
        out[name].update(at_bound=True, bound=EXPONENT_BOUNDS[kind][side == "upper"])
    return out


def bound_warnings(result):
    """One sentence per fitted exponent that ended at its bound (`fit` text and JSON)."""
    lines = []
    for kind, name in BOUNDED_PARAMETER.items():
        v = result.get(name, {})
        if v.get("at_bound"):
            lo, hi = EXPONENT_BOUNDS[kind]
            lines.append(f"{name} = {v['value']:.4g} ends at its fit bound {v['bound']:g} "
                         f"(allowed [{lo:g}, {hi:g}]): the data do not determine it inside "
                         "the bounds (too few samples or q points in the window, or a "
                         "model that does not describe them); its error is not meaningful")
    return lines


OBSERVABLES = ("ff", "u1u1", "u1u2")   # the spectra fit_exponents fits (their exponents:
#                                         BOUNDED_PARAMETER)


def fit_exponents(spectrum, m, area, q_th, window=None, q_iso=None, seed=0, tension="auto",
                  barostat_target=None, pressure=float("nan"), q_lattice=math.inf,
                  model=None, window_fraction=None, pressure_error=float("nan"),
                  pressure_blocks=None, rg_cutoff=None, observables=OBSERVABLES,
                  n_boot=N_BOOT):
    """Fit eta, eta_u, theta and the tension on a Spectrum (compare.measure).
    tension: "auto" | "free" | a number (resolve_tension; "auto" needs barostat_target
    and the measured mean pressure, without them it is free); q_lattice: the mesh's
    lattice end of the automatic window; model: "crossover" or "power" (default
    DEFAULT_MODEL); window_fraction: q_max / q_th of the automatic window (default
    WINDOW_FRACTION); pressure_error: the mean pressure's standard error (from the block
    pressures; NaN: unknown), pressure_blocks: how many block pressures it comes from
    (None: unknown); rg_cutoff: the run's UV cutoff Lambda0: with it each exponent gets
    `predicted_window` (predicted_window) and its `z` against it; observables: the
    spectra to fit (a subset of OBSERVABLES; the others NaN); n_boot: bootstrap
    replicates of the errors. The result says which
    model, tension and window rule were used (`model`, `tension_rule`, `window_rule`),
    whether the measured pressure is zero within its error (`zero_tension`:
    zero_tension_check), and per exponent its error's kind (`error_kind`,
    `scaled_by_chi2`, `chi2_scale`: chi2_scale) and `predicted_asymptotic`."""
    rng = np.random.default_rng(seed)
    q_iso = spectrum.q.max() if q_iso is None else q_iso
    fixed_sigma, tension_rule = resolve_tension(tension, barostat_target, pressure)
    extended = False
    rule = "given (--window)"
    if window is None:
        fraction = WINDOW_FRACTION if window_fraction is None else window_fraction
        window, extended = auto_window(spectrum.q, q_th, q_iso, q_lattice, fraction)
        rule = window_rule_text(fraction)
    sel = (spectrum.q >= window[0] * (1 - 1e-12)) & (spectrum.q <= window[1] * (1 + 1e-12))
    sp = spectrum.select(sel)
    model_name = DEFAULT_MODEL if model is None else model
    if model_name not in MODELS:
        raise ValueError(f"model must be one of {MODELS} (got {model_name!r})")
    out = {"window": [float(window[0]), float(window[1])], "window_extended": bool(extended),
           "window_rule": rule, "q_lattice": float(q_lattice), "tension_rule": tension_rule,
           "zero_tension": zero_tension_check(barostat_target, pressure, pressure_error,
                                              tension, pressure_blocks),
           "q_th": float(q_th), "n_blocks": int(sp.blocks["ff"].shape[0]),
           "model": model_name}
    fitted = _fit_spectra(sp, m, area, q_th, fixed_sigma, model_name, rng, observables,
                          n_boot)
    out.update(fitted)
    pred = predicted_exponents(m.codim, m.K_odd, m.A_odd)
    out["predicted"] = pred
    window_pred, out["predicted_window"] = (
        ({}, {"status": "not computed (no cutoff given)"}) if rg_cutoff is None else
        predicted_window(sp, m, area, q_th, fixed_sigma, model_name, rg_cutoff, observables))
    for name in BOUNDED_PARAMETER.values():
        v = out[name]
        v["predicted_asymptotic"] = pred[name]
        v["predicted_window"] = window_pred.get(name, float("nan"))
        v["z"] = z_score(v, v["predicted_window"])
    return out


def z_score(exponent, reference):
    """(value - reference) / error; NaN at a fit bound or without a finite error."""
    err = exponent.get("error", float("nan"))
    if exponent.get("at_bound") or not (math.isfinite(err) and err > 0):
        return float("nan")
    return float((exponent["value"] - reference) / err)


def predicted_window(sp, m, area, q_th, fixed_sigma, model_name, cutoff,
                     observables=OBSERVABLES):
    """({exponent: value}, {"status"}): the one-loop RG curves of the scene
    (compare.rg.scene_flow: cutoff, box sqrt(area); compare.rg.predicted_spectra at the
    window's q, noise free) fitted by the same fits as the run (_fit_spectra) with the
    run's standard errors as weights and its tension rule (fixed sigma: C_ff^RG = kT /
    (area (kappa^R q^4 + sigma q^2)) with that sigma; free: the flow's sigma^R(q), the
    tension fitted). NaN with the reason where the RG does not apply (no
    fluctuation-dissipation, kT = 0) or its flow fails."""
    if not (m.fd and m.kT > 0):
        return {}, {"status": "not computed: the RG curve needs kT > 0 and "
                              "fluctuation-dissipation (L = D, L_f = D_f)"}
    try:
        flow = rg.scene_flow(m, cutoff, math.sqrt(area))
    except (FloatingPointError, ValueError) as err:
        return {}, {"status": f"not computed: the RG flow failed ({err})"}
    curves = rg.predicted_spectra(flow, sp.q, area)
    if fixed_sigma is not None:
        curves["ff"] = m.kT / (area * (flow.at(sp.q)["kappa"] * sp.q ** 4
                                       + fixed_sigma * sp.q ** 2))
    exact = Spectrum(sp.kind, sp.q, mean={k: np.asarray(curves[k], float) for k in OBSERVABLES},
                     se=dict(sp.se))
    exact.blocks = {k: v[None, :] for k, v in exact.mean.items()}
    got = _fit_spectra(exact, m, area, q_th, fixed_sigma, model_name,
                       np.random.default_rng(0), observables)
    return ({name: got[name]["value"] for name in BOUNDED_PARAMETER.values()},
            {"status": "fitted", "rule": "the one-loop RG curves of the scene at the "
             "window's q, fitted with the run's errors as weights, its model and tension "
             "rule"})


def _fit_spectra(sp, m, area, q_th, fixed_sigma, model_name, rng, observables=OBSERVABLES,
                 n_boot=N_BOOT):
    """{"eta", "tension", "eta_u", "u1u2", "fits"} of the spectra of sp (already the
    window's points), fitted with the model `model_name` and the tension fixed at
    fixed_sigma (None: free)."""
    q = sp.q
    pred = predicted_exponents(m.codim, m.K_odd, m.A_odd)
    tau = lambda name: np.ones(1) if sp.blocks[name].shape[0] < 8 else _tau(sp.blocks[name])
    out = {"fits": {}}

    # C_ff: eta and the residual tension
    if "ff" in observables:
        model = _ff_model(m, area, fixed_sigma, model_name)
        y = sp.mean["ff"]
        pre = area * m.D_f / (m.kT * m.L_f)
        bare = m.kappa if model_name == "crossover" else 0.0
        excess = 1.0 / (pre * y[0]) - bare * q[0] ** 4 - (fixed_sigma or 0.0) * q[0] ** 2
        c0 = max(excess, 0.1 * m.kappa * q[0] ** 4) / q[0] ** (4 - pred["eta"])
        if fixed_sigma is None:
            sig_scale = m.kappa * max(q_th, q[0]) ** 2
            ff = _fit_one("ff", q, y, sp.se["ff"], sp.blocks["ff"], model,
                          [math.log(c0), pred["eta"], 0.0], [1.0, 0.1, sig_scale],
                          lambda p: {"eta": p[1], "tension": p[2]}, rng, tau("ff"),
                          n_boot)
            out["eta"], out["tension"] = ff.pop("eta", _nan()), ff.pop("tension", _nan())
            out["tension"]["fixed"] = False
        else:
            ff = _fit_one("ff", q, y, sp.se["ff"], sp.blocks["ff"], model,
                          [math.log(c0), pred["eta"]], [1.0, 0.1],
                          lambda p: {"eta": p[1]}, rng, tau("ff"), n_boot)
            out["eta"] = ff.pop("eta", _nan())
            out["tension"] = {"value": float(fixed_sigma), "error": 0.0, "at_bound": False,
                              "fixed": True}
        out["fits"]["ff"] = ff
    else:
        out["eta"], out["tension"] = _nan(), _nan()
        out["fits"]["ff"] = {"note": "not fitted"}

    # C_u1u1: eta_u
    if "u1u1" in observables:
        model, harm = _inplane_model(m, area, "u1u1", 2.0, model_name)
        y = sp.mean["u1u1"]
        h0 = _inplane_model(m, area, "u1u1", 2.0)[1](q[0])
        c0 = max(y[0] - harm(q[0]), 0.1 * h0) * q[0] ** (2 + pred["eta_u"])
        uu = _fit_one("u1u1", q, y, sp.se["u1u1"], sp.blocks["u1u1"], model,
                      [c0, pred["eta_u"]], [abs(c0), 0.1],
                      lambda p: {"eta_u": p[1]}, rng, tau("u1u1"), n_boot)
        out["eta_u"] = uu.pop("eta_u", _nan())
        out["fits"]["u1u1"] = uu
    else:
        out["eta_u"] = _nan()
        out["fits"]["u1u1"] = {"note": "not fitted"}

    # C_u1u2: theta, only where the scene has odd moduli
    if "u1u2" not in observables:
        out["u1u2"] = _nan()
        out["fits"]["u1u2"] = {"note": "not fitted"}
    elif m.K_odd != 0.0 or m.A_odd != 0.0:
        model, harm = _inplane_model(m, area, "u1u2", 0.0, model_name)
        y = sp.mean["u1u2"]
        th0 = pred["u1u2"]
        h0 = _inplane_model(m, area, "u1u2", 0.0)[1](q[0])
        c0 = (y[0] - harm(q[0])) * q[0] ** th0
        if c0 == 0 or not np.isfinite(c0):
            c0 = 0.1 * h0 * q[0] ** th0
        o = _fit_one("u1u2", q, y, sp.se["u1u2"], sp.blocks["u1u2"], model,
                     [c0, th0], [abs(c0), 0.1], lambda p: {"u1u2": p[1]}, rng, tau("u1u2"),
                     n_boot)
        out["u1u2"] = o.pop("u1u2", _nan())
        out["fits"]["u1u2"] = o
    else:
        out["u1u2"] = _nan()
        out["fits"]["u1u2"] = {"note": "no odd moduli: C_u1u2 vanishes"}
    return out


def fitted_curves(result, m, area, q):
    """The fitted models of a fit_exponents result at q: {ff, u1u1, u1u2} for the
    observables that were fitted (its model and fixed or fitted tension)."""
    fits, model = result.get("fits", {}), result.get("model", "crossover")
    out = {}
    if "params" in fits.get("ff", {}):
        t = result.get("tension", {})
        sigma = t["value"] if t.get("fixed") else None
        out["ff"] = _ff_model(m, area, sigma, model)(fits["ff"]["params"], q)
    for key, offset in (("u1u1", 2.0), ("u1u2", 0.0)):
        if "params" in fits.get(key, {}):
            out[key] = _inplane_model(m, area, key, offset, model)[0](fits[key]["params"], q)
    return out
