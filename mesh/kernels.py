"""numba kernels of one mesh time step (paper S-2; DESIGN 3.4). No Python objects, no
allocation per step, no write races: every kernel runs over lattice rows, each row
writes only its own faces / vertices / row sums, and the row sums are reduced
sequentially in row order, so results do not depend on the thread count.

Regular-lattice stencil kernels on structure-of-arrays data. Row j of the sheet is
stored with one ghost column on each side (column k = i + 1 holds vertex / face i,
column 0 a copy of column n_x, column n_x + 1 a copy of column 1), so every neighbour is
a fixed column offset within row j or j +- 1 and the inner loops are plain, vectorisable
sweeps (no gather through connectivity tables):
    P   (3, n_y, n_x + 2)      positions x, y, z (never wrapped)
    NRM (2, 6, n_y, n_x + 2)   per face type (0 = up (v, R, UR), 1 = down (v, UR, UL)):
                               unit normal, 1 / |e1 x e2|, c = 4 C2 G / det g, det g = |e1 x e2|^2
    FF  (2, 6, n_y, n_x + 2)   per face type: force on corner 2 (xyz), corner 3 (xyz);
                               corner 1 gets minus their sum
    SC  (n_y, 3, n_x + 2)      row scratch of the face pass (bending vector P_I)
    VIR (n_y, 2 n_x + 1)       per-face in-plane virial e1 . F_2 + e2 . F_3 (type t
                               at column t n_x + i), row sum in column 2 n_x
Vertex (j, i) is v = j n_x + i; face 2v is up(j, i), 2v + 1 is down(j, i) (`lattice`).

One step is three row-parallel passes:
    geometry_pass per face: unit normal, 1 / |e1 x e2|, area-potential coefficient;
    face_pass     per face: metric strain, stress (odd law + C2), T-scheme forces and the
                  face's share of the dihedral-spring forces on its corners, virial;
    update_pass   per vertex: gather forces from its 6 faces, draw noise, BAOAB-limit /
                  Euler-Maruyama step, Berendsen rescaling of x, y.
This module holds the physics (the first two passes: `forces_pass`; the gather; the
Berendsen factor `barostat_factor`) and the random numbers; the time-stepping schemes
(the update pass and the step loops) live in `mesh.timestep`.

The kernels take their arguments in typed bundles (numba namedtuples of arrays and
scalars, built once per solver): `Material` (the face law and the bending constant),
`Workspace` (the stencil buffers above and the RNG scratch), `Barostat`.

Random numbers are counter-based: draw p of the run is SplitMix64 at stream position
p = step * 3N + 3 v + component, mapped to a standard normal by the ziggurat method
(Marsaglia-Tsang, Doornik's 128-layer ZIGNOR tables; exact up to rounding): the 97.2 %
fast path x = u X_i is a branch-free vectorisable sweep, the rest (wedges, tail) is
redone with extra uniforms from a second counter stream keyed by (p, attempt). So a
draw depends only on (seed key, step, vertex, component): reproducible, resumable from
(key, step) and independent of threads. The generator lives in `oddmem.counter_noise`,
shared with the spectral solver.
"""
from __future__ import annotations

from collections import namedtuple
import types

import numpy as np
from numba import njit, prange

from oddmem.counter_noise import (  # noqa: F401 (the mesh's noise, re-exported)
    fill_normals, normals_into, splitmix_bits, splitmix_uniform, ziggurat_slow)

Material = namedtuple("Material", ["gbar", "S", "C2", "weight_ref", "paper", "khat"])
Material.__doc__ = """The face law of the sheet (DESIGN 3.4): gbar = (gb11, gb22, gb12, det gb)
of the reference face, S (4, 3) the odd constitutive law (mesh.constitutive), C2 the area
potential, the T-scheme weight w = weight_ref = A_ref (conservative) or, paper = True, the
current area, and khat the dihedral spring constant (kappa = (sqrt 3 / 2) khat)."""

Workspace = namedtuple("Workspace", ["NRM", "FF", "VIR", "SC", "uniforms", "pressure"])
Workspace.__doc__ = """The step's buffers, allocated once: NRM, FF, VIR, SC of the stencil
layout (module docstring), uniforms (n_y, >= 3 n_x) the RNG scratch rows, pressure (1,)
the last barostat step's virial pressure."""

