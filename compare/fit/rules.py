"""The rules the exponent fits share (docs/validation/fit.md): the automatic window, the
tension rule, the zero-tension check, the exponent bounds, the weighted least-squares
call, and the inputs of a fit that come from the run.

Window rule (automatic, `--window` overrides): q from the smallest measured q up to
q_max = min(WINDOW_FRACTION q_th, q_iso / 2, q_lattice): q_iso the largest isotropic |q|
of the grid, q_lattice (mesh runs) the smallest |q| where the harmonic lattice
corrections (compare.lattice.LatticeSymbols) exceed LATTICE_TOL. WINDOW_FRACTION comes
from the synthetic study of docs/validation/fit.md (the crossover bias below the
statistical error with enough points). If the window holds fewer than MIN_POINTS cut
points, the MIN_POINTS smallest q are used and the result says `window_extended`.

Tension rule (`tension`): "free" fits sigma_R; a number fixes it; "auto" fixes it at the
measured tension -P (the run's mean pressure) where a barostat holds the pressure, and
fits it freely otherwise (a fixed box holds a tension, DESIGN 3.5). A free sigma_R trades
with eta (both bend 1/C_ff upwards at small q): the study shows that fixing it where the
physics fixes it removes most of the bound-pinning.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from ..lattice import LatticeSymbols
from ..measure import integrated_time

MIN_POINTS = 5
N_BOOT = 200
WINDOW_FRACTION = 0.3   # q_max / q_th (docs/validation/fit.md: RG crossover bias < errors)
LATTICE_TOL = 0.02      # mesh: largest relative lattice correction inside the window


def auto_window(q, q_th, q_iso, q_lattice=math.inf, fraction=WINDOW_FRACTION):
    """([q_lo, q_hi], extended): the measured q up to min(fraction q_th, q_iso / 2,
    q_lattice); the MIN_POINTS smallest q where fewer lie there (extended)."""
    q = np.sort(np.asarray(q, float))
    q_max = min(fraction * q_th, 0.5 * q_iso, q_lattice)
    inside = q[q <= q_max * (1 + 1e-12)]
    extended = len(inside) < MIN_POINTS
    if extended:
        inside = q[:MIN_POINTS]
    return [float(inside[0]), float(inside[-1])], extended


def window_rule_text(fraction=WINDOW_FRACTION):
    return (f"q <= min({fraction:g} q_th, q_iso / 2, q_lattice) (q_lattice: mesh lattice "
            f"corrections below {LATTICE_TOL:g})")


ZERO_PRESSURE_Z = 3.0   # |P| / se(P) above this: not zero (false alarm 0.27 % per run)


def zero_tension_check(barostat_target=None, pressure=float("nan"),
                       pressure_error=float("nan"), tension="auto", pressure_blocks=None):
    """Is the sampled state at zero tension? {"status", "pressure", "error", "z",
    "warning", "pressure_blocks"}: status "zero within its error" (|P| <= ZERO_PRESSURE_Z
    se(P)), "not zero" or "not checked" (fewer than two block pressures: none in a file
    written before they were recorded, NaN for the blocks of such a file resumed), with
    "reason" saying which (pressure_blocks: how many finite block pressures the file
    holds, None: not known). warning: the sentence for `oddmem fit` when the tension
    rule "auto" fixed sigma = -P under a barostat while P is not zero (the exponents
    then belong to a tensed sheet; "free" advice), else None."""
    p, se = float(pressure), float(pressure_error)
    out = {"pressure": p, "error": se, "z": float("nan"), "warning": None,
           "pressure_blocks": pressure_blocks}
    if not (math.isfinite(p) and math.isfinite(se)):
        out["status"] = "not checked"
        out["reason"] = not_checked_reason(pressure_blocks)
        return out
    z = abs(p) / se if se > 0 else (0.0 if p == 0 else math.inf)
    out.update(z=z, status="zero within its error" if z <= ZERO_PRESSURE_Z else "not zero")
    if (out["status"] == "not zero" and barostat_target is not None
            and isinstance(tension, str) and tension == "auto"):
        out["warning"] = (f"the measured pressure P = {p:.4g} +- {se:.2g} is not zero within "
                          f"its error ({z:.1f} standard errors; barostat target "
                          f"{barostat_target:g}): the tension is fixed at -P = {-p:.4g}, so "
                          "the exponents are those of a sheet under that tension, not of "
                          "the zero-tension membrane; equilibrate longer, or fit with "
                          "--tension free and compare")
    return out


def not_checked_reason(pressure_blocks):
    """Why the zero-tension check was not made, for `oddmem fit`'s line."""
    if pressure_blocks is None:
        return "no error of the mean pressure"
    if pressure_blocks == 0:
        return "no block pressures in the file"
    return (f"{pressure_blocks} block pressure{'s' if pressure_blocks > 1 else ''} in the "
            "file; the error needs two")


