"""Reference (numpy) energies of a mesh configuration, for tests and diagnostics.

E = sum_faces A_ref [ u_ij C_even^{ijkl} u_kl / 2 + C2 G^2 ] + khat sum_pairs (1 - n_I . n_J)
(DESIGN 3.4; the odd moduli have no energy). The conservative force variant is exactly
-grad E for even moduli; the paper's variant is (A_current / A_ref)(-grad E) per face.
"""
from __future__ import annotations

import numpy as np

from .constitutive import covariant_tensor


def face_bases(pos, faces, box):
    """Minimum-image e1 = r2 - r1, e2 = r3 - r1 (F, 3) each; box = (L_x, L_y) current."""
    box3 = np.array([box[0], box[1], np.inf])

    def wrap(d):
        w = d.copy()
        w[:, :2] -= box3[:2] * np.rint(d[:, :2] / box3[:2])
        return w
    return wrap(pos[faces[:, 1]] - pos[faces[:, 0]]), wrap(pos[faces[:, 2]] - pos[faces[:, 0]])


def metrics(e1, e2):
    g = np.empty((len(e1), 2, 2))
    g[:, 0, 0] = np.einsum("fk,fk->f", e1, e1)
    g[:, 1, 1] = np.einsum("fk,fk->f", e2, e2)
    g[:, 0, 1] = g[:, 1, 0] = np.einsum("fk,fk->f", e1, e2)
    return g


def stretching_energy_per_face(pos, lattice, box, gbar, lam, mu, C2=0.0):
    e1, e2 = face_bases(pos, lattice.faces, box)
    g = metrics(e1, e2)
    u = 0.5 * (g - gbar)
    C = covariant_tensor(gbar, lam, mu)
    a_ref = 0.5 * np.sqrt(np.linalg.det(gbar))
    e = 0.5 * np.einsum("fij,ijkl,fkl->f", u, C, u)
    if C2:
        e = e + C2 * np.log(np.linalg.det(g) / np.linalg.det(gbar)) ** 2
    return a_ref * e


def bending_energy(pos, lattice, box, khat):
    e1, e2 = face_bases(pos, lattice.faces, box)
    m = np.cross(e1, e2)
    n = m / np.linalg.norm(m, axis=1, keepdims=True)
    cos = np.einsum("ek,ek->e", n[lattice.edge_faces[:, 0]], n[lattice.edge_faces[:, 1]])
    return khat * np.sum(1.0 - cos)


def total_energy(solver, pos=None):
    """E of a MeshSolver's configuration with its (even) moduli, C2 and khat."""
    pos = solver.pos if pos is None else pos
    m = solver.scene.model
    box = solver.box0 * solver.box_scale
    gb = np.array([[solver.gbar[0], solver.gbar[2]], [solver.gbar[2], solver.gbar[1]]])
    return (stretching_energy_per_face(pos, solver.lat, box, gb, m.lam, m.mu, solver.C2).sum()
            + bending_energy(pos, solver.lat, box, solver.khat))
