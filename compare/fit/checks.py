"""What a fit of one run measured besides its exponents (`oddmem fit`): how many
relaxation times of the window's slowest flexural mode the run sampled and how much eta
moves between the run's halves (`relaxation_times`), and how much the choices of the
tension rule and of the window's upper end move it (`systematics`).

Both take `refit(spectrum, **changes)`: the run's own fit_exponents call with some of
its arguments changed (eta only, its errors from N_BOOT_CHECKS bootstrap replicates), so
that every number here comes from the same fit.
"""
from __future__ import annotations

import math

import numpy as np

from .. import measure

MIN_RELAXATION_TIMES = 20   # T / tau_f below this: the fit warns (docs/run-size.md)
SYSTEMATIC_FRACTIONS = (0.2, 0.4)   # q_max / q_th of the windows eta is compared in
N_BOOT_CHECKS = 50   # bootstrap replicates of the refits' errors (about 10 % precise)


def relaxation_times(run, spectrum, result, refit):
    """T / tau_f of the flexural mode at the window's smallest q (the slowest there):
    T the sampled time, tau_f measured from the block means where they resolve it, else
    the model 1 / (a_f D_f kappa^R q^4) (compare.measure.flexural_relaxation_time);
    "warning" the sentence for `oddmem fit` below MIN_RELAXATION_TIMES (else None);
    "half_to_half": half_to_half."""
    index = int(np.argmin(np.abs(spectrum.q - result["window"][0])))
    measured, model = measure.flexural_relaxation_time(run, spectrum, index)
    tau = measured if math.isfinite(measured) else model
    sampled = measure.sampled_time(run)
    value = sampled / tau if tau > 0 else float("nan")
    q = float(spectrum.q[index])
    out = {"value": float(value), "T": float(sampled), "tau_f": float(tau),
           "tau_source": ("measured: tau_int of the C_ff block means" if math.isfinite(measured)
                          else "model: 1/(a_f D_f kappa^R q^4), kappa^R from the measured C_ff"),
           "tau_measured": float(measured), "tau_model": float(model), "q": q,
           "minimum": MIN_RELAXATION_TIMES, "warning": None,
           "half_to_half": half_to_half(spectrum, result, refit)}
    if not value >= MIN_RELAXATION_TIMES:
        out["warning"] = (f"the run sampled T / tau_f = {value:.3g} relaxation times of its "
                          f"slowest mode in the window (q = {q:.4g}, tau_f = {tau:.3g}, "
                          f"{out['tau_source'].split(':')[0]}), fewer than "
                          f"{MIN_RELAXATION_TIMES}: the small-q spectra and their errors are "
                          "not converged; run longer (docs/run-size.md)")
    return out


def half_to_half(spectrum, result, refit):
    """eta fitted on the first and on the second half of the blocks in the same window
    and with the same tension rule: {"first", "second", "difference" (second - first),
    "error" (the halves' errors in quadrature), "z"}; a note where there are fewer than
    four blocks."""
    nb = spectrum.blocks["ff"].shape[0]
    if nb < 4:
        return {"note": f"{nb} blocks: halves need at least 4"}
    window = result["window"]
    first = refit(spectrum.block_range(0, nb // 2), window=window)["eta"]
    second = refit(spectrum.block_range(nb // 2, nb), window=window)["eta"]
    diff = second["value"] - first["value"]
    err = math.hypot(first["error"], second["error"])
    return {"first": _short(first), "second": _short(second), "difference": float(diff),
            "error": float(err), "z": float(diff / err) if err > 0 else float("nan")}


def systematics(spectrum, result, refit, pressure=float("nan")):
    """eta refitted with one choice changed: "tension_free" (sigma_R fitted),
    "tension_fixed" (fixed at -P, the measured mean pressure), "window_0.2" and
    "window_0.4" (the automatic window's upper end at 0.2 and 0.4 q_th); each
    {"value", "error", "at_bound", "shift" (value - the fit's eta), "rule"}, or a "note"
    where the variant does not apply (no measured pressure; a window given by hand)."""
    eta = result["eta"]["value"]
    window = result["window"]
    variants = {"tension_free": dict(tension="free", window=window)}
    notes = {}
    if math.isfinite(pressure):
        variants["tension_fixed"] = dict(tension=-float(pressure), window=window)
    else:
        notes["tension_fixed"] = "no measured pressure: the tension cannot be fixed at -P"
    for fraction in SYSTEMATIC_FRACTIONS:
        key = f"window_{fraction:g}"
        if result["window_rule"].startswith("given"):
            notes[key] = "the window was given (--window): no automatic window to vary"
        else:
            variants[key] = dict(window=None, window_fraction=fraction)
    out = {key: {"note": note} for key, note in notes.items()}
    for key, changes in variants.items():
        got = refit(spectrum, **changes)
        rule = (got["tension_rule"] if key.startswith("tension") else
                f"q <= {got['window'][1]:.4g} (automatic window, "
                f"{changes['window_fraction']:g} q_th)")
        out[key] = {**_short(got["eta"]), "shift": float(got["eta"]["value"] - eta),
                    "rule": rule}
    return {key: out[key] for key in ("tension_free", "tension_fixed",
                                      *(f"window_{f:g}" for f in SYSTEMATIC_FRACTIONS))}


def _short(exponent):
    return {"value": float(exponent["value"]), "error": float(exponent["error"]),
            "at_bound": bool(exponent.get("at_bound", False))}
