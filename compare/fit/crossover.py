"""The asymptotic exponent of a running modulus from several runs at once (box sizes and
seeds), fitted to the pooled points of all runs with one of two forms (x = q / q_th):

    "power":      M^R(x) = A x^-exponent
    "crossover":  M^R(x) = M_0 (1 + (x_c / x)^exponent)

For kappa^R(q) the exponent is eta; for the in-plane modulus the fit takes 1 / mu^R(q),
which grows like q^-eta_u. The crossover form is that of the Monte Carlo literature
(kappa^R = kappa (1 + (q_c / q)^eta), e.g. Troster, PRB 87, 104112 (2013)), a power law
at x << x_c with the constant as its leading correction; its local exponent is
exponent / (1 + (x / x_c)^exponent). It differs from the single-run fits' model
"crossover" (compare.fit.single: the bare kappa fixed, one run's window) in that M_0 is
free (a lattice or the cutoff renormalises the bare modulus) and many runs are fitted
together. On the even membrane the data do not follow it across the crossover
(docs/validation/even_membrane.md: fitted on x <= 0.5 it extrapolates the crossover's
curvature to eta = 0.97), so `asymptotic_exponents` fits the power law on the
asymptotic bins only and keeps the crossover form as a systematic.

The fit is least squares in ln M^R, each point weighted by its relative error. Its error
is the delete-one-group jackknife, a group being one run (one seed of one box): the
seed-to-seed error, which also says how much the estimate leans on a single box. The
covariance error, scaled by sqrt(chi2/dof) where that exceeds 1, is reported next to it.

`asymptotic_exponents` applies it to runs binned by compare.kappa_shells.
running_moduli_bins: eta from kappa^R, eta_u from 1 / mu^R (even sheets), on x <= 0.15
from 3 q_min of each run and below each mesh run's lattice cap (`oddmem fit
--asymptotic`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..measure import mean_and_error
from .single import chi2_scale

X_C_BOUNDS = (1e-4, 100.0)      # x_c: the crossover scale in units of q_th
EXPONENT_BOUNDS = (0.0, 2.0)


def crossover_log(params, x):
    """ln of M_0 (1 + (x_c / x)^exponent), params = (ln M_0, ln x_c, exponent)."""
    return params[0] + np.log1p(np.exp(params[2] * (params[1] - np.log(x))))


@dataclass
class CrossoverFit:
    exponent: float
    error: float            # delete-one-group jackknife (NaN with fewer than 2 groups)
    fit_error: float        # covariance error, scaled by sqrt(chi2/dof) where > 1
    chi2_dof: float
    amplitude: float        # M_0
    x_c: float
    n_points: int
    n_groups: int
    x_c_at_bound: bool = False  # x_c pinned at X_C_BOUNDS: no crossover seen in the data
    error_kind: str = "delete-one-run jackknife (seed to seed)"
    model: str = "crossover"    # or "power": A x^-exponent (amplitude A, x_c infinite)

    def as_dict(self):
        return dict(self.__dict__)


def _stack(groups):
    x, v, rel = (np.concatenate([np.asarray(g[k], float) for g in groups]) for k in range(3))
    ok = np.isfinite(x) & np.isfinite(v) & np.isfinite(rel) & (x > 0) & (v > 0) & (rel > 0)
    return x[ok], np.log(v[ok]), 1.0 / rel[ok]


MODELS = ("power", "crossover")
N_PARAMS = {"power": 2, "crossover": 3}


def power_log(params, x):
    """ln of A x^-exponent, params = (ln A, exponent)."""
    return params[0] - params[1] * np.log(x)


def _least_squares(x, y, w, start, model):
    """(fitted params, the result); the exponent is params[-1]."""
    if model == "power":
        return least_squares(lambda p: (power_log(p, x) - y) * w,
                             (float(np.mean(y + start * np.log(x))), start),
                             bounds=([-np.inf, EXPONENT_BOUNDS[0]], [np.inf, EXPONENT_BOUNDS[1]]))
    p0 = (float(np.min(y)), np.log(0.3), start)
    lo = [-np.inf, np.log(X_C_BOUNDS[0]), EXPONENT_BOUNDS[0]]
    hi = [np.inf, np.log(X_C_BOUNDS[1]), EXPONENT_BOUNDS[1]]
    return least_squares(lambda p: (crossover_log(p, x) - y) * w, p0, bounds=(lo, hi))


def fit_crossover(groups, start=0.8, model="crossover"):
    """groups: one (x, value, relative error) triple of arrays per run; model "crossover"
    (M_0 (1 + (x_c / x)^exponent)) or "power" (A x^-exponent, for bins already in the
    asymptotic regime). Returns a CrossoverFit; raises ValueError with fewer than
    N_PARAMS + 1 usable points."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS} (got {model!r})")
    k = N_PARAMS[model]
    x, y, w = _stack(groups)
    if len(x) < k + 1:
        raise ValueError(f"the {model} form needs at least {k + 1} points (got {len(x)})")
    res = _least_squares(x, y, w, start, model)
    chi2, dof = float(np.sum(res.fun ** 2)), len(x) - k
    chi2_dof = chi2 / dof
    # covariance errors times the Birge ratio where the model misfits (the single-run rule)
    errors = np.sqrt(np.diag(np.linalg.pinv(res.jac.T @ res.jac))) * chi2_scale(chi2, dof)
    leave_out = []
    if len(groups) >= 2:
        for i in range(len(groups)):
            xi, yi, wi = _stack(groups[:i] + groups[i + 1:])
            if len(xi) >= k + 1:
                leave_out.append(_least_squares(xi, yi, wi, res.x[-1], model).x[-1])
    n = len(leave_out)
    jack = (float(np.sqrt((n - 1) / n * np.sum((np.array(leave_out) - np.mean(leave_out))
                                                 ** 2))) if n >= 2 else float("nan"))
    if model == "power":
        return CrossoverFit(float(res.x[1]), jack, float(errors[1]), chi2_dof,
                            float(np.exp(res.x[0])), math.inf, len(x), len(groups), False,
                            model="power")
    x_c = float(np.exp(res.x[1]))
    pinned = not X_C_BOUNDS[0] * (1 + 1e-6) < x_c < X_C_BOUNDS[1] * (1 - 1e-6)
    return CrossoverFit(float(res.x[2]), jack, float(errors[2]), chi2_dof,
                        float(np.exp(res.x[0])), x_c, len(x), len(groups), pinned)


