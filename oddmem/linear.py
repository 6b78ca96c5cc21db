"""Linear (harmonic) in-plane theory shared by scene validation, both solvers and `compare`.

Conventions (DESIGN.md 3.1-3.2): divergence on the *first* index of sigma, so the
in-plane Langevin equation (paper Eq. 3) in Fourier space reads

    d_t u_j(q) = -D M_jl(q) u_l(q) + eta_j,   M_jl(q) = q_i C_ijkl q_k,

and the equal-time covariance S = <u u^H> solves the Lyapunov equation

    D M S + S M^T D = (2 L kT / area) I.

In the frame (q_hat, t_hat = eps q_hat) the operator is isotropic:
M = q^2 [[lam + 2 mu, -K_odd], [K_odd + A_odd, mu]]  (rows/cols: longitudinal, transverse).
"""
from __future__ import annotations

import math

import numpy as np

EPS = np.array([[0.0, 1.0], [-1.0, 0.0]])  # eps_12 = -eps_21 = 1
DELTA = np.eye(2)


def elastic_tensor(lam, mu, K_odd=0.0, A_odd=0.0):
    """C_ijkl of paper Eq. 1 as a (2,2,2,2) array."""
    d, e = DELTA, EPS
    E = 0.5 * (np.einsum("ik,jl->ijkl", e, d) + np.einsum("il,jk->ijkl", e, d)
               + np.einsum("jk,il->ijkl", e, d) + np.einsum("jl,ik->ijkl", e, d))
    return (lam * np.einsum("ij,kl->ijkl", d, d)
            + mu * (np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d))
            + K_odd * E - A_odd * np.einsum("ij,kl->ijkl", e, d))


def frame_operator(lam, mu, K_odd=0.0, A_odd=0.0):
    """M(q)/q^2 in the (longitudinal, transverse) frame: [[lam+2mu, -K], [K+A, mu]]."""
    return np.array([[lam + 2 * mu, -K_odd], [K_odd + A_odd, mu]], dtype=float)


def dynamical_matrix(qq, C):
    """M_jl = C_ijkl Q_ik for a stack of symmetric 'q_i q_k' tensors Q (..., 2, 2).

    Passing Q instead of q lets a grid treat its Nyquist lines (where the odd derivative
    vanishes but the second derivative does not) consistently: Q_xy = 0 there.
    """
    return np.einsum("ijkl,...ik->...jl", C, qq)


def outer_q(qx, qy):
    """Q_ik = q_i q_k for broadcastable component arrays."""
    qx, qy = np.broadcast_arrays(np.asarray(qx, float), np.asarray(qy, float))
    Q = np.empty(qx.shape + (2, 2))
    Q[..., 0, 0] = qx * qx
    Q[..., 1, 1] = qy * qy
    Q[..., 0, 1] = Q[..., 1, 0] = qx * qy
    return Q


def stability_violation(lam, mu, K_odd=0.0, A_odd=0.0):
    """None if D M(q) has eigenvalues with positive real part for every direction of q,
    else a sentence naming the violated condition (paper SI "Stability Analysis", with
    DESIGN 3.2's sign convention): trace lam + 3 mu > 0 and
    det mu (lam + 2 mu) + K_odd^2 + A_odd K_odd > 0.
    """
    if not lam + 3 * mu > 0:
        return f"trace condition lam + 3 mu > 0 fails (lam + 3 mu = {lam + 3 * mu:g})"
    det = mu * (lam + 2 * mu) + K_odd ** 2 + A_odd * K_odd
    if not det > 0:
        return ("determinant condition mu (lam + 2 mu) + K_odd^2 + A_odd K_odd > 0 fails "
                f"(= {det:g})")
    return None


def lyapunov_2x2(A, Q):
    """Solve A S + S A^T = Q for stacks of real 2x2 A (..., 2, 2) and symmetric Q.

    Vectorized closed form: the 3 unknowns (S11, S12, S22) satisfy a 3x3 linear system.
    """
    A = np.asarray(A, float)
    Q = np.broadcast_to(np.asarray(Q, float), A.shape)
    a, b, c, d = A[..., 0, 0], A[..., 0, 1], A[..., 1, 0], A[..., 1, 1]
    z = np.zeros_like(a)
    K = np.stack([np.stack([2 * a, 2 * b, z], -1),
                  np.stack([c, a + d, b], -1),
                  np.stack([z, 2 * c, 2 * d], -1)], -2)
    rhs = np.stack([Q[..., 0, 0], Q[..., 0, 1], Q[..., 1, 1]], -1)
    s = np.linalg.solve(K, rhs[..., None])[..., 0]
    S = np.empty(A.shape)
    S[..., 0, 0], S[..., 1, 1] = s[..., 0], s[..., 2]
    S[..., 0, 1] = S[..., 1, 0] = s[..., 1]
    return S


def inplane_covariance(qx, qy, lam, mu, K_odd=0.0, A_odd=0.0, kT=1.0, D=1.0, L=None,
                       area=1.0):
    """Harmonic <u_i(q) u_j(q)^*> (..., 2, 2) at wavevectors (qx, qy); NaN at q = 0."""
    L = D if L is None else L
    Q = outer_q(qx, qy)
    zero = (Q[..., 0, 0] + Q[..., 1, 1]) == 0
    Q[zero] = DELTA
    M = dynamical_matrix(Q, elastic_tensor(lam, mu, K_odd, A_odd))
    S = lyapunov_2x2(D * M, (2 * L * kT / area) * DELTA)
    S[zero] = np.nan
    return S


def flexural_covariance(q2, kappa, kT=1.0, D_f=1.0, L_f=None, area=1.0, sigma0=0.0):
    """Harmonic <|f_q|^2> = kT L_f / (area D_f (kappa q^4 + sigma0 q^2)) (paper Eq. 7)."""
    L_f = D_f if L_f is None else L_f
    q2 = np.asarray(q2, float)
    return kT * L_f / (area * D_f * (kappa * q2 ** 2 + sigma0 * q2))


def young_modulus(lam, mu):
    """2-D Young's modulus Y = 4 mu (lam + mu) / (lam + 2 mu)."""
    return 4 * mu * (lam + mu) / (lam + 2 * mu)


def bending_young_modulus(lam, mu, K_odd=0.0, A_odd=0.0):
    """Y_odd = 4 (mu^2 + K^2)(lam + mu) / (mu (lam + 2 mu) + K^2 + A K): the stiffness
    sigma_TT / u_TT of a sheet in in-plane force balance (docs/theory.md, section 2), the
    modulus that sets the one-loop flexural anomalous dimension. Equals Y without odd
    moduli."""
    det = mu * (lam + 2 * mu) + K_odd ** 2 + A_odd * K_odd
    return 4 * (mu ** 2 + K_odd ** 2) * (lam + mu) / det


def thermal_length_classical(kappa, kT, lam, mu):
    """l_th = sqrt(16 pi^3 kappa^2 / (3 kT Y)) (main text; SI Eq. S105)."""
    return math.sqrt(16 * math.pi ** 3 * kappa ** 2 / (3 * kT * young_modulus(lam, mu)))
