"""The asymptotic exponent of a running modulus from several runs at once: the crossover
form

    M^R(x) = M_0 (1 + (x_c / x)^exponent),   x = q / q_th,

fitted to the pooled points of all runs (box sizes and seeds). For kappa^R(q) it is the
form of the Monte Carlo literature (kappa^R = kappa (1 + (q_c / q)^eta), Troster, PRB 87,
104112 (2013)); for the in-plane modulus fit 1 / mu^R(q), which grows like q^-eta_u.
At x << x_c it is the pure power law x^-exponent, with the constant M_0 as the leading
correction, so `exponent` is the asymptotic one (eta, eta_u), not a window slope; the
local exponent -d ln M^R / d ln x of the form is exponent / (1 + (x / x_c)^exponent).

It differs from the single-run fits' model "crossover" (compare.fit.single: kappa^R =
kappa + c q^-eta, the bare kappa fixed, one run's window) in two ways: M_0 is free, since
a lattice (the mesh) or the cutoff renormalises the bare modulus, and the points of many
runs are fitted together, so that the small boxes fix the crossover and the large ones
the power law.

The fit is least squares in ln M^R, each point weighted by its relative error. Its
error is the delete-one-group jackknife, a group being one run (one seed of one box):
the seed-to-seed error, which also says how much the estimate leans on a single box.
The covariance error, scaled by sqrt(chi2/dof) where that exceeds 1, is reported next
to it.

`asymptotic_exponents` applies it to runs binned by compare.kappa_shells.
running_moduli_bins: eta from kappa^R, eta_u from 1 / mu^R (even sheets), on x <= 0.5
and below each mesh run's lattice cap (`oddmem fit --crossover`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..measure import mean_and_error

X_C_BOUNDS = (1e-4, 100.0)      # x_c: the crossover scale in units of q_th
EXPONENT_BOUNDS = (0.0, 2.0)


def crossover_log(params, x):
    """ln of M_0 (1 + (x_c / x)^exponent), params = (ln M_0, ln x_c, exponent)."""
    return params[0] + np.log1p(np.exp(params[2] * (params[1] - np.log(x))))


def local_exponent(x, exponent, x_c):
    """-d ln M^R / d ln x of the crossover form."""
    return exponent / (1 + (np.asarray(x, float) / x_c) ** exponent)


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

    def as_dict(self):
        return dict(self.__dict__)


def _stack(groups):
    x, v, rel = (np.concatenate([np.asarray(g[k], float) for g in groups]) for k in range(3))
    ok = np.isfinite(x) & np.isfinite(v) & np.isfinite(rel) & (x > 0) & (v > 0) & (rel > 0)
    return x[ok], np.log(v[ok]), 1.0 / rel[ok]


def _least_squares(x, y, w, start):
    p0 = (float(np.min(y)), np.log(0.3), start)
    lo = [-np.inf, np.log(X_C_BOUNDS[0]), EXPONENT_BOUNDS[0]]
    hi = [np.inf, np.log(X_C_BOUNDS[1]), EXPONENT_BOUNDS[1]]
    return least_squares(lambda p: (crossover_log(p, x) - y) * w, p0, bounds=(lo, hi))


def fit_crossover(groups, start=0.8):
    """groups: one (x, value, relative error) triple of arrays per run. Returns a
    CrossoverFit; raises ValueError with fewer than 4 usable points."""
    x, y, w = _stack(groups)
    if len(x) < 4:
        raise ValueError(f"the crossover form needs at least 4 points (got {len(x)})")
    res = _least_squares(x, y, w, start)
    dof = max(len(x) - 3, 1)
    chi2_dof = float(np.sum(res.fun ** 2) / dof)
    cov = np.linalg.pinv(res.jac.T @ res.jac) * max(chi2_dof, 1.0)
    leave_out = []
    if len(groups) >= 2:
        for i in range(len(groups)):
            xi, yi, wi = _stack(groups[:i] + groups[i + 1:])
            if len(xi) >= 4:
                leave_out.append(_least_squares(xi, yi, wi, res.x[2]).x[2])
    n = len(leave_out)
    jack = (float(np.sqrt((n - 1) / n * np.sum((np.array(leave_out) - np.mean(leave_out))
                                                 ** 2))) if n >= 2 else float("nan"))
    x_c = float(np.exp(res.x[1]))
    pinned = not X_C_BOUNDS[0] * (1 + 1e-6) < x_c < X_C_BOUNDS[1] * (1 - 1e-6)
    return CrossoverFit(float(res.x[2]), jack, float(np.sqrt(cov[2, 2])), chi2_dof,
                        float(np.exp(res.x[0])), x_c, len(x), len(groups), pinned)


# ------------------------------------------------- runs' binned moduli (kappa_shells) --
X_MAX = 0.5                       # fitted bins: x = q / q_th <= X_MAX ...
X_MAX_SYSTEMATICS = (0.3, 1.0)    # ... and these, as systematics
# the lowest shells of a periodic box (q < 2 q_min: q_min and its diagonal) carry the
# box's discreteness: their local exponents scatter by +-0.1 about those of a box twice
# as large at the same x (docs/validation/even_membrane.md); fitted from 2 q_min up
Q_MIN_MULTIPLE = 2.0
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


def run_groups(runs, exponent, x_max=X_MAX, lattice_factor=1.0, q_min_multiple=Q_MIN_MULTIPLE):
    """fit_crossover's groups: each run's bins with x <= x_max, x <= lattice_factor x its
    lattice cap and q >= q_min_multiple x its lowest q."""
    out = []
    for bins in runs:
        x, v, rel = binned_modulus(bins, exponent)
        keep = ((x <= min(x_max, lattice_factor * lattice_cap(bins)))
                & (x >= q_min_multiple * x[0] * (1 - 1e-9)))
        out.append((x[keep], v[keep], rel[keep]))
    return out


def asymptotic_exponents(runs, x_max=X_MAX):
    """{"eta": ..., "eta_u": ...} of several runs of one sheet (their
    running_moduli_bins; box sizes and seeds): each CrossoverFit.as_dict() on the bins
    x <= x_max and q >= 2 q_min of each run, with "x_max", "q_min_multiple" and
    "systematics" (the exponent, its error and chi2/dof at x_max = 0.3 and 1, with the
    mesh's lattice cap doubled, and from q_min and from 3 q_min)."""
    out = {}
    for exponent in OBSERVABLES:
        res = fit_crossover(run_groups(runs, exponent, x_max), START[exponent]).as_dict()
        variants = {f"x_max={xm:g}": (xm, 1.0, Q_MIN_MULTIPLE) for xm in X_MAX_SYSTEMATICS}
        variants["lattice cap x2"] = (x_max, 2.0, Q_MIN_MULTIPLE)
        variants["from q_min"] = (x_max, 1.0, 1.0)
        variants["from 3 q_min"] = (x_max, 1.0, 3.0)
        res["x_max"], res["q_min_multiple"], res["systematics"] = x_max, Q_MIN_MULTIPLE, {}
        for name, (xm, factor, low) in variants.items():
            f = fit_crossover(run_groups(runs, exponent, xm, factor, low), START[exponent])
            res["systematics"][name] = {"value": f.exponent, "error": f.error,
                                        "chi2_dof": f.chi2_dof}
        out[exponent] = res
    return out