# ------------------------------------------------- runs' binned moduli (kappa_shells) --
X_MAX = 0.15  # the asymptotic bins: x = q / q_th <= X_MAX (the one-loop RG's local eta
#               is within 0.03 of 0.8 there), fitted with a pure power law ...
# ... from Q_MIN_MULTIPLE q_min of each run: the lowest shells of a periodic box carry
# its discreteness (local exponents on [q_min, 4 q_min] scatter by +-0.1 about those of
# a box twice as large at the same x: docs/validation/even_membrane.md)
Q_MIN_MULTIPLE = 3.0
# the systematics: (name, model, x_max, q_min multiple, lattice-cap factor)
SYSTEMATICS = (("x_max=0.1", "power", 0.1, Q_MIN_MULTIPLE, 1.0),
               ("x_max=0.2", "power", 0.2, Q_MIN_MULTIPLE, 1.0),
               ("from 2 q_min", "power", X_MAX, 2.0, 1.0),
               ("from 4 q_min", "power", X_MAX, 4.0, 1.0),
               ("lattice cap x2", "power", X_MAX, Q_MIN_MULTIPLE, 2.0),
               ("crossover form, x_max=0.5", "crossover", 0.5, 2.0, 1.0))
# exponent: (binned block means, their scale, modulus = scale x mean (else scale / mean))
OBSERVABLES = {"eta": ("q4_C_ff_blocks", "kappa_scale", False),
               "eta_u": ("q2_C_TT_blocks", "inv_mu_scale", True)}
