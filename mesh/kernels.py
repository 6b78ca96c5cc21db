"""numba kernels of one mesh time step (paper S-2; DESIGN 3.4). No Python objects, no
allocation per step, no write races: every kernel runs over lattice rows, each row
writes only its own faces / edges / vertices / row sums, and the row sums are reduced
sequentially in row order, so results do not depend on the thread count.

One step is three parallel passes:
    face_normals per face: unit normal and 1 / |e1 x e2|;
    face_pass    per face: metric strain, stress (odd law + C2), T-scheme forces and the
                 face's share of the dihedral-spring forces on its corners (stored as the
                 forces on corners 2 and 3; corner 1 gets minus their sum), virial;
    update_pass  per vertex: gather forces from its 6 faces, draw noise, BAOAB-limit /
                 Euler-Maruyama step, Berendsen rescaling of x, y.

Random numbers are counter-based (SplitMix64 at stream position
step * 3N + 3 v + component, mapped by the normal quantile), so a draw depends only
on (seed key, step, vertex, component): reproducible, resumable from (key, step) and
independent of threads.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
MIX1 = np.uint64(0xBF58476D1CE4E5B9)
MIX2 = np.uint64(0x94D049BB133111EB)
INV_2_53 = 1.0 / 9007199254740992.0

NOISE_NONE, NOISE_BAOAB, NOISE_EULER = 0, 1, 2

# Acklam's coefficients of the normal quantile
A1, A2, A3 = -3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02
A4, A5, A6 = 1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00
B1, B2, B3 = -5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02
B4, B5 = 6.680131188771972e+01, -1.328068155288572e+01
T1, T2, T3 = -7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00
T4, T5, T6 = -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00
U1, U2, U3 = 7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00
U4 = 3.754408661907416e+00
P_LOW = 0.02425


@njit(cache=True, inline="always", error_model="numpy")
def wrap(d, length, inv_length):
    """Minimum-image component of a difference vector."""
    return d - length * np.rint(d * inv_length)


@njit(cache=True, inline="always", error_model="numpy")
def splitmix_uniform(key, position):
    """Uniform in (0, 1) from stream position `position` of SplitMix64 seeded by key."""
    z = key + (position + np.uint64(1)) * GOLDEN
    z = (z ^ (z >> np.uint64(30))) * MIX1
    z = (z ^ (z >> np.uint64(27))) * MIX2
    z = z ^ (z >> np.uint64(31))
    return (np.float64(z >> np.uint64(11)) + 0.5) * INV_2_53


@njit(cache=True, inline="always", error_model="numpy")
def normals_into(flat, uniforms, key, base, start, stop):
    """flat[p] = standard normal of stream position base + p for start <= p < stop, by the
    normal quantile of the SplitMix64 uniform (Acklam's rational approximation, relative
    error < 1.2e-9): a branch-free vectorizable central pass over all p, then the rare
    tails (4.85 %) redone from the stored uniforms (uniforms[0 : stop - start])."""
    for p in range(start, stop):
        u = splitmix_uniform(key, base + np.uint64(p))
        uniforms[p - start] = u
        q = u - 0.5
        r = q * q
        num = (((((A1 * r + A2) * r + A3) * r + A4) * r + A5) * r + A6) * q
        flat[p] = num / (((((B1 * r + B2) * r + B3) * r + B4) * r + B5) * r + 1.0)
    for p in range(start, stop):
        u = uniforms[p - start]
        if abs(u - 0.5) > 0.5 - P_LOW:
            tail = min(u, 1.0 - u)
            q = np.sqrt(-2.0 * np.log(tail))
            x = ((((((T1 * q + T2) * q + T3) * q + T4) * q + T5) * q + T6)
                 / ((((U1 * q + U2) * q + U3) * q + U4) * q + 1.0))
            flat[p] = x if u < 0.5 else -x


@njit(cache=True, parallel=True, error_model="numpy")
def fill_normals(out, key, step, nx, uniforms):
    """out (N, 3) = the standard normals that `update_pass` draws at `step`;
    uniforms (n_y, 3 n_x) scratch."""
    n = out.shape[0]
    flat = out.reshape(3 * n)
    base = np.uint64(step) * np.uint64(3 * n)
    for j in prange(n // nx):
        normals_into(flat, uniforms[j], key, base, 3 * nx * j, 3 * nx * (j + 1))


@njit(cache=True, inline="always", error_model="numpy")
def face_geometry(pos, p1, p2, p3, lx, ly, ilx, ily):
    """Current basis e1 = r2 - r1, e2 = r3 - r1 (minimum image) as six scalars."""
    e1x = wrap(pos[p2, 0] - pos[p1, 0], lx, ilx)
    e1y = wrap(pos[p2, 1] - pos[p1, 1], ly, ily)
    e1z = pos[p2, 2] - pos[p1, 2]
    e2x = wrap(pos[p3, 0] - pos[p1, 0], lx, ilx)
    e2y = wrap(pos[p3, 1] - pos[p1, 1], ly, ily)
    e2z = pos[p3, 2] - pos[p1, 2]
    return e1x, e1y, e1z, e2x, e2y, e2z


@njit(cache=True, inline="always", error_model="numpy")
def log_near_one(x):
    """log x; for |x - 1| < ~0.1 by the series 2 atanh(t), t = (x-1)/(x+1), to 8 terms
    (truncation below 1e-17 relative), else np.log."""
    t = (x - 1.0) / (x + 1.0)
    if abs(t) > 0.05:
        return np.log(x)
    t2 = t * t
    series = 1.0 + t2 * (1.0 / 3 + t2 * (1.0 / 5 + t2 * (1.0 / 7 + t2 * (
        1.0 / 9 + t2 * (1.0 / 11 + t2 * (1.0 / 13 + t2 * (1.0 / 15)))))))
    return 2.0 * t * series


@njit(cache=True, inline="always", error_model="numpy")
def face_stress(g11, g22, g12, gbar, S, C2):
    """sigma^{11}, sigma^{12}, sigma^{21}, sigma^{22}: odd constitutive law (paper Eq.
    CModTensorSim) plus the area potential 4 C2 G g^{ij}, G = log(det g / det gb)."""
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


def face_normals_py(pos, faces, nx, lx, ly, face_normal):
    """face_normal rows = (n_hat, 1/|e1 x e2|) of every face (needed by the bending of
    the neighbouring faces, hence a pass of its own)."""
    ny = faces.shape[0] // (2 * nx)
    ilx, ily = 1.0 / lx, 1.0 / ly
    for j in prange(ny):
        for f in range(2 * nx * j, 2 * nx * (j + 1)):
            e1x, e1y, e1z, e2x, e2y, e2z = face_geometry(
                pos, faces[f, 0], faces[f, 1], faces[f, 2], lx, ly, ilx, ily)
            mx, my, mz = _cross(e1x, e1y, e1z, e2x, e2y, e2z)
            inv_m = 1.0 / np.sqrt(mx * mx + my * my + mz * mz)
            face_normal[f, 0] = mx * inv_m
            face_normal[f, 1] = my * inv_m
            face_normal[f, 2] = mz * inv_m
            face_normal[f, 3] = inv_m


def face_pass_py(pos, faces, face_nbrs, nx, lx, ly, gbar, S, C2, weight_ref, paper, khat,
                 face_normal, face_force, row_virial):
    """Forces of every face on its corners: T-scheme (paper main text; DESIGN 3.4) plus
    the face's share of the dihedral springs; in-plane virial per row.

    T-scheme: with T^k = N_l sigma^{lk}, the half-edge tractions sum to
    F_2 = -w sigma^{1k} e_k, F_3 = -w sigma^{2k} e_k, F_1 = -F_2 - F_3 with w = A_current
    (paper) or w = A_ref (conservative: exactly -grad E for even moduli,
    E = sum A_ref sigma^{ij} u_ij / 2). gbar = (gb11, gb22, gb12, det gb).

    Bending, E = khat sum_pairs (1 - n_I . n_J) (kappa = (sqrt 3 / 2) khat): the terms of
    grad(n_I . n_J) through n_I are (r_{k+1} - r_{k+2}) x P_I for corner k, with
    P_I = sum_J (n_J - (n_I . n_J) n_I) / |e1 x e2| over the three partners J; so
    F_2 += khat e2 x P_I, F_3 -= khat e1 x P_I (and F_1 = -F_2 - F_3 still).
    """
    ny = faces.shape[0] // (2 * nx)
    ilx, ily = 1.0 / lx, 1.0 / ly
    for j in prange(ny):
        vir = 0.0
        for f in range(2 * nx * j, 2 * nx * (j + 1)):
            e1x, e1y, e1z, e2x, e2y, e2z = face_geometry(
                pos, faces[f, 0], faces[f, 1], faces[f, 2], lx, ly, ilx, ily)
            g11 = e1x * e1x + e1y * e1y + e1z * e1z
            g22 = e2x * e2x + e2y * e2y + e2z * e2z
            g12 = e1x * e2x + e1y * e2y + e1z * e2z
            s11, s12, s21, s22 = face_stress(g11, g22, g12, gbar, S, C2)
            inv_m = face_normal[f, 3]
            w = 0.5 / inv_m if paper else weight_ref
            f2x = -w * (s11 * e1x + s12 * e2x)
            f2y = -w * (s11 * e1y + s12 * e2y)
            f2z = -w * (s11 * e1z + s12 * e2z)
            f3x = -w * (s21 * e1x + s22 * e2x)
            f3y = -w * (s21 * e1y + s22 * e2y)
            f3z = -w * (s21 * e1z + s22 * e2z)
            nix, niy, niz = face_normal[f, 0], face_normal[f, 1], face_normal[f, 2]
            a, b, d = face_nbrs[f, 0], face_nbrs[f, 1], face_nbrs[f, 2]
            sx = face_normal[a, 0] + face_normal[b, 0] + face_normal[d, 0]
            sy = face_normal[a, 1] + face_normal[b, 1] + face_normal[d, 1]
            sz = face_normal[a, 2] + face_normal[b, 2] + face_normal[d, 2]
            cos = nix * sx + niy * sy + niz * sz  # sum over partners of n_I . n_J
            c = khat * inv_m
            px, py, pz = c * (sx - cos * nix), c * (sy - cos * niy), c * (sz - cos * niz)
            bx, by, bz = _cross(e2x, e2y, e2z, px, py, pz)
            f2x += bx
            f2y += by
            f2z += bz
            bx, by, bz = _cross(e1x, e1y, e1z, px, py, pz)
            f3x -= bx
            f3y -= by
            f3z -= bz
            face_force[f, 0] = f2x
            face_force[f, 1] = f2y
            face_force[f, 2] = f2z
            face_force[f, 3] = f3x
            face_force[f, 4] = f3y
            face_force[f, 5] = f3z
            vir += e1x * f2x + e1y * f2y + e2x * f3x + e2y * f3y
        row_virial[j] = vir


@njit(cache=True, inline="always", error_model="numpy")
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, inline="always", error_model="numpy")
def vertex_force(v, vertex_faces, face_force):
    """Total force on vertex v gathered over its 6 (face, corner) entries."""
    fx = 0.0
    fy = 0.0
    fz = 0.0
    for k in range(6):
        f, corner = vertex_faces[v, k, 0], vertex_faces[v, k, 1]
        if corner == 0:
            fx -= face_force[f, 0] + face_force[f, 3]
            fy -= face_force[f, 1] + face_force[f, 4]
            fz -= face_force[f, 2] + face_force[f, 5]
        else:
            o = 3 * (corner - 1)
            fx += face_force[f, o]
            fy += face_force[f, o + 1]
            fz += face_force[f, o + 2]
    return fx, fy, fz


@njit(cache=True, parallel=True, error_model="numpy")
def gather_forces(vertex_faces, face_force, out):
    """out (N, 3) = total force on every vertex (diagnostics and tests)."""
    for v in prange(out.shape[0]):
        out[v, 0], out[v, 1], out[v, 2] = vertex_force(v, vertex_faces, face_force)


def update_pass_py(pos, vertex_faces, face_force, nx,
                   drift, amp, noise_mode, noise_old, noise_new, key, step, scale, uniforms):
    """x_{n+1} = s' [x_n + dt Gamma F(x_n) + noise] (x, y scaled by the barostat factor
    s'; z not). noise: BAOAB-limit amp (R_n + R_{n+1}), amp = sqrt(kT dt L / 2) (DESIGN
    3.4; paper Eq. BAOAB with dt -> 2 dt); Euler-Maruyama amp R_{n+1}, amp = sqrt(2 kT dt L).
    noise_new is filled here with the draws of this step (counter-based)."""
    n = pos.shape[0]
    ny = n // nx
    base = np.uint64(step) * np.uint64(3 * n)
    for j in prange(ny):
        if noise_mode != NOISE_NONE:
            normals_into(noise_new.reshape(3 * n), uniforms[j], key, base, 3 * nx * j,
                         3 * nx * (j + 1))
        for v in range(nx * j, nx * (j + 1)):
            fx, fy, fz = vertex_force(v, vertex_faces, face_force)
            x = pos[v, 0] + drift[0] * fx
            y = pos[v, 1] + drift[1] * fy
            z = pos[v, 2] + drift[2] * fz
            if noise_mode == NOISE_BAOAB:
                x += amp[0] * (noise_old[v, 0] + noise_new[v, 0])
                y += amp[1] * (noise_old[v, 1] + noise_new[v, 1])
                z += amp[2] * (noise_old[v, 2] + noise_new[v, 2])
            elif noise_mode == NOISE_EULER:
                x += amp[0] * noise_new[v, 0]
                y += amp[1] * noise_new[v, 1]
                z += amp[2] * noise_new[v, 2]
            pos[v, 0] = scale * x
            pos[v, 1] = scale * y
            pos[v, 2] = z


# Each pass compiled twice: parallel over rows, and serial (the same arithmetic in the
# same order, so both give bitwise-identical results; serial avoids thread start-up on
# one thread and on small sheets).
face_pass = njit(cache=True, parallel=True, error_model="numpy")(face_pass_py)
face_pass_serial = njit(cache=True, error_model="numpy")(face_pass_py)
face_normals = njit(cache=True, parallel=True, error_model="numpy")(face_normals_py)
face_normals_serial = njit(cache=True, error_model="numpy")(face_normals_py)
update_pass = njit(cache=True, parallel=True, error_model="numpy")(update_pass_py)
update_pass_serial = njit(cache=True, error_model="numpy")(update_pass_py)


@njit(cache=True, error_model="numpy")
def row_sum(a):
    """Sum in fixed (row) order: the thread-count independent reduction."""
    s = 0.0
    for k in range(a.shape[0]):
        s += a[k]
    return s


@njit(cache=True, error_model="numpy")
def forces_pass(parallel, pos, faces, face_nbrs, nx, lx, ly, gbar, S, C2, weight_ref,
                paper, khat, face_normal, face_force, row_virial):
    """Normals, then per-face forces (parallel or serial twins, bitwise equal)."""
    if parallel:
        face_normals(pos, faces, nx, lx, ly, face_normal)
        face_pass(pos, faces, face_nbrs, nx, lx, ly, gbar, S, C2, weight_ref, paper, khat,
                  face_normal, face_force, row_virial)
    else:
        face_normals_serial(pos, faces, nx, lx, ly, face_normal)
        face_pass_serial(pos, faces, face_nbrs, nx, lx, ly, gbar, S, C2, weight_ref, paper,
                         khat, face_normal, face_force, row_virial)


@njit(cache=True, error_model="numpy")
def advance(n_steps, parallel, pos, faces, face_nbrs, vertex_faces, nx, box0, box_scale,
            gbar, S, C2, weight_ref, paper, khat, drift, amp, noise_mode, noise, key, step,
            baro_on, baro_rate, baro_target, n_kT, area_ref,
            face_normal, face_force, row_virial, pressure_out, uniforms):
    """Run n_steps time steps; returns (box_scale, step). noise (2, N, 3): R_n lives in
    noise[step % 2]. pressure_out[0] gets the last step's virial pressure
    P = (N kT + W / 2) / A, W = sum r . F over in-plane components (pairwise form)."""
    for _ in range(n_steps):
        lx = box0[0] * box_scale
        ly = box0[1] * box_scale
        forces_pass(parallel, pos, faces, face_nbrs, nx, lx, ly, gbar, S, C2, weight_ref,
                    paper, khat, face_normal, face_force, row_virial)
        scale = 1.0
        if baro_on:
            p = (n_kT + 0.5 * row_sum(row_virial)) / (area_ref * box_scale * box_scale)
            pressure_out[0] = p
            # Berendsen: d ln A / dt = (P - P_target) / (tau B)
            scale = 1.0 + baro_rate * (p - baro_target)
        old = noise[step % 2]
        new = noise[(step + 1) % 2]
        if parallel:
            update_pass(pos, vertex_faces, face_force, nx, drift, amp, noise_mode, old, new,
                        key, step, scale, uniforms)
        else:
            update_pass_serial(pos, vertex_faces, face_force, nx, drift, amp, noise_mode,
                               old, new, key, step, scale, uniforms)
        box_scale *= scale
        step += 1
    return box_scale, step
