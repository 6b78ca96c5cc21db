"""The slope of the odd ratio R(q) = odd^R(q) / mu^R(q) below q_th (`oddmem fit`'s
`odd_ratio`): the scene's odd modulus over the shear modulus, both from the in-plane
spectra inverted per q (compare.measure.odd_ratio_spectrum).

What it tests. Near the Aronovitz-Lubensky point, with fluctuation-dissipation, the paper
finds (main text, after its RG stability analysis; SI "Stability Analysis": K_odd / mu
has the eigenvalue -2 d_c / (4 + d_c) = -eta_u, A_odd's perturbations are marginal)
mu^R(L) ~ L^-eta_u, K_odd^R(L) ~ L^(-2 eta_u) (irrelevant) and A_odd^R(L) ~ L^-eta_u
(marginal). With L ~ 1 / q:

    R_K = K_odd^R / mu^R ~ q^(+eta_u)    (eta_u = 0.4 at d_c = 1: R_K falls toward small q)
    R_A = A_odd^R / mu^R ~ q^0           (flat)

(`predicted_asymptotic`). The fit: R = c (q / q_ref)^slope, q_ref the window's geometric
mean q, by weighted least squares with the per-q errors over the exponents' fit window
(compare.fit.rules.auto_window); in R rather than log R (the same power law), since a
noisy R, an A_odd signal a fraction of the diagonal one, may be negative at some q. It
is the exponents' fit (compare.fit.single._fit_one): errors from the moving-block
bootstrap over the per-block R, times sqrt(chi2/dof) where that exceeds 1.
`predicted_window`: the scene's one-loop RG ratio (compare.rg.scene_flow, at the
window's q) fitted the same way with the run's errors as weights.
"""
from __future__ import annotations

import math

import numpy as np

from .. import rg
from ..theory import predicted_exponents
from .rules import N_BOOT, _nan
from .single import _fit_one, z_score


def predicted_asymptotic(m, odd):
    """The asymptotic slope of R = odd^R / mu^R: +eta_u for K_odd (predicted_exponents'
    eta_u, 2 d_c / (4 + d_c)), 0 for A_odd (module docstring)."""
    return predicted_exponents(m.codim)["eta_u"] if odd == "K_odd" else 0.0


def window_points(q, window):
    """The mask of the q inside window [q_lo, q_hi] (the exponents' tolerance)."""
    return (q >= window[0] * (1 - 1e-12)) & (q <= window[1] * (1 + 1e-12))


def fit_slope(q, value, error, blocks, tau, rng, start=0.0, n_boot=N_BOOT):
    """(slope, fit) of R = c (q / q_ref)^slope over the given points: slope {"value",
    "error", "at_bound", "error_kind", "scaled_by_chi2", "chi2_scale"}; fit the fit's
    {"chi2", "dof", "chi2_dof", "p_value", "params", "n_points", "error_method",
    "q_ref"}. start: the slope the optimizer starts from."""
    q = np.asarray(q, float)
    q_ref = float(np.exp(np.mean(np.log(q))))
    ok = np.isfinite(value) & np.isfinite(error) & (error > 0)
    w = 1.0 / error[ok] ** 2
    c0 = float(np.sum(w * value[ok]) / np.sum(w)) if ok.any() else 1.0
    model = lambda p, x: p[0] * (x / q_ref) ** p[1]
    fit = _fit_one("odd_ratio", q, np.asarray(value, float), np.asarray(error, float),
                   np.asarray(blocks, float), model, [c0, start],
                   [abs(c0) if c0 != 0 else 1.0, 0.1], lambda p: {"slope": p[1]}, rng,
                   np.asarray(tau, float), n_boot)
    slope = fit.pop("slope", _nan())
    fit["q_ref"] = q_ref
    return slope, fit


def predicted_window(m, area, cutoff, odd, q, error):
    """(slope, {"status", "rule"}): the one-loop RG ratio of the scene (compare.rg.
    scene_flow: cutoff, box sqrt(area)) at q, fitted by fit_slope with the run's errors
    as weights; NaN with the reason where the RG does not apply (no
    fluctuation-dissipation, kT = 0) or its flow fails."""
    if not (m.fd and m.kT > 0):
        return float("nan"), {"status": "not computed: the RG curve needs kT > 0 and "
                                        "fluctuation-dissipation (L = D, L_f = D_f)"}
    try:
        flow = rg.scene_flow(m, cutoff, math.sqrt(area))
    except (FloatingPointError, ValueError) as err:
        return float("nan"), {"status": f"not computed: the RG flow failed ({err})"}
    running = flow.at(q)
    ratio = running[odd] / running["mu"]
    slope, _ = fit_slope(q, ratio, error, ratio[None, :], np.ones(len(q)),
                         np.random.default_rng(0), predicted_asymptotic(m, odd))
    return slope["value"], {"status": "fitted", "rule": "the one-loop RG ratio of the "
                            "scene at the window's q, fitted with the run's errors as "
                            "weights"}


def fit_odd_ratio(ratio, m, area, window, rg_cutoff=None, seed=0, n_boot=N_BOOT):
    """The odd ratio of `oddmem fit`: ratio (compare.measure.odd_ratio_spectrum; None
    without odd moduli, then None) fitted over window [q_lo, q_hi]: {"observable",
    "odd_modulus", "cut", "q", "value", "error" (per q, the whole cut), "window",
    "slope" {"value", "error", "predicted_window", "predicted_asymptotic", "z",
    "at_bound", "error_kind", "scaled_by_chi2", "chi2_scale"}, "fit" (fit_slope's),
    "predicted_window" {"status", "rule"}}; rg_cutoff: the run's UV cutoff (None: no
    predicted_window)."""
    if ratio is None:
        return None
    odd = ratio["odd_modulus"]
    sel = window_points(ratio["q"], window)
    q, error = ratio["q"][sel], ratio["error"][sel]
    asymptotic = predicted_asymptotic(m, odd)
    slope, fit = fit_slope(q, ratio["value"][sel], error, ratio["blocks"][:, sel],
                           ratio["tau"][sel], np.random.default_rng(seed), asymptotic,
                           n_boot)
    window_slope, status = ((float("nan"), {"status": "not computed (no cutoff given)"})
                            if rg_cutoff is None else
                            predicted_window(m, area, rg_cutoff, odd, q, error))
    slope.update(predicted_window=float(window_slope), predicted_asymptotic=asymptotic)
    slope["z"] = z_score(slope, window_slope)
    return {"observable": ratio["observable"], "odd_modulus": odd, "cut": ratio["cut"],
            "q": ratio["q"], "value": ratio["value"], "error": ratio["error"],
            "window": [float(window[0]), float(window[1])], "slope": slope, "fit": fit,
            "predicted_window": status}