START = {"eta": 0.8, "eta_u": 0.4}


def binned_modulus(bins, exponent):
    """(x, value, relative error) per bin of one run's `compare.kappa_shells.
    running_moduli_bins`: kappa^R for "eta", 1 / mu^R for "eta_u"; the error from the
    block means (autocorrelation-corrected, compare.measure.mean_and_error)."""
    key, scale, linear = OBSERVABLES[exponent]
    g, se, _ = mean_and_error(np.array(bins[key], float))
    value = bins[scale] * g if linear else bins[scale] / g
    return np.array(bins["q"]) / bins["q_th"], value, se / g


def lattice_cap(bins):
    """The largest x at which a run's bins are fitted: its q_lattice / q_th (mesh; the
    harmonic lattice corrections stay below 2 % below it), infinite for spectral runs."""
    q_lat = bins.get("q_lattice")
    return math.inf if q_lat is None or not math.isfinite(q_lat) else q_lat / bins["q_th"]


def run_groups(runs, exponent, x_max=X_MAX, lattice_factor=1.0, q_min_multiple=Q_MIN_MULTIPLE,
               predicted=None):
    """fit_crossover's groups: each run's bins with x <= x_max, x <= lattice_factor x its
    lattice cap and q >= q_min_multiple x its lowest q. predicted: one function per run,
    q -> the modulus a theory predicts (kappa^R, or 1 / mu^R), to fit in place of the
    measured values with the same points and weights."""
    out = []
    for i, bins in enumerate(runs):
        x, v, rel = binned_modulus(bins, exponent)
        keep = ((x <= min(x_max, lattice_factor * lattice_cap(bins)))
                & (x >= q_min_multiple * x[0] * (1 - 1e-9)))
        if predicted is not None:
            v = np.asarray(predicted[i](x * bins["q_th"]), float)
        out.append((x[keep], v[keep], rel[keep]))
    return out


def asymptotic_exponents(runs, x_max=X_MAX, predicted=None):
    """{"eta": ..., "eta_u": ...} of several runs of one sheet (their
    running_moduli_bins; box sizes and seeds): each CrossoverFit.as_dict() of the pure
    power law on the bins x <= x_max and q >= Q_MIN_MULTIPLE q_min of each run (mesh:
    below its lattice cap), with "x_max", "q_min_multiple" and "systematics" {name:
    the exponent, its error, chi2/dof, model} for each of SYSTEMATICS (other windows,
    finite-size cuts, lattice cap, and the crossover form on x <= 0.5); a variant with
    too few points says so in "note". predicted: {exponent: one function per run, q ->
    the RG's modulus}; then "predicted_window" is the same fit of the predicted values
    (same points, weights and model) and "z" the difference over the error."""
    out = {}
    for exponent in OBSERVABLES:
        res = fit_crossover(run_groups(runs, exponent, x_max), START[exponent],
                            model="power").as_dict()
        if predicted is not None:
            rg = fit_crossover(run_groups(runs, exponent, x_max, predicted=predicted[exponent]),
                               START[exponent], model="power")
            res["predicted_window"] = rg.exponent
            res["z"] = (res["exponent"] - rg.exponent) / res["error"]
        res["x_max"], res["q_min_multiple"], res["systematics"] = x_max, Q_MIN_MULTIPLE, {}
        for name, model, xm, low, factor in SYSTEMATICS:
            try:
                f = fit_crossover(run_groups(runs, exponent, xm, factor, low),
                                  START[exponent], model=model)
            except ValueError as err:
                res["systematics"][name] = {"note": str(err)}
                continue
            res["systematics"][name] = {"value": f.exponent, "error": f.error,
                                        "chi2_dof": f.chi2_dof, "model": model}
        out[exponent] = res
    return out
