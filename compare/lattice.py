"""Exact harmonic lattice corrections of a mesh run (the exclusion rule of
`compare.agreement` and the lattice end of the fit window, `compare.fit`): the mesh's
harmonic spectrum is that of its lattice symbols (`mesh.probe`: flexural symbol S(q),
dynamical matrix M_lat(q)); the continuum result differs by
delta_X(q) = X_lattice / X_continuum - 1 (O(q^2)); for X_LT, whose continuum value may
vanish, the difference is measured against sqrt(X_LL X_TT)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from mesh.probe import AREA_PER_VERTEX, flexural_symbol, inplane_matrix, static_solver
from oddmem.linear import inplane_covariance

from .theory import harmonic_curves


class LatticeSymbols:
    """Exact harmonic lattice/continuum ratios of a mesh scene (mesh.probe at T = 0)."""

    def __init__(self, scene, moduli):
        self.solver = static_solver(scene)
        self.m = moduli
        self.a0 = AREA_PER_VERTEX

    def frame(self, qx, qy):
        """delta (ff, LL, LT, TT) of one lattice wavevector; LT against sqrt(LL TT)."""
        m = self.m
        q = math.hypot(qx, qy)
        ff = self.a0 * m.kappa * q ** 4 / flexural_symbol(self.solver, (qx, qy)) - 1.0
        M_lat = inplane_matrix(self.solver, (qx, qy))
        S_lat = solve_continuous_lyapunov(m.D * M_lat, 2 * m.L * m.kT * np.eye(2)).real
        S_con = inplane_covariance(qx, qy, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L)
        eL = np.array([qx, qy]) / q
        eT = np.array([-eL[1], eL[0]])
        proj = lambda S: np.array([eL @ S @ eL, 0.5 * (eL @ S @ eT + eT @ S @ eL), eT @ S @ eT])
        lat, con = proj(S_lat), proj(S_con)
        scale = np.array([abs(con[0]), math.sqrt(abs(con[0] * con[2])), abs(con[2])])
        return np.array([ff, *((lat - con) / scale)])

    def shells(self, qx, qy, per_shell=8):
        """Mean delta over (at most per_shell) modes of each exact |q| shell: {q2: delta}."""
        QX, QY = np.meshgrid(qx, qy)
        q2 = np.round((QX ** 2 + QY ** 2), 10).ravel()
        out = {}
        for key in np.unique(q2[q2 > 0]):
            idx = np.flatnonzero(q2 == key)[:per_shell]
            out[key] = np.mean([self.frame(QX.flat[i], QY.flat[i]) for i in idx], 0)
        return out


@dataclass
class Corrections:
    """Lattice corrections of one mesh run: symbols and the {q^2: delta} shell table."""
    symbols: LatticeSymbols
    shells: dict

    def axis(self, q):
        """delta (4, nq) along (q, 0), exact."""
        return np.stack([self.symbols.frame(qi, 0.0) for qi in q], -1)


def mesh_corrections(run, q_keep):
    """Corrections of a mesh run for its shells with |q| <= q_keep; None for spectral."""
    if run.method != "mesh":
        return None
    lat = LatticeSymbols(run.scene, run.moduli)
    d = run.data
    qx = d.qx[np.abs(d.qx) <= q_keep * (1 + 1e-12)]
    qy = d.qy[np.abs(d.qy) <= q_keep * (1 + 1e-12)]
    return Corrections(lat, lat.shells(qx, qy))


def axis_delta(corr, q):
    """delta (4, nq) along (q, 0): zeros for a spectral run."""
    return np.zeros((4, len(q))) if corr is None else corr.axis(q)


def shell_delta(corr, q):
    """delta (4, nq) at exact shells q from the shell table (zeros for a spectral run)."""
    if corr is None:
        return np.zeros((4, len(q)))
    table = corr.shells
    keys = np.array(sorted(table))
    out = np.empty((4, len(q)))
    for i, qi in enumerate(q):
        k = keys[np.argmin(np.abs(keys - qi ** 2))]
        out[:, i] = table[k]
    return out


def lattice_harmonic(run, q):
    """The mesh's harmonic (q, 0) curves with its exact lattice corrections, at axis
    wave numbers q of the run's box (its modes): {q, ff, u1u1, u1u2} =
    compare.theory.harmonic_curves times (1 + delta_X), and for u1u2 plus delta_LT
    sqrt(H_LL H_TT) (delta_LT's own scale). delta is the reference lattice's, at the
    mode's reference wave number q box_scale. None for a spectral run."""
    if run.method != "mesh":
        return None
    q = np.asarray(q, float)
    harm = harmonic_curves(q, run.moduli, run.area)
    lat = LatticeSymbols(run.scene, run.moduli)
    d_ff, d_ll, d_lt, _ = np.stack([lat.frame(qi * run.box_scale, 0.0) for qi in q], -1)
    return {"q": q, "ff": harm["ff"] * (1 + d_ff), "u1u1": harm["u1u1"] * (1 + d_ll),
            "u1u2": harm["u1u2"] + d_lt * np.sqrt(np.abs(harm["u1u1"] * harm["u2u2"]))}
