"""Periodic triangular lattice with fixed connectivity (paper "Simulations Set-Up", Fig. 1).

Vertex (i, j) (column i < n_x, row j < n_y, n_y even) has index v = j n_x + i and reference
position (i + (j mod 2)/2, j sqrt(3)/2, 0): spacing a = 1, rows offset by a/2 alternately,
box n_x by n_y sqrt(3)/2. Every vertex owns
    two faces (counter-clockwise):  2v = (v, R, UR) "up",  2v + 1 = (v, UR, UL) "down"
    three edges:                    3v = v-R, 3v + 1 = v-UR, 3v + 2 = v-UL
so that row j owns faces [2 n_x j, 2 n_x (j+1)) and edges [3 n_x j, 3 n_x (j+1)): the
kernels run over rows and reduce per-row sums in a fixed order (thread-count independent).

Each edge is a dihedral pair: faces I and J sharing vertices b, c, with wing vertices a
(in I) and d (in J) (`dihedral_pairs`); `face_neighbours` lists the three partners of
every face. The gather tables list, per vertex, the (face, corner) entries that act on
it, so forces are summed per vertex without write races.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROW_HEIGHT = np.sqrt(3.0) / 2.0


@dataclass(frozen=True)
class Lattice:
    nx: int
    ny: int
    ref: np.ndarray          # (N, 3) reference positions
    faces: np.ndarray        # (2N, 3) int64 vertex ids, counter-clockwise
    edges: np.ndarray        # (3N, 4) int64: b, c (shared), a (wing in I), d (wing in J)
    edge_faces: np.ndarray   # (3N, 2) int64: faces I, J
    vertex_faces: np.ndarray  # (N, 6, 2): (face, corner) acting on the vertex
    vertex_edges: np.ndarray  # (N, 12, 2): (edge, slot 0..3 = b, c, a, d)
    face_neighbours: np.ndarray  # (2N, 3): the faces across the three edges of each face

    @property
    def n_vertices(self):
        return self.nx * self.ny

    @property
    def box(self):
        """Reference box lengths (L_x, L_y)."""
        return float(self.nx), float(self.ny * ROW_HEIGHT)

    @property
    def area(self):
        return self.nx * self.ny * ROW_HEIGHT


def _neighbours(nx, ny):
    """Index arrays R, UR, UL (right, up-right, up-left neighbour) of every vertex."""
    j, i = np.divmod(np.arange(nx * ny), nx)
    odd = j % 2
    up = (j + 1) % ny
    right = j * nx + (i + 1) % nx
    up_right = up * nx + (i + odd) % nx
    up_left = up * nx + (i + odd - 1) % nx
    return right, up_right, up_left


def reference_positions(nx, ny):
    j, i = np.divmod(np.arange(nx * ny), nx)
    ref = np.zeros((nx * ny, 3))
    ref[:, 0] = i + 0.5 * (j % 2)
    ref[:, 1] = j * ROW_HEIGHT
    return ref


def build_faces(nx, ny):
    v = np.arange(nx * ny)
    right, up_right, up_left = _neighbours(nx, ny)
    faces = np.empty((2 * nx * ny, 3), np.int64)
    faces[0::2] = np.stack([v, right, up_right], 1)
    faces[1::2] = np.stack([v, up_right, up_left], 1)
    return faces


def dihedral_pairs(faces, nx, ny):
    """(edges (3N, 4) = b, c, a, d; edge_faces (3N, 2) = I, J) in vertex-owner order.

    For face I the corners in counter-clockwise order are (a, b, c); for face J they are
    (d, c, b). The bending kernel relies on this ordering.
    """
    v = np.arange(nx * ny)
    right, up_right, up_left = _neighbours(nx, ny)
    owner_pairs = np.stack([np.stack([v, right], 1), np.stack([v, up_right], 1),
                            np.stack([v, up_left], 1)], 1).reshape(-1, 2)
    directed = {}  # (p, q) counter-clockwise edge p->q of face f -> (f, wing corner)
    for f, tri in enumerate(faces.tolist()):
        for k in range(3):
            directed[(tri[(k + 1) % 3], tri[(k + 2) % 3])] = (f, k)
    edges = np.empty((len(owner_pairs), 4), np.int64)
    edge_faces = np.empty((len(owner_pairs), 2), np.int64)
    for e, (p, q) in enumerate(owner_pairs.tolist()):
        fI, kI = directed[(p, q)]
        fJ, kJ = directed[(q, p)]
        edges[e] = (p, q, faces[fI, kI], faces[fJ, kJ])
        edge_faces[e] = (fI, fJ)
    return edges, edge_faces


def _incidence(items, n_vertices, per_vertex):
    """(N, per_vertex, 2) table of (item, slot) for every vertex appearing in items."""
    flat_v = items.ravel()
    order = np.argsort(flat_v, kind="stable")
    counts = np.bincount(flat_v, minlength=n_vertices)
    if not np.all(counts == per_vertex):
        raise AssertionError("irregular lattice incidence")
    item, slot = np.divmod(order, items.shape[1])
    return np.stack([item, slot], 1).reshape(n_vertices, per_vertex, 2).astype(np.int64)


def build_lattice(nx, ny) -> Lattice:
    if ny % 2 or nx < 4 or ny < 4:
        raise ValueError("the periodic triangular lattice needs n_x, n_y >= 4 and n_y even")
    faces = build_faces(nx, ny)
    edges, edge_faces = dihedral_pairs(faces, nx, ny)
    n = nx * ny
    return Lattice(nx=nx, ny=ny, ref=reference_positions(nx, ny), faces=faces, edges=edges,
                   edge_faces=edge_faces, vertex_faces=_incidence(faces, n, 6),
                   vertex_edges=_incidence(edges, n, 12),
                   face_neighbours=face_neighbours(edge_faces, len(faces)))


def face_neighbours(edge_faces, n_faces):
    """(F, 3): for every face, the faces sharing one of its edges (dihedral partners)."""
    nbr = np.full((n_faces, 3), -1, np.int64)
    fill = np.zeros(n_faces, np.int64)
    for I, J in edge_faces.tolist():
        nbr[I, fill[I]], nbr[J, fill[J]] = J, I
        fill[I] += 1
        fill[J] += 1
    assert np.all(fill == 3)
    return nbr
