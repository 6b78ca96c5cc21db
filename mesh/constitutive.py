"""Per-face constitutive law in covariant form (paper Eq. 9 = SI Eq. S27, supplement S-2).

    C^{ijkl} = lam gb^{ij} gb^{kl} + mu (gb^{ik} gb^{jl} + gb^{il} gb^{jk})
             + K_odd / sqrt(det gb) E^{ijkl} - A_odd / sqrt(det gb) eps^{ij} gb^{kl},
    E^{ijkl} = (eps^{ik} gb^{jl} + eps^{il} gb^{jk} + eps^{jk} gb^{il} + eps^{jl} gb^{ik}) / 2,

with gb^{ij} the inverse reference metric, eps^{12} = -eps^{21} = 1, and strain
u_ij = (g_ij - gb_ij)/2. Indices are raised with the *reference* metric, as the equation
is printed (the main text's remark about the current metric only matters beyond linear
order). The area potential F = C2 G^2, G = log(det g / det gb), adds
sigma^{ij} = 2 C2 G dG/du_ij = 4 C2 G g^{ij} (g^{ij}: inverse current metric), i.e.
8 C2 to lam at linear order (supplement "Area Potential").

The kernels use `stress_matrix`: sigma = S @ (u_11, u_22, u_12) with rows
(sigma^11, sigma^12, sigma^21, sigma^22); the u_12 column already counts u_21.
"""
from __future__ import annotations

import numpy as np

EPS = np.array([[0.0, 1.0], [-1.0, 0.0]])


def covariant_tensor(gbar, lam, mu, K_odd=0.0, A_odd=0.0):
    """C^{ijkl} (2,2,2,2) of paper Eq. 9 (SI Eq. S27) for reference metric gbar (2,2)."""
    gi = np.linalg.inv(gbar)
    root = np.sqrt(np.linalg.det(gbar))
    e = EPS
    E = 0.5 * (np.einsum("ik,jl->ijkl", e, gi) + np.einsum("il,jk->ijkl", e, gi)
               + np.einsum("jk,il->ijkl", e, gi) + np.einsum("jl,ik->ijkl", e, gi))
    return (lam * np.einsum("ij,kl->ijkl", gi, gi)
            + mu * (np.einsum("ik,jl->ijkl", gi, gi) + np.einsum("il,jk->ijkl", gi, gi))
            + (K_odd / root) * E - (A_odd / root) * np.einsum("ij,kl->ijkl", e, gi))


def stress_matrix(gbar, lam, mu, K_odd=0.0, A_odd=0.0):
    """(4, 3) S with (s11, s12, s21, s22) = S @ (u11, u22, u12) for symmetric u."""
    C = covariant_tensor(gbar, lam, mu, K_odd, A_odd)
    S = np.empty((4, 3))
    for row, (i, j) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1))):
        S[row] = C[i, j, 0, 0], C[i, j, 1, 1], C[i, j, 0, 1] + C[i, j, 1, 0]
    return S


def stress(g, gbar, lam, mu, K_odd=0.0, A_odd=0.0, C2=0.0):
    """sigma^{ij} (2,2) of one face from current and reference metrics (reference code)."""
    u = 0.5 * (np.asarray(g) - np.asarray(gbar))
    sigma = np.einsum("ijkl,kl->ij", covariant_tensor(gbar, lam, mu, K_odd, A_odd), u)
    if C2:
        G = np.log(np.linalg.det(g) / np.linalg.det(gbar))
        sigma = sigma + 4.0 * C2 * G * np.linalg.inv(g)
    return sigma


def odd_stress_explicit(g, gbar, K_odd, A_odd):
    """The supplement's explicit odd components (S-2, "sigma_A", "sigma_K"), with
    u_k^j = gb^{jl} u_kl and Tr u = u_k^k:
        sigma_A^{12} = -sigma_A^{21} = -A Tr(u) / sqrt|gb|,  sigma_A^{11} = sigma_A^{22} = 0
        sigma_K^{11} = 2 K u_2^1 / sqrt|gb|,  sigma_K^{12} = sigma_K^{21} = K (u_2^2 - u_1^1)
        / sqrt|gb|,  sigma_K^{22} = -2 K u_1^2 / sqrt|gb|.
    """
    u = 0.5 * (np.asarray(g) - np.asarray(gbar))
    gi = np.linalg.inv(gbar)
    root = np.sqrt(np.linalg.det(gbar))
    mixed = u @ gi  # mixed[k, j] = u_k^j = u_kl gb^{lj}
    tr = np.trace(mixed)
    sA = np.array([[0.0, -A_odd * tr], [A_odd * tr, 0.0]]) / root
    k = K_odd / root
    sK = k * np.array([[2 * mixed[1, 0], mixed[1, 1] - mixed[0, 0]],
                       [mixed[1, 1] - mixed[0, 0], -2 * mixed[0, 1]]])
    return sA + sK
