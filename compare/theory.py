"""Harmonic theory of the odd membrane: closed-form propagators, stability, thermal length.

Conventions are DESIGN.md 3.1-3.3: divergence on the *first* index of sigma (paper Eq. 3),
`f_q = (1/N) sum_r f(r) exp(-i q.r)`, so every equal-time correlation carries 1/area.

In-plane modes. In the right-handed frame (e_L = q_hat, e_T = z x q_hat) the operator
`M_jl(q) = q_i C_ijkl q_k` is isotropic, `M = q^2 F` with

    F = [[lam + 2 mu,  K_odd], [-(K_odd + A_odd), mu]]

(oddmem.linear.frame_operator uses t_hat = eps q_hat = -e_T; only the sign of the
off-diagonal entries differs). The equal-time covariance solves the Lyapunov equation
`D M S + S M^T D = (2 L kT / area) I` (DESIGN 3.2); for a 2x2 matrix `a = D q^2 F`
it is (Gardiner, Handbook of Stochastic Methods, Eq. 4.4.51)

    S = c [det(a) I + (a - tr(a) I)(a - tr(a) I)^T] / (2 tr(a) det(a)),  c = 2 L kT/area,

which gives, with B = lam + 2 mu, J = mu (lam + 2 mu) + K_odd^2 + A_odd K_odd,

    S_LL = kT L [mu (lam + 3 mu) + K_odd (2 K_odd + A_odd)]          / (area D q^2 (lam + 3 mu) J)
    S_LT = kT L [A_odd mu - K_odd (lam + mu)]                        / (area D q^2 (lam + 3 mu) J)
    S_TT = kT L [(lam + 2 mu)(lam + 3 mu) + (K_odd + A_odd)(2 K_odd + A_odd)] / (same)

This is paper Eq. 8 with A_odd -> -A_odd (the printed Eq. 8 has the opposite sign
convention, DESIGN 3.2) and, along (q, 0) where e_T = y, `<u1 u2^*> = S_LT`: the main
text's inline formula with its denominator corrected to mu (lam + 2 mu).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from oddmem.linear import (bending_young_modulus, dynamical_matrix, elastic_tensor,
                           flexural_covariance, outer_q, stability_violation,
                           thermal_length_classical, young_modulus)
from oddmem.moduli import Moduli

__all__ = ["inplane_frame_covariance", "inplane_closed_form", "inplane_qcut",
           "inplane_lyapunov", "flexural_covariance", "is_stable", "stability_violation",
           "stability_map", "young_modulus", "bending_young_modulus", "thermal_length_classical",
           "thermal_length_odd", "thermal_length_adiabatic", "q_thermal",
           "predicted_exponents", "one_loop_kappa_shift", "Moduli", "harmonic_curves",
           "thermal"]


def _odd_det(lam, mu, K_odd, A_odd):
    return mu * (lam + 2 * mu) + K_odd ** 2 + A_odd * K_odd


def inplane_frame_covariance(q, lam, mu, K_odd=0.0, A_odd=0.0, kT=1.0, D=1.0, L=None,
                             area=1.0):
    """(S_LL, S_LT, S_TT) of the module docstring at |q| = q, frame (q_hat, z x q_hat)."""
    L = D if L is None else L
    q2 = np.asarray(q, float) ** 2
    J = _odd_det(lam, mu, K_odd, A_odd)
    pref = kT * L / (area * D * q2 * (lam + 3 * mu) * J)
    s_ll = pref * (mu * (lam + 3 * mu) + K_odd * (2 * K_odd + A_odd))
    s_lt = pref * (A_odd * mu - K_odd * (lam + mu))
    s_tt = pref * ((lam + 2 * mu) * (lam + 3 * mu) + (K_odd + A_odd) * (2 * K_odd + A_odd))
    return s_ll, s_lt, s_tt


def inplane_closed_form(qx, qy, lam, mu, K_odd=0.0, A_odd=0.0, kT=1.0, D=1.0, L=None,
                        area=1.0):
    """Closed-form <u_i(q) u_j(q)^*> (..., 2, 2) for any q != 0 (real and symmetric)."""
    qx, qy = np.broadcast_arrays(np.asarray(qx, float), np.asarray(qy, float))
    q = np.hypot(qx, qy)
    s_ll, s_lt, s_tt = inplane_frame_covariance(q, lam, mu, K_odd, A_odd, kT, D, L, area)
    eL = np.stack([qx / q, qy / q], -1)
    eT = np.stack([-qy / q, qx / q], -1)
    outer = lambda a, b: a[..., :, None] * b[..., None, :]
    return (s_ll[..., None, None] * outer(eL, eL) + s_tt[..., None, None] * outer(eT, eT)
            + s_lt[..., None, None] * (outer(eL, eT) + outer(eT, eL)))


def inplane_lyapunov(qx, qy, lam, mu, K_odd=0.0, A_odd=0.0, kT=1.0, D=1.0, L=None,
                     area=1.0):
    """The same covariance from scipy.linalg.solve_continuous_lyapunov, one q at a time
    (reference implementation for tests; oddmem.linear.inplane_covariance is vectorized)."""
    L = D if L is None else L
    qx, qy = np.broadcast_arrays(np.asarray(qx, float), np.asarray(qy, float))
    M = dynamical_matrix(outer_q(qx, qy), elastic_tensor(lam, mu, K_odd, A_odd))
    out = np.empty(M.shape)
    Q = -(2 * L * kT / area) * np.eye(2)
    for idx in np.ndindex(qx.shape):
        out[idx] = solve_continuous_lyapunov(-D * M[idx], Q)
    return out


def inplane_qcut(q, lam, mu, K_odd=0.0, A_odd=0.0, kT=1.0, D=1.0, L=None, area=1.0):
    """Harmonic (q, 0) cuts {'u1u1', 'u1u2', 'u2u2'} (Figs. 2, 3 of the paper)."""
    s_ll, s_lt, s_tt = inplane_frame_covariance(q, lam, mu, K_odd, A_odd, kT, D, L, area)
    return {"u1u1": s_ll, "u1u2": s_lt, "u2u2": s_tt}


def harmonic_curves(q, m: Moduli, area):
    """The harmonic (q, 0) curves of moduli m in a box of `area`: {'q', 'ff', 'u1u1',
    'u1u2', 'u2u2'}, with ff = kT L_f / (area D_f (kappa q^4 + sigma0 q^2)) (paper Eq. 7)
    and the in-plane cuts of `inplane_qcut` (Eq. 8 with the sign of DESIGN 3.2)."""
    q = np.asarray(q, float)
    return {"q": q,
            "ff": flexural_covariance(q ** 2, m.kappa, m.kT, m.D_f, m.L_f, area, m.sigma0),
            **inplane_qcut(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, area)}


def is_stable(lam, mu, K_odd=0.0, A_odd=0.0):
    """True where all eigenvalues of D M(q) have positive real part (SI "Stability
    Analysis" with DESIGN 3.2's sign): lam + 3 mu > 0 and mu(lam+2mu) + K^2 + A K > 0.
    Broadcasts; oddmem.linear.stability_violation gives the sentence for one point."""
    lam, mu, K_odd, A_odd = np.broadcast_arrays(*(np.asarray(x, float)
                                                  for x in (lam, mu, K_odd, A_odd)))
    return (lam + 3 * mu > 0) & (_odd_det(lam, mu, K_odd, A_odd) > 0)


def stability_map(lam, mu, K_range, A_range, n=201):
    """Boolean grid is_stable over (A_odd, K_odd) at fixed lam, mu: (K, A, mask)."""
    K = np.linspace(*K_range, n)
    A = np.linspace(*A_range, n)
    KK, AA = np.meshgrid(K, A, indexing="xy")
    return K, A, is_stable(lam, mu, KK, AA)


def thermal_length_adiabatic(kappa, kT, lam, mu, K_odd=0.0, A_odd=0.0):
    """The classical form with Y -> Y_odd (bending_young_modulus): the thermal length of
    the one-loop flow compare.rg uses. It is the D-proportional leading part of SI Eq.
    S106."""
    return math.sqrt(16 * math.pi ** 3 * kappa ** 2
                     / (3 * kT * bending_young_modulus(lam, mu, K_odd, A_odd)))


def thermal_length_odd(kappa, kT, lam, mu, K_odd=0.0, A_odd=0.0, D=1.0, D_f=1.0):
    """Paper SI Eq. S106 (cited as "Eq. (S105)" in the main text) with its `mu_odd^o`
    read as `mu^o` (DESIGN 3.2).

    As printed, the terms 8 pi D kappa A (K^2 + mu(lam+2mu)) and -6 kT D_f A K carry one
    power of modulus less than the others (the paper's units kT = kappa = 1); they are
    kept as printed. Reduces to thermal_length_classical for K_odd = A_odd = 0 (any D,
    D_f, since all D_f terms carry an odd modulus). Returns nan where the bracket is <= 0.
    """
    pi, K, A = math.pi, K_odd, A_odd
    J = K ** 2 + mu * (lam + 2 * mu)
    num = (6 * kT * D_f * K ** 2 * (lam + mu) ** 2 + 4 * pi * kappa * D * J ** 2
           + A ** 2 * (K ** 2 * (kT * D_f + 4 * pi * D * kappa) + kT * D_f * mu ** 2)
           + 8 * pi * D * kappa * A * J - 6 * kT * D_f * A * K)
    den = 3 * kT * D * (K ** 2 + mu ** 2) * (A * K + J) * (lam + mu)
    val = pi ** 2 * kappa * num / den
    return math.sqrt(val) if val > 0 else float("nan")


def one_loop_kappa_shift(q, kx, ky, area, kT, kappa, lam, mu, exclude_nyquist=True):
    """delta kappa(q) / kappa of an even FvK sheet in a finite periodic box at zero
    pressure with an isotropic barostat and a fixed box shape, to first order in
    g = kT Y / kappa^2 (Y = young_modulus), on the box's own modes kx, ky (fftfreq layout):

    * exchange (Nelson-Peliti, the k = 0 phonon excluded):
      (kT Y / kappa^2) (1/A) sum_{k != 0, q+k != 0} sin^4(angle(q, k)) / |q + k|^4;
      its continuum shell limit is DESIGN 3.6's d kappa/ds = 3 kT Y / (16 pi kappa Lambda^2);
    * shape: the barostat relaxes the isotropic mean strain, not its deviatoric part,
      which the mean (1/2) grad f grad f of the mode itself fixes: the energy
      A mu |dev(q q^T |f_q|^2)|^2 = (A mu / 2) q^4 |f_q|^4 of the +-q pair gives
      2 mu kT / (A kappa^2 q^4) (docs/validation/tradeoff.md; it exceeds the exchange term in small
      boxes);
    * anisotropy: the other modes' mean deviatoric strain is a Hartree tension
      q^T (2 mu dev <s>) q / (kappa q^4), with harmonic <|f_k|^2> = kT / (A kappa k^4);
      without the mode itself it is -shape/2 in a square box and less negative for an
      axis mode along the long side of a rectangle.

    Nyquist lines are left out when exclude_nyquist (the spectral solver keeps them
    harmonic). Returns {"exchange", "shape", "anisotropy", "total"}.
    """
    q = np.asarray(q, float)
    q2 = float(q @ q)
    KX, KY = np.meshgrid(kx, ky)
    keep = (KX ** 2 + KY ** 2) > 0
    if exclude_nyquist:
        keep &= ((np.arange(len(kx)) != len(kx) // 2)[None, :]
                 & (np.arange(len(ky)) != len(ky) // 2)[:, None])
    k2 = np.where(keep, KX ** 2 + KY ** 2, 1.0)
    p2 = (q[0] + KX) ** 2 + (q[1] + KY) ** 2
    exch_ok = keep & (p2 > 1e-12 * q2)
    sin2 = 1.0 - (q[0] * KX + q[1] * KY) ** 2 / (q2 * k2)
    g = kT * young_modulus(lam, mu) / kappa ** 2
    exchange = g * float(np.sum(np.where(exch_ok, sin2 ** 2 / np.where(exch_ok, p2, 1.0) ** 2,
                                         0.0))) / area
    shape = 2 * mu * kT / (area * kappa ** 2 * q2 ** 2)
    # <s> = sum over modes (both signs) of (1/2) k k^T <|f_k|^2>, excluding the mode itself
    others = exch_ok & ~((np.abs(KX - q[0]) < 1e-12) & (np.abs(KY - q[1]) < 1e-12))
    f2 = np.where(others, kT / (area * kappa * k2 ** 2), 0.0)
    s_xx, s_yy, s_xy = (0.5 * np.sum(f2 * KX * KX), 0.5 * np.sum(f2 * KY * KY),
                        0.5 * np.sum(f2 * KX * KY))
    dev = np.array([[0.5 * (s_xx - s_yy), s_xy], [s_xy, -0.5 * (s_xx - s_yy)]])
    anisotropy = float(q @ (2 * mu * dev) @ q) / (kappa * q2 ** 2)
    return {"exchange": exchange, "shape": shape, "anisotropy": anisotropy,
            "total": exchange + shape + anisotropy}


def q_thermal(l_th):
    """q_th = 2 pi / l_th: the wavevector whose wavelength is the thermal length."""
    return 2 * math.pi / l_th


def predicted_exponents(codim=1, K_odd=0.0, A_odd=0.0):
    """One-loop large-d_c exponents at the Aronovitz-Lubensky point (SI "Stability
    Analysis"): eta = 4/(4+d_c), eta_u = 2 d_c/(4+d_c), and the exponent theta of
    C_u1u2(q,0) ~ q^-theta: 2 when K_odd (irrelevant, K^R ~ q^{2 eta_u}) dominates,
    2 + eta_u when A_odd != 0 (marginal, A^R ~ q^{eta_u}); None without odd moduli."""
    eta = 4.0 / (4 + codim)
    eta_u = 2.0 * codim / (4 + codim)
    if A_odd != 0.0:
        u1u2 = 2 + eta_u
    elif K_odd != 0.0:
        u1u2 = 2.0
    else:
        u1u2 = None
    return {"eta": eta, "eta_u": eta_u, "u1u2": u1u2}


def thermal(m):
    """l_th (SI Eq. S106, cited as "(S105)" in the main text; the paper's figure
    definition), its classical and adiabatic variants, and q_th = 2 pi / l_th. Falls back
    to the adiabatic form where S106's bracket is not positive."""
    l_odd = thermal_length_odd(m.kappa, m.kT, m.lam, m.mu, m.K_odd, m.A_odd, m.D,
                               m.D_f) if m.kT > 0 else float("inf")
    l_ad = thermal_length_adiabatic(m.kappa, m.kT, m.lam, m.mu, m.K_odd, m.A_odd) \
        if m.kT > 0 else float("inf")
    l_cl = thermal_length_classical(m.kappa, m.kT, m.lam, m.mu) \
        if m.kT > 0 else float("inf")
    l_th = l_odd if math.isfinite(l_odd) else l_ad
    return {"l_th": l_th, "q_th": q_thermal(l_th), "l_th_classical": l_cl,
            "l_th_adiabatic": l_ad, "l_th_S105": l_odd,
            "q_th_definition": "q_th = 2 pi / l_th, l_th from SI Eq. S105 (mu_odd read as mu)"}