Barostat = namedtuple("Barostat", ["on", "rate", "target", "n_kT", "area_ref"])
Barostat.__doc__ = """Berendsen barostat (paper S-2 "Barostat"): on, rate = dt / (2 tau B)
with B = lam + 8 C2 + mu the linear sheet's 2-D bulk modulus, the target pressure, N kT
(the ideal term) and the reference area."""


@njit(cache=True, inline="always", error_model="numpy")
def wrap(d, length, inv_length):
    """Minimum-image component of a difference vector."""
    return d - length * np.rint(d * inv_length)


@njit(cache=True, inline="always", error_model="numpy")
def log_near_one(x):
    """log x; for |x - 1| < ~0.1 by the series 2 atanh(t), t = (x-1)/(x+1), to 8 terms
    (truncation below 1e-17 relative), else np.log."""
    t = (x - 1.0) / (x + 1.0)
    if abs(t) > 0.05:
        return np.log(x)
    return _log_series(t)


@njit(cache=True, inline="always", error_model="numpy")
def _log_series(t):
    t2 = t * t
    series = 1.0 + t2 * (1.0 / 3 + t2 * (1.0 / 5 + t2 * (1.0 / 7 + t2 * (
        1.0 / 9 + t2 * (1.0 / 11 + t2 * (1.0 / 13 + t2 * (1.0 / 15)))))))
    return 2.0 * t * series


@njit(cache=True, inline="always", error_model="numpy")
def face_stress(g11, g22, g12, gbar, S, C2):
    """sigma^{11}, sigma^{12}, sigma^{21}, sigma^{22}: odd constitutive law (paper Eq. 9,
    SI Eq. S27) plus the area potential 4 C2 G g^{ij}, G = log(det g / det gb).
    (Reference form, used by the tests of the constitutive law.)"""
    u11 = 0.5 * (g11 - gbar[0])
    u22 = 0.5 * (g22 - gbar[1])
    u12 = 0.5 * (g12 - gbar[2])
    s11 = S[0, 0] * u11 + S[0, 1] * u22 + S[0, 2] * u12
    s12 = S[1, 0] * u11 + S[1, 1] * u22 + S[1, 2] * u12
    s21 = S[2, 0] * u11 + S[2, 1] * u22 + S[2, 2] * u12
    s22 = S[3, 0] * u11 + S[3, 1] * u22 + S[3, 2] * u12
    if C2 != 0.0:
        det = g11 * g22 - g12 * g12
        c = 4.0 * C2 * log_near_one(det / gbar[3]) / det
        s11 += c * g22
        s22 += c * g11
        s12 -= c * g12
        s21 -= c * g12
    return s11, s12, s21, s22


@njit(cache=True, inline="always", error_model="numpy")
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


# --- layout helpers --------------------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def fill_ghosts(row, nx):
    row[0] = row[nx]
    row[nx + 1] = row[1]


@njit(cache=True, error_model="numpy")
def pack_positions(pos, nx, P):
    """pos (N, 3) -> P (3, n_y, n_x + 2) with ghost columns."""
    ny = pos.shape[0] // nx
    for c in range(3):
        for j in range(ny):
            row = P[c, j]
            for i in range(nx):
                row[i + 1] = pos[j * nx + i, c]
            fill_ghosts(row, nx)


@njit(cache=True, error_model="numpy")
def unpack_positions(P, nx, pos):
    ny = pos.shape[0] // nx
    for j in range(ny):
        for i in range(nx):
            v = j * nx + i
            pos[v, 0] = P[0, j, i + 1]
            pos[v, 1] = P[1, j, i + 1]
            pos[v, 2] = P[2, j, i + 1]


@njit(cache=True, error_model="numpy")
def unpack_faces(NRM, FF, nx, face_normal, face_force):
    """Per-face tables (face 2v = up(j, i), 2v + 1 = down(j, i)) for diagnostics/tests:
    face_normal (2N, 4) = (n_hat, 1 / |e1 x e2|), face_force (2N, 6) = (F_2, F_3)."""
    ny = NRM.shape[2]
    for j in range(ny):
        for i in range(nx):
            for t in range(2):
                f = 2 * (j * nx + i) + t
                for c in range(4):
                    face_normal[f, c] = NRM[t, c, j, i + 1]
                for c in range(6):
                    face_force[f, c] = FF[t, c, j, i + 1]


