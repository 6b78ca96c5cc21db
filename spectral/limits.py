"""Measured time-step stability limits and accuracy of the spectral method, for the
pre-run warning (`oddmem run` prints one line to stderr when a scene's dt exceeds them;
docs/validation/dt_warning.md), and its advice on [acceleration].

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
    slope and above with slope -1.5 (the odd rows beyond x = 213 fall with -1.3 to -1.6;
    -1 was not conservative there), and scales as
    h^2 / D_f (the unstable modes sit at q_max = pi / h and the flux carries D_f).
    No limit without noise (kT = 0) or with `[spectral] nonlinear = false`.

    Odd moduli enter through `flux_modulus` in place of Y: the larger of Y_odd =
    4 (mu^2 + K^2)(lam + mu) / (mu (lam + 2 mu) + K^2 + A K)
    (oddmem.linear.bending_young_modulus; with Y the rule let K_odd A_odd < 0 sheets near
    their stability boundary run at 20x their limit) and the unrelaxed stress modulus
    Y + sqrt(mu^2 + K^2) - mu (large K_odd of either sign, A_odd of the same sign: the
    in-plane modes rotate instead of relaxing; measured from K_odd = 100 to 1e4, limits
    0.05 to 2.5e-4, beyond x = 213 with slope -1.5; docs/validation/dt_warning.md).

Accuracy (a note, not a warning): well below its blow-up limit the spectral step still
biases *anharmonic* equal-time statistics once s = D_f kappa q_max^4 dt > 1
(q_max^2 = (pi/h_x)^2 + (pi/h_y)^2; docs/spectral.md, benchmarks/spectral_dt_bias.py:
mean |grad f|^2 -2 % at s = 2, -7 % at 4, -11 % at 12, -18 % at 39; C_ff at intermediate
q about a third of that). `accuracy_note` says so when the box is anharmonic (larger
than l_th).
"""
from __future__ import annotations

import math

import numpy as np

from oddmem.acceleration import odd_moduli_warning
from oddmem.limits import run_time
from oddmem.linear import bending_young_modulus, thermal_length_classical, young_modulus

SPECTRAL_X = np.array([13.33, 53.33, 213.3])        # kT Y / kappa
SPECTRAL_DT = np.array([0.117, 0.013, 0.0045])      # measured dt_max at h = D_f = 1
SPECTRAL_HIGH_SLOPE = -1.5     # d log dt / d log x beyond x = 213 (odd rows measured -1.3..-1.6)


def flux_modulus(lam, mu, K_odd=0.0, A_odd=0.0):
    """The modulus of the stress the explicit flexural flux d_i(sigma_ij d_j f) carries,
    for x = kT Y / kappa of `spectral_dt_limit`: the larger of

    * Y_odd (`bending_young_modulus`): the stress of slaved in-plane modes, in force
      balance (Y without odd moduli; large near the stability boundary K_odd A_odd < 0);
    * Y + sqrt(mu^2 + K_odd^2) - mu: the stress the in-plane modes leave unrelaxed. In
      the (L, T) frame D M(q) = D q^2 [[lam + 2 mu, -K], [K + A, mu]] has the eigenvalues
      D q^2 (a +- i b), a = (lam + 3 mu)/2, b^2 = K (K + A) - (lam + mu)^2 / 4: for K_odd
      and A_odd of the same sign b / a grows with K_odd, and the modes excited by the
      explicit membrane strain s = grad f grad f / 2 turn many times per step while they
      decay at D q^2 a only, so the flux sees C : s itself, not its relaxed remainder.
      C : s couples two slopes at angle theta as q_i q_j C_ijkl p_k p_l = q^2 p^2 (lam
      + mu + mu cos 2 theta + K sin 2 theta) (A_odd drops out: its stress is
      antisymmetric), whose largest value lam + mu + sqrt(mu^2 + K^2) exceeds the even
      lam + 2 mu by sqrt(mu^2 + K^2) - mu; that excess is added to the calibrated Y.
    """
    Y_odd = bending_young_modulus(lam, mu, K_odd, A_odd)
    unrelaxed = young_modulus(lam, mu) + math.hypot(mu, K_odd) - mu
    return max(Y_odd, unrelaxed)


