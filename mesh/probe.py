"""Linear-response probes of the discrete sheet: its exact harmonic symbols.

Plane-wave displacements of the flat reference sheet (T = 0, s = 1) and the kernel forces
they produce give the lattice's dynamical matrix M_lat(q) (in-plane, per unit area, so it
tends to the continuum M(q) = q_i C_ijkl q_k with lam + 8 C2) and its flexural symbol
S(q) (per vertex; kappa_lat(q) = S(q) / (a0 q^4) -> kappa with a0 = sqrt 3 / 2).
The probes read any `Sheet` (mesh.sheet), a static one or a `MeshSolver`; the dt limits
they give are in mesh.stability.
"""
from __future__ import annotations

import numpy as np

from .lattice import ROW_HEIGHT
from .sheet import Sheet

AREA_PER_VERTEX = ROW_HEIGHT


def static_solver(scene, n=None):
    """The static `Sheet` of the scene at T = 0 in a fixed box (no barostat); n = (nx, ny)
    replaces the scene's lattice (its box is then that lattice's own)."""
    changes = {"noise.kT": 0.0, "barostat": None, "acceleration": None,  # the plain flat
               "mesh.inplane": "explicit"}                                # sheet's forces
    if n is not None:
        changes.update({"domain.n": list(n), "domain.length": None})
    return Sheet(scene.replace(changes))


def _projected_response(sheet, q, component, amplitude):
    ref = sheet.lat.ref
    phase = ref[:, :2] @ np.asarray(q, float)
    out = np.zeros((3, 2))  # rows: force components; cols: (Re, Im) of -H(q)
    pos = ref.copy()
    pos[:, component] += amplitude * np.cos(phase)
    force = sheet.forces(pos)
    c, s = np.cos(phase), np.sin(phase)
    # cos and sin waves are orthogonal on the lattice; sum cos^2 = N/2 except where 2q is
    # a reciprocal vector (zone boundary), hence the explicit norms
    out[:, 0] = -(force * c[:, None]).sum(0) / (amplitude * (c @ c))
    if s @ s > 1e-9 * len(s):
        out[:, 1] = (force * s[:, None]).sum(0) / (amplitude * (s @ s))
    return out


def inplane_matrix(sheet, q, amplitude=1e-6):
    """M_lat(q) (2, 2) complex: force density -a0^-1 H(q) u for u = e^{i q r}."""
    M = np.zeros((2, 2), complex)
    for l in range(2):
        r = _projected_response(sheet, q, l, amplitude)
        M[:, l] = (r[:2, 0] + 1j * r[:2, 1]) / AREA_PER_VERTEX
    return M


def flexural_symbol(sheet, q, amplitude=1e-4):
    """S(q) per vertex: E = (N/2) sum_q S(q) |f_q|^2 for the dihedral springs."""
    r = _projected_response(sheet, q, 2, amplitude)
    return r[2, 0]


def lattice_wavevectors(n_cells=12):
    """All wavevectors of an n_cells x n_cells sheet (covers the Brillouin zone, K incl.)."""
    qx = 2 * np.pi * np.fft.fftfreq(n_cells, d=1.0)
    qy = 2 * np.pi * np.fft.fftfreq(n_cells, d=ROW_HEIGHT)
    return [(a, b) for a in qx for b in qy if a or b]


def force_constants(sheet, amplitude=1e-6):
    """Real-space force constants of the flat sheet: (offsets (M, 2), Phi (M, 3, 3)) with
    F_v = -sum Phi(r_v - r_0) u_0 for a displacement u_0 of vertex 0 (a sheet at T = 0
    of at least 8 x 8, so the range-2 stencil is unambiguous)."""
    ref = sheet.lat.ref
    box = np.array(sheet.lat.box)
    d = ref[:, :2] - ref[0, :2]
    d -= box * np.rint(d / box)
    cols = []
    for c in range(3):  # central differences: no O(amplitude) nonlinear residue
        plus, minus = ref.copy(), ref.copy()
        plus[0, c] += amplitude
        minus[0, c] -= amplitude
        cols.append(-(sheet.forces(plus) - sheet.forces(minus)) / (2 * amplitude))
    phi = np.stack(cols, -1)  # phi[v, c', c]
    keep = np.abs(phi).max(axis=(1, 2)) > 1e-9 * np.abs(phi).max()
    return d[keep], phi[keep]


def symbols(offsets, phi, qx, qy):
    """H(q) (..., 3, 3) = sum_R Phi(R) exp(-i q . R) at wavevectors (qx, qy)."""
    phase = np.exp(-1j * (np.multiply.outer(qx, offsets[:, 0])
                          + np.multiply.outer(qy, offsets[:, 1])))
    return np.einsum("...m,mab->...ab", phase, phi)