@njit(cache=True, error_model="numpy")
def row_sum(a):
    """Sum in fixed order: the thread-count independent reduction."""
    s = 0.0
    for k in range(a.shape[0]):
        s += a[k]
    return s


# --- the three passes ------------------------------------------------------------------
# Inner loops index the whole arrays (P[c, j, k], not row views) with loop-invariant row
# numbers and column offsets and carry no branches, so LLVM vectorises them (row views
# would give every row its own base pointer and too many run-time alias checks).
@njit(cache=True, inline="always", error_model="numpy")
def _edges(P, lx, ly, ilx, ily, j, ja, oa, jb, ob, k):
    x0, y0, z0 = P[0, j, k], P[1, j, k], P[2, j, k]
    e1x = wrap(P[0, ja, k + oa] - x0, lx, ilx)
    e1y = wrap(P[1, ja, k + oa] - y0, ly, ily)
    e1z = P[2, ja, k + oa] - z0
    e2x = wrap(P[0, jb, k + ob] - x0, lx, ilx)
    e2y = wrap(P[1, jb, k + ob] - y0, ly, ily)
    e2z = P[2, jb, k + ob] - z0
    return e1x, e1y, e1z, e2x, e2y, e2z

@njit(cache=True, inline="always", error_model="numpy")
def _geometry_row(P, nx, lx, ly, ilx, ily, gbar3, C2, NRM, t, j, ja, oa, jb, ob,
                  with_c2):
    """Faces of type t in row j: corners v = (j, k), (ja, k + oa), (jb, k + ob)."""
    for k in range(1, nx + 1):
        e1x, e1y, e1z, e2x, e2y, e2z = _edges(P, lx, ly, ilx, ily, j, ja, oa, jb, ob, k)
        mx, my, mz = _cross(e1x, e1y, e1z, e2x, e2y, e2z)
        m2 = mx * mx + my * my + mz * mz
        inv_m = 1.0 / np.sqrt(m2)
        NRM[t, 0, j, k] = mx * inv_m
        NRM[t, 1, j, k] = my * inv_m
        NRM[t, 2, j, k] = mz * inv_m
        NRM[t, 3, j, k] = inv_m
        NRM[t, 5, j, k] = m2  # det g (Lagrange identity |e1 x e2|^2 = det g)
    if with_c2:  # own sweep (fewer memory streams per loop: vectorises)
        inv_gb = 1.0 / gbar3
        n_far = 0
        for k in range(1, nx + 1):
            x = NRM[t, 5, j, k] * inv_gb
            inv_m = NRM[t, 3, j, k]
            NRM[t, 4, j, k] = 4.0 * C2 * _log_series((x - 1.0) / (x + 1.0)) * (inv_m * inv_m)
            n_far += abs(x - 1.0) > 0.05 * (x + 1.0)
        # the rare |t| > 0.05: np.log. A scalar loop that stops at the last such face
        # (if vectorised, LLVM would evaluate log for every face of the row)
        for k in range(1, nx + 1):
            if n_far == 0:
                break
            x = NRM[t, 5, j, k] * inv_gb
            if abs(x - 1.0) > 0.05 * (x + 1.0):
                inv_m = NRM[t, 3, j, k]
                NRM[t, 4, j, k] = 4.0 * C2 * np.log(x) * (inv_m * inv_m)
                n_far -= 1
    else:
        for k in range(1, nx + 1):
            NRM[t, 4, j, k] = 0.0
    for c in range(5):
        fill_ghosts(NRM[t, c, j], nx)