def spectral_dt_limit(scene):
    """Estimated largest stable dt of the spectral solver (None: no limit)."""
    m, n = scene.model, scene.noise
    if n.kT <= 0 or not scene.spectral.nonlinear:
        return None
    Y = flux_modulus(m.lam, m.mu, m.K_odd, m.A_odd)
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


def spectral_bias_number(scene):
    """s = D_f kappa q_max^4 dt of a spectral scene (see the module docstring)."""
    hx, hy = scene.grid_spacing
    q_max2 = (math.pi / hx) ** 2 + (math.pi / hy) ** 2
    return scene.noise.D_f * scene.model.kappa * q_max2 ** 2 * scene.run.dt


def accuracy_note(scene):
    """One-line note if a spectral dt biases the anharmonic statistics of the scene's box,
    else None."""
    m, n = scene.model, scene.noise
    if n.kT <= 0 or not scene.spectral.nonlinear:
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


# --- the pre-run warning (calibrated: docs/validation/dt_warning.md) ---------------------
SPECTRAL_EXPECT_FACTOR = 2.0     # dt / limit from which most measured runs blew up
SPECTRAL_MAY_TEXT = ("at 1.25x the limit 3 of 10 measured runs of 40 time units blew up, "
                     "after 19-29 time units; at 0.5x and 0.8x none")
SPECTRAL_EXPECT_TEXT = ("at 2x the limit 8 of 10 measured runs of 40 time units blew up, "
                        "after 8-40 time units")
ODD_RUNAWAY = 120.0    # (kT/kappa) ((K_odd + A_odd)/mu)^2 with K_odd A_odd <= 0: see below


def odd_runaway_number(scene):
    """g = (kT/kappa) ((K_odd + A_odd)/mu)^2 unless K_odd and A_odd have the same sign
    (then 0: det = mu (lam + 2 mu) + K (K + A) >= mu (lam + 2 mu), no in-plane mode is
    soft; what limits those sheets, at any size of K_odd, is the unrelaxed stress of
    `flux_modulus`, a dt limit). Measured (spectral, 32^2, dt = 0.0005, far below every dt limit; the
    calibration matrix's `odd` rows): the fields ran away (exit 3) within 6.3 time units
    at every g >= 139 (lam = mu = 5, 20, 80; K_odd = 0, 1, 2), and at the matrix's
    lam = mu = 20, A_odd = 0.9 A_c row (g = 2900) within 0.1-0.4 at any dt; none in 10-40
    time units at g <= 99. The one scene with K_odd A_odd > 0 (g = 226) ran 10."""
    m = scene.model
    if m.K_odd * m.A_odd > 0:
        return 0.0
    return scene.noise.kT / m.kappa * ((m.K_odd + m.A_odd) / m.mu) ** 2


def spectral_dt_warning(scene):
    g = odd_runaway_number(scene)
    if g >= ODD_RUNAWAY:
        return (f"warning: odd moduli with (kT/kappa) ((K_odd + A_odd)/mu)^2 = {g:.3g} >= "
                f"{ODD_RUNAWAY:g}: measured, the spectral fields ran away within about 6 "
                "time units at every dt tried (docs/validation/dt_warning.md); expect exit 3")
    lim = spectral_dt_limit(scene)
    if lim is None or scene.run.dt <= lim:
        return None
    ratio = scene.run.dt / lim
    head = (f"warning: [run] dt = {scene.run.dt:g} exceeds the measured stability limit "
            f"~{lim:.3g} of the spectral method for these moduli and kT ({ratio:.2g}x; "
            "docs/validation/dt_warning.md): ")
    tail = f"; this run lasts {run_time(scene):.3g} time units"
    if ratio < SPECTRAL_EXPECT_FACTOR:
        return head + "it may blow up (exit 3): " + SPECTRAL_MAY_TEXT + tail
    return head + "expect a blow-up (exit 3): " + SPECTRAL_EXPECT_TEXT + tail




