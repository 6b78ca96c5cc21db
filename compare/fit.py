"""Exponent fits below q_th: eta (C_ff), eta_u (C_u1u1) and theta (C_u1u2 ~ q^-theta).

Models (harmonic part from the scene's bare moduli, the anomalous part fitted, so the
crossover at q_th is part of the model rather than a bias; docs/theory.md section 5):

    1/C_ff  = (area D_f / (kT L_f)) [kappa q^4 + c_f q^(4 - eta) + sigma_R q^2]
    C_u1u1  = H_u1u1(q) + c_u q^-(2 + eta_u)
    C_u1u2  = H_u1u2(q) + c_o q^-theta            (only with odd moduli)

sigma_R is the residual tension term of C_ff (DESIGN 3.5). Weighted least squares
(scipy.optimize.least_squares) with the autocorrelation-corrected standard errors;
errors from a seeded moving-block bootstrap over the block means (block length
ceil(2 tau_int)); goodness of fit chi^2/dof and its p-value.

Window rule (automatic, `--window` overrides): q from the smallest measured q up to
q_max = min(WINDOW_FRACTION q_th, q_iso / 2, q_lattice): q_iso the largest isotropic |q|
of the grid, q_lattice (mesh runs) the smallest |q| where the harmonic lattice
corrections (compare.agreement.LatticeSymbols) exceed LATTICE_TOL. WINDOW_FRACTION comes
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
from scipy.stats import chi2 as chi2_dist

from .theory import inplane_qcut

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
        raise ValueError(f"tension must be 'auto', 'free' or a number (got {tension!r})") from None
    if not math.isfinite(value):
        raise ValueError(f"tension must be finite (got {value})")
    return value, f"fixed at {value:.4g} (given)"


# ------------------------------------------------------------------------- models ---
MODELS = ("crossover", "power")
DEFAULT_MODEL = "power"   # the local slope: the crossover model pins on RG-shaped data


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


# exponent bounds: keep the anomalous term distinct from the harmonic/tension terms
# (eta -> 2 would make c q^(4-eta) a second tension term)
EXPONENT_BOUNDS = {"ff": (-0.5, 1.5), "u1u1": (-1.0, 1.5), "u1u2": (0.0, 4.0)}
BOUNDED_PARAMETER = {"ff": "eta", "u1u1": "eta_u", "u1u2": "u1u2"}  # p[1] of each fit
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


class FitResult(dict):
    """{'value', 'error', 'chi2', 'dof', 'p_value', 'params', 'n_points', ...}."""


def _fit_one(kind, q, y, se, blocks, model, p0, x_scale, report, rng, tau):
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
        for _ in range(N_BOOT):
            pick = rng.integers(0, starts, n_chunks)
            idx = (pick[:, None] + np.arange(ell)[None, :]).ravel()[:nb]
            yb = blocks[idx].mean(0)
            rb = _lsq(model, res.x, q, yb, se, x_scale, bounds)
            boot.append(report(rb.x))
        errors = {k: float(np.std([b[k] for b in boot], ddof=1)) for k in values}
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
    out = FitResult(chi2=chi2, dof=int(dof), chi2_dof=chi2 / dof if dof else float("nan"),
                    p_value=float(chi2_dist.sf(chi2, dof)) if dof else float("nan"),
                    n_points=int(len(q)), error_method=method, params=[float(v) for v in res.x],
                    kind=kind, at_bound=bool(np.any(res.active_mask != 0)))
    for k, v in values.items():
        out[k] = {"value": float(v), "error": errors[k], "at_bound": False}
    side = bound_reached(kind, float(res.x[1]), int(res.active_mask[1]))
    if side:
        name = BOUNDED_PARAMETER[kind]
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


def fit_exponents(spectrum, m, area, q_th, window=None, q_iso=None, seed=0, tension="auto",
                  barostat_target=None, pressure=float("nan"), q_lattice=math.inf,
                  model=None, window_fraction=None, pressure_error=float("nan"),
                  pressure_blocks=None):
    """Fit eta, eta_u, theta and the tension on a Spectrum (compare.measure).
    tension: "auto" | "free" | a number (resolve_tension; "auto" needs barostat_target
    and the measured mean pressure, without them it is free); q_lattice: the mesh's
    lattice end of the automatic window; model: "crossover" or "power" (default
    DEFAULT_MODEL); window_fraction: q_max / q_th of the automatic window (default
    WINDOW_FRACTION); pressure_error: the mean pressure's standard error (from the block
    pressures; NaN: unknown), pressure_blocks: how many block pressures it comes from
    (None: unknown). The result says which model, tension and window rule were
    used (`model`, `tension_rule`, `window_rule`) and whether the measured pressure is
    zero within its error (`zero_tension`: zero_tension_check)."""
    from .theory import predicted_exponents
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
    q = sp.q
    pred = predicted_exponents(m.codim, m.K_odd, m.A_odd)
    tau = lambda name: np.ones(1) if sp.blocks[name].shape[0] < 8 else _tau(sp.blocks[name])
    out = {"window": [float(window[0]), float(window[1])], "window_extended": bool(extended),
           "window_rule": rule, "q_lattice": float(q_lattice), "tension_rule": tension_rule,
           "zero_tension": zero_tension_check(barostat_target, pressure, pressure_error,
                                              tension, pressure_blocks),
           "q_th": float(q_th), "n_blocks": int(sp.blocks["ff"].shape[0])}

    # C_ff: eta and the residual tension
    model_name = DEFAULT_MODEL if model is None else model
    if model_name not in MODELS:
        raise ValueError(f"model must be one of {MODELS} (got {model_name!r})")
    out["model"] = model_name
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
                      lambda p: {"eta": p[1], "tension": p[2]}, rng, tau("ff"))
        out["eta"], out["tension"] = ff.pop("eta", _nan()), ff.pop("tension", _nan())
        out["tension"]["fixed"] = False
    else:
        ff = _fit_one("ff", q, y, sp.se["ff"], sp.blocks["ff"], model,
                      [math.log(c0), pred["eta"]], [1.0, 0.1],
                      lambda p: {"eta": p[1]}, rng, tau("ff"))
        out["eta"] = ff.pop("eta", _nan())
        out["tension"] = {"value": float(fixed_sigma), "error": 0.0, "at_bound": False,
                          "fixed": True}
    out["fits"] = {"ff": ff}

    # C_u1u1: eta_u
    model, harm = _inplane_model(m, area, "u1u1", 2.0, model_name)
    y = sp.mean["u1u1"]
    h0 = _inplane_model(m, area, "u1u1", 2.0)[1](q[0])
    c0 = max(y[0] - harm(q[0]), 0.1 * h0) * q[0] ** (2 + pred["eta_u"])
    uu = _fit_one("u1u1", q, y, sp.se["u1u1"], sp.blocks["u1u1"], model,
                  [c0, pred["eta_u"]], [abs(c0), 0.1],
                  lambda p: {"eta_u": p[1]}, rng, tau("u1u1"))
    out["eta_u"] = uu.pop("eta_u", _nan())
    out["fits"]["u1u1"] = uu

    # C_u1u2: theta, only where the scene has odd moduli
    if m.K_odd != 0.0 or m.A_odd != 0.0:
        model, harm = _inplane_model(m, area, "u1u2", 0.0, model_name)
        y = sp.mean["u1u2"]
        th0 = pred["u1u2"]
        h0 = _inplane_model(m, area, "u1u2", 0.0)[1](q[0])
        c0 = (y[0] - harm(q[0])) * q[0] ** th0
        if c0 == 0 or not np.isfinite(c0):
            c0 = 0.1 * h0 * q[0] ** th0
        o = _fit_one("u1u2", q, y, sp.se["u1u2"], sp.blocks["u1u2"], model,
                     [c0, th0], [abs(c0), 0.1], lambda p: {"u1u2": p[1]}, rng, tau("u1u2"))
        out["u1u2"] = o.pop("u1u2", _nan())
        out["fits"]["u1u2"] = o
    else:
        out["u1u2"] = _nan()
        out["fits"]["u1u2"] = {"note": "no odd moduli: C_u1u2 vanishes"}
    out["predicted"] = pred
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


def _nan():
    return {"value": float("nan"), "error": float("nan"), "at_bound": False}


def _tau(blocks):
    from .measure import integrated_time
    return integrated_time(blocks)


# -------------------------------------------------------------------- master curve ---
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
    from .measure import radial_spectrum
    from .reports import fit_inputs, thermal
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
           "odd": m.K_odd != 0.0 or m.A_odd != 0.0}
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
    return [(float(c / k), float(chi2_dist.sf(c, k))) if k else (float("nan"), float("nan"))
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
    "error_method", "model", "amplitude", "tension": {"rule", "per_run"}, "runs" (each
    with chi2_points: its points' chi^2 per point in each fit, so a run that breaks a
    fit is named), "warnings" (a run's points with p < RUN_MISFIT_P; a barostat run whose
    P is not zero within its error: zero_tension_check)}; u1u2 is NaN unless every run has an odd modulus."""
    from .measure import Run, load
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
    out = {"n_runs": len(sets), "n_points": int(x_all.size),
           "window": [float(x_all.min()), float(x_all.max())],
           "error_method": "bootstrap over runs and blocks", "n_boot": int(n_boot),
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
                     "n_points": n_points}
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