def geometry_pass_py(P, nx, lx, ly, material, work):
    """NRM[t] rows = (n_hat, 1/|e1 x e2|, c = 4 C2 G / det g, det g) of every face of
    type t; the normals are needed by the bending of the neighbouring faces, hence a
    pass of its own. G = log(det g / det gb) by the series 2 atanh((x-1)/(x+1)) for
    |t| <= 0.05 (vectorised sweep), np.log for the rare rest (second sweep).
    up (t = 0): e1 = R - v (row j, k + 1), e2 = UR - v (row j + 1, k + odd);
    down (t = 1): e1 = UR - v (row j + 1, k + odd), e2 = UL - v (row j + 1, k + odd - 1)."""
    ny = P.shape[1]
    ilx, ily = 1.0 / lx, 1.0 / ly
    gbar3, C2, NRM = material.gbar[3], material.C2, work.NRM
    for j in prange(ny):
        ju = j + 1 if j + 1 < ny else 0
        odd = j & 1
        if C2 != 0.0:
            _geometry_row(P, nx, lx, ly, ilx, ily, gbar3, C2, NRM, 0, j, j, 1, ju, odd, True)
            _geometry_row(P, nx, lx, ly, ilx, ily, gbar3, C2, NRM, 1, j, ju, odd, ju,
                          odd - 1, True)
        else:
            _geometry_row(P, nx, lx, ly, ilx, ily, gbar3, C2, NRM, 0, j, j, 1, ju, odd,
                          False)
            _geometry_row(P, nx, lx, ly, ilx, ily, gbar3, C2, NRM, 1, j, ju, odd, ju,
                          odd - 1, False)


@njit(cache=True, inline="always", error_model="numpy")
def _face_row(P, nx, lx, ly, ilx, ily, gbar, S, weight_ref, paper, khat, NRM, FF, VIR, SC,
              t, j, ja, oa, jb, ob, q1, jr, q2):
    gb11, gb22, gb12 = gbar[0], gbar[1], gbar[2]
    S00, S01, S02 = S[0, 0], S[0, 1], S[0, 2]
    S10, S11, S12 = S[1, 0], S[1, 1], S[1, 2]
    S20, S21, S22 = S[2, 0], S[2, 1], S[2, 2]
    S30, S31, S32 = S[3, 0], S[3, 1], S[3, 2]
    """Faces of type t in row j: corners (j, k), (ja, k + oa), (jb, k + ob); dihedral
    partners (type 1 - t) at (j, k), (j, k + q1), (jr, k + q2). Three vectorisable
    sweeps (LLVM gives up on one loop with all these memory streams): bending vector
    P_I into the row scratch SC[j], then stress and forces, then the virial."""
    o = 1 - t
    # A: bending vector P_I = khat / |e1 x e2| sum_J (n_J - (n_I . n_J) n_I)
    for k in range(1, nx + 1):
        sx = NRM[o, 0, j, k] + NRM[o, 0, j, k + q1] + NRM[o, 0, jr, k + q2]
        sy = NRM[o, 1, j, k] + NRM[o, 1, j, k + q1] + NRM[o, 1, jr, k + q2]
        sz = NRM[o, 2, j, k] + NRM[o, 2, j, k + q1] + NRM[o, 2, jr, k + q2]
        ix, iy, iz = NRM[t, 0, j, k], NRM[t, 1, j, k], NRM[t, 2, j, k]
        cos = ix * sx + iy * sy + iz * sz  # sum over partners of n_I . n_J
        cb = khat * NRM[t, 3, j, k]
        SC[j, 0, k] = cb * (sx - cos * ix)
        SC[j, 1, k] = cb * (sy - cos * iy)
        SC[j, 2, k] = cb * (sz - cos * iz)
    # B: stress, T-scheme forces plus the bending share e2 x P_I, -e1 x P_I
    for k in range(1, nx + 1):
        e1x, e1y, e1z, e2x, e2y, e2z = _edges(P, lx, ly, ilx, ily, j, ja, oa, jb, ob, k)
        g11 = e1x * e1x + e1y * e1y + e1z * e1z
        g22 = e2x * e2x + e2y * e2y + e2z * e2z
        g12 = e1x * e2x + e1y * e2y + e1z * e2z
        u11 = 0.5 * (g11 - gb11)
        u22 = 0.5 * (g22 - gb22)
        u12 = 0.5 * (g12 - gb12)
        c = NRM[t, 4, j, k]
        s11 = S00 * u11 + S01 * u22 + S02 * u12 + c * g22
        s12 = S10 * u11 + S11 * u22 + S12 * u12 - c * g12
        s21 = S20 * u11 + S21 * u22 + S22 * u12 - c * g12
        s22 = S30 * u11 + S31 * u22 + S32 * u12 + c * g11
        inv_m = NRM[t, 3, j, k]
        w = 0.5 / inv_m if paper else weight_ref
        px, py, pz = SC[j, 0, k], SC[j, 1, k], SC[j, 2, k]
        bx, by, bz = _cross(e2x, e2y, e2z, px, py, pz)
        FF[t, 0, j, k] = -w * (s11 * e1x + s12 * e2x) + bx
        FF[t, 1, j, k] = -w * (s11 * e1y + s12 * e2y) + by
        FF[t, 2, j, k] = -w * (s11 * e1z + s12 * e2z) + bz
        bx, by, bz = _cross(e1x, e1y, e1z, px, py, pz)
        FF[t, 3, j, k] = -w * (s21 * e1x + s22 * e2x) - bx
        FF[t, 4, j, k] = -w * (s21 * e1y + s22 * e2y) - by
        FF[t, 5, j, k] = -w * (s21 * e1z + s22 * e2z) - bz
    # D: virial
    for k in range(1, nx + 1):
        e1x, e1y, e1z, e2x, e2y, e2z = _edges(P, lx, ly, ilx, ily, j, ja, oa, jb, ob, k)
        VIR[j, t * nx + k - 1] = (e1x * FF[t, 0, j, k] + e1y * FF[t, 1, j, k]
                                  + e2x * FF[t, 3, j, k] + e2y * FF[t, 4, j, k])

    for c in range(6):
        fill_ghosts(FF[t, c, j], nx)


