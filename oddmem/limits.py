"""Measured time-step stability limits of both methods, for the pre-run warning
(`oddmem run` prints one line to stderr when a scene's dt exceeds them;
docs/validation/tradeoff.md).

spectral: the linear terms are integrated exactly (no linear limit; harmonic statistics
    exact at any dt). The explicit flexural flux d_i(sigma_ij d_j f) limits dt through
    the stress fluctuations, which grow with x = kT Y / kappa (Y = 4 mu (lam + mu) /
    (lam + 2 mu), the 2-D Young modulus). Measured (benchmarks/spectral_dt_limit.py,
    n = 32, h = 1, D_f = 1, barostat, order 2, no blow-up within 20 time units):

        x = kT Y / kappa      13.3    53.3    213
        dt_max                0.117   0.013   0.0045

    plus kappa/kT = 10 and 100 at lam = mu = 20 (x = 5.3, 0.53): > 0.19, and K_odd = 10 at
    lam = mu = 20: 0.012 (odd moduli barely move it). `spectral_dt_limit` interpolates
    log dt_max linearly in log x through these points, extrapolates below with the first
    slope and above with slope -1 (steeper than measured: conservative), and scales as
    h^2 / D_f (the unstable modes sit at q_max = pi / h and the flux carries D_f).
    No limit without noise (kT = 0) or with `[spectral] nonlinear = false`.

mesh: the exact linear limit of the lattice about the flat sheet
    dt < min(1 / (12 sqrt3 D_f kappa), sqrt3 / (4 D (lam + 8 C2 + 2 mu)))
    (docs/mesh.md; the solver itself refuses a dt above the probe's exact value with
    exit 2). Finite temperature lowers it through large local strains. Measured
    (16 x 16, barostat, 300 time units, docs/validation/tradeoff.md): lam = mu = 5 or 10 at
    kappa/kT = 5 survive 0.7x the linear limit; at kappa/kT = 2 (lam = mu = 5) the
    sheet folds (exit 3) even at dt = 0.004 = 0.14x the linear limit, so for
    kT/kappa >= MESH_FOLDING_KT_OVER_KAPPA the warning says that no dt is known to be safe.

Accuracy (a note, not a warning): well below its blow-up limit the spectral step still
biases *anharmonic* equal-time statistics once s = D_f kappa q_max^4 dt > 1
(q_max^2 = (pi/h_x)^2 + (pi/h_y)^2; docs/validation/spectral.md, benchmarks/spectral_dt_bias.py:
mean |grad f|^2 -2 % at s = 2, -7 % at 4, -11 % at 12, -18 % at 39; C_ff at intermediate
q about a third of that). `accuracy_note` says so when the box is anharmonic (larger
than l_th).
"""
from __future__ import annotations

import math

import numpy as np

from .linear import thermal_length_classical, young_modulus

SPECTRAL_X = np.array([13.33, 53.33, 213.3])        # kT Y / kappa
SPECTRAL_DT = np.array([0.117, 0.013, 0.0045])      # measured dt_max at h = D_f = 1
SPECTRAL_HIGH_SLOPE = -1.0                          # d log dt / d log x beyond the data
MESH_FOLDING_KT_OVER_KAPPA = 0.5                    # see module docstring


def spectral_dt_limit(scene):
    """Estimated largest stable dt of the spectral solver (None: no limit)."""
    m, n = scene.model, scene.noise
    if n.kT <= 0 or not scene.spectral.nonlinear:
        return None
    Y = young_modulus(m.lam, m.mu)
    if not Y > 0:
        return None
    lx, ldt = np.log(SPECTRAL_X), np.log(SPECTRAL_DT)
    x = math.log(n.kT * Y / m.kappa)
    if x <= lx[0]:
        slope = (ldt[1] - ldt[0]) / (lx[1] - lx[0])
        log_dt = ldt[0] + slope * (x - lx[0])
    elif x >= lx[-1]:
        log_dt = ldt[-1] + SPECTRAL_HIGH_SLOPE * (x - lx[-1])
    else:
        log_dt = float(np.interp(x, lx, ldt))
    return math.exp(log_dt) * min(scene.grid_spacing) ** 2 / n.D_f


def mesh_linear_dt_limit(scene):
    """Closed-form linear limit of the lattice (bending and in-plane branches)."""
    m, n = scene.model, scene.noise
    bending = 1.0 / (12.0 * math.sqrt(3.0) * n.D_f * m.kappa)
    longitudinal = scene.lam_continuum + 2.0 * m.mu
    if not longitudinal > 0:   # odd-stabilized auxetic sheet: formula not applicable
        return bending
    return min(bending, math.sqrt(3.0) / (4.0 * n.D * longitudinal))


def dt_limit(scene):
    """Estimated dt stability limit of the scene's method (None: none known)."""
    if scene.run.method == "spectral":
        return spectral_dt_limit(scene)
    return mesh_linear_dt_limit(scene)


def spectral_bias_number(scene):
    """s = D_f kappa q_max^4 dt of a spectral scene (see the module docstring)."""
    hx, hy = scene.grid_spacing
    q_max2 = (math.pi / hx) ** 2 + (math.pi / hy) ** 2
    return scene.noise.D_f * scene.model.kappa * q_max2 ** 2 * scene.run.dt


def accuracy_note(scene):
    """One-line note if a spectral dt biases the anharmonic statistics of the scene's box,
    else None."""
    m, n = scene.model, scene.noise
    if scene.run.method != "spectral" or n.kT <= 0 or not scene.spectral.nonlinear:
        return None
    if not young_modulus(m.lam, m.mu) > 0:
        return None
    l_th = thermal_length_classical(m.kappa, n.kT, m.lam, m.mu)
    s = spectral_bias_number(scene)
    if max(scene.box_lengths) <= l_th or s <= 1.0:
        return None
    return (f"note: D_f kappa q_max^4 dt = {s:.2g} > 1 in a box larger than l_th = "
            f"{l_th:.3g}: the explicit step biases anharmonic equal-time statistics "
            "(measured: mean |grad f|^2 -2 % at 2, -7 % at 4, -18 % at 39; C_ff about a "
            f"third of that; docs/spectral.md); dt <~ {scene.run.dt / s:.2g} keeps it small")


def dt_warning(scene):
    """One-line warning if scene.run.dt exceeds the estimated limit, else None."""
    if (scene.run.method == "mesh"
            and scene.noise.kT >= MESH_FOLDING_KT_OVER_KAPPA * scene.model.kappa):
        return (f"warning: kT/kappa = {scene.noise.kT / scene.model.kappa:.3g} >= "
                f"{MESH_FOLDING_KT_OVER_KAPPA:g}: the mesh folded there at every dt tried "
                "(docs/validation/tradeoff.md); expect exit 3")
    lim = dt_limit(scene)
    if lim is None or scene.run.dt <= lim:
        return None
    return (f"warning: [run] dt = {scene.run.dt:g} exceeds the measured stability limit "
            f"~{lim:.3g} of the {scene.run.method} method for these moduli and kT "
            "(docs/validation/tradeoff.md); expect a blow-up (exit 3)")