def resolve_tension(tension="auto", barostat_target=None, pressure=float("nan")):
    """(fixed sigma_R or None for a free fit, rule): `tension` "free", "auto" or a number.
    "auto": where a barostat holds the pressure (barostat_target not None) the tension is
    the measured -P (the run's mean pressure; the target where none was recorded),
    otherwise free."""
    if isinstance(tension, str) and tension == "free":
        return None, "free"
    if isinstance(tension, str) and tension == "auto":
        if barostat_target is None:
            return None, "free (auto: no barostat, a fixed box holds a tension)"
        p = pressure if math.isfinite(pressure) else barostat_target
        source = "measured mean pressure" if math.isfinite(pressure) else "barostat target"
        return -float(p), f"fixed at -P = {-p:.4g} (auto: barostat, {source})"
    try:
        value = float(tension)
    except (TypeError, ValueError):
        raise ValueError(f"tension must be 'auto', 'free' or a number (got {tension!r})"
                         ) from None
    if not math.isfinite(value):
        raise ValueError(f"tension must be finite (got {value})")
    return value, f"fixed at {value:.4g} (given)"


MODELS = ("crossover", "power")
DEFAULT_MODEL = "power"   # the local slope: the crossover model pins on RG-shaped data

# exponent bounds: keep the anomalous term distinct from the harmonic/tension terms
# (eta -> 2 would make c q^(4-eta) a second tension term); "odd_ratio": the slope of
# R = odd^R / mu^R (compare.odd_ratio), 0 or eta_u predicted
EXPONENT_BOUNDS = {"ff": (-0.5, 1.5), "u1u1": (-1.0, 1.5), "u1u2": (0.0, 4.0),
                   "odd_ratio": (-2.0, 2.0)}
BOUNDED_PARAMETER = {"ff": "eta", "u1u1": "eta_u", "u1u2": "u1u2"}  # p[1] of each fit
SLOPE_PARAMETER = {**BOUNDED_PARAMETER, "odd_ratio": "slope"}   # ... with the odd ratio's
AT_BOUND_RTOL = 1e-6   # of the bound interval: closer than this counts as at the bound


def bound_reached(kind, value, active):
    """'lower', 'upper' or None: where the fitted exponent of `kind` ended (`active`:
    least_squares' active_mask entry of the exponent)."""
    lo, hi = EXPONENT_BOUNDS[kind]
    tol = AT_BOUND_RTOL * (hi - lo)
    if active < 0 or value <= lo + tol:
        return "lower"
    if active > 0 or value >= hi - tol:
        return "upper"
    return None


def _lsq(model, p0, q, y, se, x_scale, bounds=None):
    lo = [-np.inf] * len(p0)
    hi = [np.inf] * len(p0)
    if bounds is not None:
        lo[bounds[0]], hi[bounds[0]] = bounds[1]
    p0 = np.clip(np.asarray(p0, float), np.nextafter(lo, 1), np.nextafter(hi, -1))
    res = least_squares(lambda p: (model(p, q) - y) / se, p0, x_scale=x_scale,
                        method="trf", max_nfev=2000, bounds=(lo, hi))
    return res


def _nan():
    return {"value": float("nan"), "error": float("nan"), "at_bound": False}


def _tau(blocks):
    return integrated_time(blocks)


def lattice_window_end(run, tol=None):
    """Mesh runs: the largest |q| along (q, 0) (in the run's box) up to which every
    harmonic lattice correction (compare.lattice.LatticeSymbols: ff, LL, LT, TT
    against the continuum) stays within tol (0 if the smallest q already exceeds it);
    inf for spectral runs or where none exceeds it."""
    if run.method != "mesh":
        return math.inf
    tol = LATTICE_TOL if tol is None else tol
    symbols = LatticeSymbols(run.scene, run.moduli)
    q_ref = np.sort(np.abs(run.data.qx[run.data.qx > 0])) * run.box_scale
    last = 0.0
    for q in q_ref:
        if np.max(np.abs(symbols.frame(q, 0.0))) > tol:
            return float(last / run.box_scale)
        last = q
    return math.inf


def fit_inputs(run, tension="auto"):
    """The keyword arguments of fit_exponents that come from the run: the tension rule's
    ensemble (barostat target, measured mean pressure), the lattice end and the UV
    cutoff of the RG curve (predicted_window)."""
    baro = run.scene.barostat
    return {"tension": tension, "barostat_target": None if baro is None else baro.target,
            "pressure": run.pressure, "pressure_error": run.pressure_error,
            "pressure_blocks": run.pressure_blocks,
            "q_lattice": lattice_window_end(run), "rg_cutoff": run.cutoff}