def face_pass_py(P, nx, lx, ly, material, work):
    """Forces of every face on its corners: T-scheme (paper main text; DESIGN 3.4) plus
    the face's share of the dihedral springs; in-plane virial per face.

    T-scheme: with T^k = N_l sigma^{lk}, the half-edge tractions sum to
    F_2 = -w sigma^{1k} e_k, F_3 = -w sigma^{2k} e_k, F_1 = -F_2 - F_3 with w = A_current
    (paper) or w = A_ref (conservative: exactly -grad E for even moduli,
    E = sum A_ref sigma^{ij} u_ij / 2). gbar = (gb11, gb22, gb12, det gb).
    sigma = S u + c (g22, -g12, -g12, g11) with c = 4 C2 G / det g from the geometry pass.

    Bending, E = khat sum_pairs (1 - n_I . n_J) (kappa = (sqrt 3 / 2) khat): the terms of
    grad(n_I . n_J) through n_I are (r_{k+1} - r_{k+2}) x P_I for corner k, with
    P_I = sum_J (n_J - (n_I . n_J) n_I) / |e1 x e2| over the three partners J; so
    F_2 += khat e2 x P_I, F_3 -= khat e1 x P_I (and F_1 = -F_2 - F_3 still).
    Partners: up(j, i): down(j, i), down(j, i + 1), down(j-1, i + odd);
              down(j, i): up(j, i), up(j, i - 1), up(j+1, i + odd - 1)  (odd = j mod 2).
    """
    ny = P.shape[1]
    ilx, ily = 1.0 / lx, 1.0 / ly
    gbar, S, weight_ref = material.gbar, material.S, material.weight_ref
    paper, khat = material.paper, material.khat
    NRM, FF, VIR, SC = work.NRM, work.FF, work.VIR, work.SC
    for j in prange(ny):
        ju = j + 1 if j + 1 < ny else 0
        jd = j - 1 if j > 0 else ny - 1
        odd = j & 1
        _face_row(P, nx, lx, ly, ilx, ily, gbar, S, weight_ref, paper, khat, NRM, FF, VIR,
                  SC, 0, j, j, 1, ju, odd, 1, jd, odd)
        _face_row(P, nx, lx, ly, ilx, ily, gbar, S, weight_ref, paper, khat, NRM, FF, VIR,
                  SC, 1, j, ju, odd, ju, odd - 1, -1, ju, odd - 1)
        VIR[j, 2 * nx] = row_sum(VIR[j, :2 * nx])  # row sum, in column order