# --- [acceleration] (oddmem.acceleration.run_notes; docs/validation/acceleration.md) ---
# spectral, kappa/kT = 1, lam = mu = 20, zero pressure, reference "measured": 3.13e-4
# survived 8000 steps at 32^2 and 64^2 (benchmarks/acceleration.py --dt-limit) but blew
# up within 30000 steps at 32^2 (--bias); 1.56e-4 ran clean in all runs
MEASURED_STABLE_DT = 1.56e-4
# and its dt bias (--bias, 32^2): C_ff(q_min) 0.0458 / 0.0760 / 0.0789 and mean |grad f|^2
# 0.2002 / 0.2146 / 0.2173 at dt = 1.56e-4 / 7.8e-5 / 3.9e-5; at exponent accuracy
# (docs/validation/acceleration_barostat.md 3, 32^2, barostat tau = 25 dt, 300000 steps):
# C_ff(q_min) 0.0714(8) / 0.0830(16) / 0.0872(21) and eta 0.877 / 0.799 / 0.776 (+-0.012)
# at dt = 8e-5 / 4e-5 / 2e-5
MEASURED_ACCURATE_DT = 2e-5
BARE_STABLE_DT = None          # none found down to 3.9e-5 at 32^2 and 64^2

# odd moduli, anharmonic, fixed box, kappa/kT = 1, lam = mu = 5, odd modulus = 5:
# plain against accelerated ("measured"), `oddmem compare` (16^2: acceleration.md
# section 4; 32^2: acceleration_odd.md)
# 32^2 (docs/validation/acceleration_odd.md): band means over |q| bins, accelerated
# at dt = 1.25e-4 and 6.25e-5 agreeing within 1 % (not the accelerated dt bias)
ODD_FINDING = ("measured at 16^2 and 32^2, kappa/kT = 1, lam = mu = 5 (fixed box): with "
               "K_odd = 5 the accelerated C_u1u2 is 6.0 +- 0.5 % smaller in magnitude "
               "at |q| = 0.7-2.2 and C_ff 4 +- 0.5 % (|q| = 0.7-1.4) to 12 +- 2 % "
               "(|q| < 0.7) larger than the plain one at 32^2 (compare disagrees, max |z| "
               "5.2 > 4.1); with A_odd = 5 compare agrees (max |z| 2.9; C_ff at |q| < 0.7 "
               "+7 +- 2 %); at kappa/kT = 1e3 (36^2, zero pressure, bare factors) A_odd = 6 "
               "gave C_ff(|q| < 0.4) 28 +- 5 % below plain; use plain dynamics for odd "
               "production runs")


def acceleration_notes(scene):
    """The spectral method's measured advice for a scene with [acceleration]."""
    acc = scene.acceleration
    notes = odd_moduli_warning(scene, ODD_FINDING + " (docs/validation/acceleration_odd.md, "
                               "acceleration.md)")
    strong = scene.noise.kT / scene.model.kappa >= 0.1
    if acc.reference == "bare" and acc.flexural and strong:
        notes.append("warning: [acceleration] reference = \"bare\" at kT/kappa >= 0.1 makes "
                     "the explicit nonlinear terms stiff at small q (no stable dt found "
                     "down to 4e-5 at 32^2 and 64^2, kappa/kT = 1); use \"measured\"")
    elif strong and scene.run.dt > MEASURED_STABLE_DT:
        notes.append(f"warning: [run] dt = {scene.run.dt:g} exceeds the stability limit "
                     f"measured with [acceleration] at kappa/kT = 1, lam = mu = 20 "
                     f"({MEASURED_STABLE_DT:g}, docs/spectral.md)")
    elif strong and scene.run.dt > MEASURED_ACCURATE_DT:
        notes.append(f"note: with [acceleration] at kappa/kT = 1, lam = mu = 20, 32^2, "
                     f"dt = 8e-5 biased C_ff(q_min) by -18 % and eta by +0.10 against dt = "
                     f"{MEASURED_ACCURATE_DT:g}, 4e-5 by -5 % and +0.02; check your dt = "
                     f"{scene.run.dt:g} with a second, smaller one (docs/spectral.md)")
    if scene.barostat is not None:
        notes.append("note: with [barostat] the box strain is not accelerated, and the "
                     "Berendsen box couples to the modes' time scales: small-box statics "
                     "can differ from plain runs (docs/validation/acceleration.md)")
    return notes

