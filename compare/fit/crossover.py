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
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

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
    return CrossoverFit(float(res.x[2]), jack, float(np.sqrt(cov[2, 2])), chi2_dof,
                        float(np.exp(res.x[0])), float(np.exp(res.x[1])), len(x),
                        len(groups))