@njit(cache=True, inline="always", error_model="numpy")
def vertex_force(FF, c, j, jd, odd, k):
    """Total force component c on vertex (j, k - 1) from its 6 (face, corner) entries:
    corner 1 of up(j, i) and down(j, i), corner 2 of up(j, i - 1), corner 3 of
    up(j-1, i - 1 + odd), corner 2 of down(j-1, i - 1 + odd), corner 3 of
    down(j-1, i + odd)."""
    return (FF[0, c, j, k - 1] + FF[0, c + 3, jd, k - 1 + odd] + FF[1, c, jd, k - 1 + odd]
            + FF[1, c + 3, jd, k + odd]
            - (FF[0, c, j, k] + FF[0, c + 3, j, k]) - (FF[1, c, j, k] + FF[1, c + 3, j, k]))


@njit(cache=True, parallel=True, error_model="numpy")
def gather_forces(FF, nx, out):
    """out (N, 3) = total force on every vertex (diagnostics and tests)."""
    ny = FF.shape[2]
    for j in prange(ny):
        jd = j - 1 if j > 0 else ny - 1
        odd = j % 2
        for i in range(nx):
            for c in range(3):
                out[j * nx + i, c] = vertex_force(FF, c, j, jd, odd, i + 1)


# Each pass compiled twice: parallel over rows, and serial (the same arithmetic in the
# same order, so both give bitwise-identical results; serial avoids thread start-up on
# one thread and on small sheets).
_opts = dict(cache=True, error_model="numpy")


def _twin(py_func, suffix):
    """A copy of py_func under another qualified name. numba names a cache file by the
    function's qualified name and keys its entries by signature and bytecode, not by the
    `parallel` flag: jitting one function twice would make the serial and the parallel
    dispatcher share one cache entry and load each other's code."""
    twin = types.FunctionType(py_func.__code__, py_func.__globals__,
                              py_func.__name__ + suffix, py_func.__defaults__,
                              py_func.__closure__)
    twin.__qualname__ = py_func.__qualname__ + suffix
    twin.__doc__ = py_func.__doc__
    return twin


geometry_pass = njit(parallel=True, **_opts)(_twin(geometry_pass_py, "_parallel"))
geometry_pass_serial = njit(**_opts)(_twin(geometry_pass_py, "_serial"))
face_pass = njit(parallel=True, **_opts)(_twin(face_pass_py, "_parallel"))
face_pass_serial = njit(**_opts)(_twin(face_pass_py, "_serial"))


@njit(cache=True, error_model="numpy")
def virial_sum(VIR):
    """Sum of the per-face virials: the face pass's row sums (up faces, then down faces,
    in column order; column 2 n_x), then rows in order."""
    s = 0.0
    for j in range(VIR.shape[0]):
        s += VIR[j, VIR.shape[1] - 1]
    return s


@njit(cache=True, error_model="numpy")
def forces_pass(parallel, P, nx, lx, ly, material, work):
    """Forces of the sheet at positions P in the box lx by ly: geometry, then per-face
    forces into work.FF and virials into work.VIR (parallel or serial twins, bitwise
    equal)."""
    if parallel:
        geometry_pass(P, nx, lx, ly, material, work)
        face_pass(P, nx, lx, ly, material, work)
    else:
        geometry_pass_serial(P, nx, lx, ly, material, work)
        face_pass_serial(P, nx, lx, ly, material, work)


@njit(cache=True, error_model="numpy")
def barostat_factor(baro, VIR, box_scale, pressure_out):
    """Berendsen factor s'/s of the box for this step (1 without a barostat), from the
    virial pressure P = (N kT + W / 2) / (s^2 A_ref), W = sum r . F over the in-plane
    components (pairwise form; stored in pressure_out[0]):
    d ln A / dt = (P - P_target) / (tau B)."""
    if not baro.on:
        return 1.0
    p = (baro.n_kT + 0.5 * virial_sum(VIR)) / (baro.area_ref * box_scale * box_scale)
    pressure_out[0] = p
    return 1.0 + baro.rate * (p - baro.target)
