"""numba kernels of one mesh time step (paper S-2; DESIGN 3.4). No Python objects, no
allocation per step, no write races: every kernel runs over lattice rows, each row
writes only its own faces / edges / vertices / row sums, and the row sums are reduced
sequentially in row order, so results do not depend on the thread count.

One step is three parallel passes:
    face_pass    per face: metric strain, stress (odd law + C2), T-scheme forces on the
                 corners (stored as the forces on corners 2 and 3; corner 1 gets minus
                 their sum), unit normal, in-plane virial;
    bending_pass per dihedral pair: forces of E = khat (1 - n_I . n_J) on its 4 vertices;
    update_pass  per vertex: gather forces, draw noise, BAOAB-limit / Euler-Maruyama
                 step, Berendsen rescaling of x, y.

Random numbers are counter-based (SplitMix64 at stream position
step * 3N + 3 v + component, Box-Muller on consecutive pairs), so a draw depends only
on (seed key, step, vertex, component): reproducible, resumable from (key, step) and
independent of threads.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
MIX1 = np.uint64(0xBF58476D1CE4E5B9)
MIX2 = np.uint64(0x94D049BB133111EB)
TWO_PI = 2.0 * np.pi
INV_2_53 = 1.0 / 9007199254740992.0

NOISE_NONE, NOISE_BAOAB, NOISE_EULER = 0, 1, 2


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
def normals_into(flat, key, base, start, stop):
    """flat[start:stop] = standard normals of stream positions base + p (Box-Muller on
    consecutive pairs; start and stop even)."""
    for p in range(start, stop, 2):
        q = base + np.uint64(p)
        u1 = splitmix_uniform(key, q)
        u2 = splitmix_uniform(key, q + np.uint64(1))
        r = np.sqrt(-2.0 * np.log(u1))
        flat[p] = r * np.cos(TWO_PI * u2)
        flat[p + 1] = r * np.sin(TWO_PI * u2)


@njit(cache=True, parallel=True, error_model="numpy")
def fill_normals(out, key, step, nx):
    """out (N, 3) = the standard normals that `update_pass` draws at `step`."""
    n = out.shape[0]
    flat = out.reshape(3 * n)
    base = np.uint64(step) * np.uint64(3 * n)
    for j in prange(n // nx):
        normals_into(flat, key, base, 3 * nx * j, 3 * nx * (j + 1))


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
        c = 4.0 * C2 * np.log(det / gbar[3]) / det
        s11 += c * g22
        s22 += c * g11
        s12 -= c * g12
        s21 -= c * g12
    return s11, s12, s21, s22


def face_pass_py(pos, faces, nx, lx, ly, gbar, S, C2, weight_ref, paper,
              face_force, face_normal, row_virial):
    """T-scheme forces of every face (paper main text; DESIGN 3.4).

    With T^k = N_l sigma^{lk}, the half-edge tractions sum to F_2 = -w sigma^{1k} e_k,
    F_3 = -w sigma^{2k} e_k, F_1 = -F_2 - F_3 with w = A_current (paper) or w = A_ref
    (conservative: exactly -grad E for even moduli, E = sum A_ref sigma^{ij} u_ij / 2).
    gbar = (gb11, gb22, gb12, det gb); face_normal rows = (n_hat, 1/|e1 x e2|).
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
            mx = e1y * e2z - e1z * e2y
            my = e1z * e2x - e1x * e2z
            mz = e1x * e2y - e1y * e2x
            inv_m = 1.0 / np.sqrt(mx * mx + my * my + mz * mz)
            face_normal[f, 0] = mx * inv_m
            face_normal[f, 1] = my * inv_m
            face_normal[f, 2] = mz * inv_m
            face_normal[f, 3] = inv_m
            s11, s12, s21, s22 = face_stress(g11, g22, g12, gbar, S, C2)
            w = 0.5 / inv_m if paper else weight_ref
            f2x = -w * (s11 * e1x + s12 * e2x)
            f2y = -w * (s11 * e1y + s12 * e2y)
            f2z = -w * (s11 * e1z + s12 * e2z)
            f3x = -w * (s21 * e1x + s22 * e2x)
            f3y = -w * (s21 * e1y + s22 * e2y)
            f3z = -w * (s21 * e1z + s22 * e2z)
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


def bending_pass_py(pos, edges, edge_faces, face_normal, nx, lx, ly, khat,
                 edge_force, row_virial):
    """Dihedral springs E = khat sum (1 - n_I . n_J) (paper, Seung-Nelson), kappa =
    (sqrt 3 / 2) khat. With P_I = (n_J - (n_I.n_J) n_I) / |m_I| and face I = (a, b, c),
    d(n_I.n_J)/dr_k = (r_{k+1} - r_{k+2}) x P_I over the corners of each face.
    edge_force rows: forces on (b, c, a, d). row_virial gets the in-plane virial."""
    ny = edges.shape[0] // (3 * nx)
    ilx, ily = 1.0 / lx, 1.0 / ly
    for j in prange(ny):
        vir = 0.0
        for e in range(3 * nx * j, 3 * nx * (j + 1)):
            b, c, a, d = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
            fi, fj = edge_faces[e, 0], edge_faces[e, 1]
            bcx = wrap(pos[c, 0] - pos[b, 0], lx, ilx)
            bcy = wrap(pos[c, 1] - pos[b, 1], ly, ily)
            bcz = pos[c, 2] - pos[b, 2]
            bax = wrap(pos[a, 0] - pos[b, 0], lx, ilx)
            bay = wrap(pos[a, 1] - pos[b, 1], ly, ily)
            baz = pos[a, 2] - pos[b, 2]
            bdx = wrap(pos[d, 0] - pos[b, 0], lx, ilx)
            bdy = wrap(pos[d, 1] - pos[b, 1], ly, ily)
            bdz = pos[d, 2] - pos[b, 2]
            nix, niy, niz = face_normal[fi, 0], face_normal[fi, 1], face_normal[fi, 2]
            njx, njy, njz = face_normal[fj, 0], face_normal[fj, 1], face_normal[fj, 2]
            cos = nix * njx + niy * njy + niz * njz
            wi = khat * face_normal[fi, 3]
            wj = khat * face_normal[fj, 3]
            # khat P_I and khat P_J: force = +khat grad(n_I . n_J)
            pix, piy, piz = wi * (njx - cos * nix), wi * (njy - cos * niy), wi * (njz - cos * niz)
            pjx, pjy, pjz = wj * (nix - cos * njx), wj * (niy - cos * njy), wj * (niz - cos * njz)
            # face I (a, b, c): a <- (r_b - r_c), b <- (r_c - r_a), c <- (r_a - r_b)
            fax, fay, faz = _cross(-bcx, -bcy, -bcz, pix, piy, piz)
            tbx, tby, tbz = _cross(bcx - bax, bcy - bay, bcz - baz, pix, piy, piz)
            tcx, tcy, tcz = _cross(bax, bay, baz, pix, piy, piz)
            # face J (d, c, b): d <- (r_c - r_b), c <- (r_b - r_d), b <- (r_d - r_c)
            fdx, fdy, fdz = _cross(bcx, bcy, bcz, pjx, pjy, pjz)
            ucx, ucy, ucz = _cross(-bdx, -bdy, -bdz, pjx, pjy, pjz)
            ubx, uby, ubz = _cross(bdx - bcx, bdy - bcy, bdz - bcz, pjx, pjy, pjz)
            fcx, fcy, fcz = tcx + ucx, tcy + ucy, tcz + ucz
            edge_force[e, 0] = tbx + ubx
            edge_force[e, 1] = tby + uby
            edge_force[e, 2] = tbz + ubz
            edge_force[e, 3] = fcx
            edge_force[e, 4] = fcy
            edge_force[e, 5] = fcz
            edge_force[e, 6] = fax
            edge_force[e, 7] = fay
            edge_force[e, 8] = faz
            edge_force[e, 9] = fdx
            edge_force[e, 10] = fdy
            edge_force[e, 11] = fdz
            vir += bcx * fcx + bcy * fcy + bax * fax + bay * fay + bdx * fdx + bdy * fdy
        row_virial[j] = vir


@njit(cache=True, inline="always", error_model="numpy")
def vertex_force(v, vertex_faces, vertex_edges, face_force, edge_force):
    """Total force on vertex v gathered over its 6 faces and 12 dihedral slots."""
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
    for k in range(12):
        e, slot = vertex_edges[v, k, 0], vertex_edges[v, k, 1]
        o = 3 * slot
        fx += edge_force[e, o]
        fy += edge_force[e, o + 1]
        fz += edge_force[e, o + 2]
    return fx, fy, fz


@njit(cache=True, parallel=True, error_model="numpy")
def gather_forces(vertex_faces, vertex_edges, face_force, edge_force, out):
    """out (N, 3) = total force on every vertex (diagnostics and tests)."""
    for v in prange(out.shape[0]):
        out[v, 0], out[v, 1], out[v, 2] = vertex_force(v, vertex_faces, vertex_edges,
                                                       face_force, edge_force)


def update_pass_py(pos, vertex_faces, vertex_edges, face_force, edge_force, nx,
                drift, amp, noise_mode, noise_old, noise_new, key, step, scale):
    """x_{n+1} = s' [x_n + dt Gamma F(x_n) + noise] (x, y scaled by the barostat factor
    s'; z not). noise: BAOAB-limit amp (R_n + R_{n+1}), amp = sqrt(kT dt L / 2) (DESIGN
    3.4; paper Eq. BAOAB with dt -> 2 dt); Euler-Maruyama amp R_{n+1}, amp = sqrt(2 kT dt L).
    noise_new is filled here with the draws of this step (counter-based)."""
    n = pos.shape[0]
    ny = n // nx
    base = np.uint64(step) * np.uint64(3 * n)
    for j in prange(ny):
        if noise_mode != NOISE_NONE:
            normals_into(noise_new.reshape(3 * n), key, base, 3 * nx * j, 3 * nx * (j + 1))
        for v in range(nx * j, nx * (j + 1)):
            fx, fy, fz = vertex_force(v, vertex_faces, vertex_edges, face_force, edge_force)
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
bending_pass = njit(cache=True, parallel=True, error_model="numpy")(bending_pass_py)
bending_pass_serial = njit(cache=True, error_model="numpy")(bending_pass_py)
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
def advance(n_steps, pos, faces, edges, edge_faces, vertex_faces, vertex_edges, nx,
            box0, box_scale, gbar, S, C2, weight_ref, paper, khat,
            drift, amp, noise_mode, noise, key, step,
            baro_on, baro_rate, baro_target, n_kT, area_ref,
            face_force, face_normal, edge_force, vir_face, vir_edge, pressure_out,
            parallel):
    """Run n_steps time steps; returns (box_scale, step). noise (2, N, 3): R_n lives in
    noise[step % 2]. pressure_out[0] gets the last step's virial pressure
    P = (N kT + W / 2) / A, W = sum r . F over in-plane components (pairwise form)."""
    for _ in range(n_steps):
        lx = box0[0] * box_scale
        ly = box0[1] * box_scale
        if parallel:
            face_pass(pos, faces, nx, lx, ly, gbar, S, C2, weight_ref, paper,
                      face_force, face_normal, vir_face)
            bending_pass(pos, edges, edge_faces, face_normal, nx, lx, ly, khat,
                         edge_force, vir_edge)
        else:
            face_pass_serial(pos, faces, nx, lx, ly, gbar, S, C2, weight_ref, paper,
                             face_force, face_normal, vir_face)
            bending_pass_serial(pos, edges, edge_faces, face_normal, nx, lx, ly, khat,
                                edge_force, vir_edge)
        scale = 1.0
        if baro_on:
            area = area_ref * box_scale * box_scale
            p = (n_kT + 0.5 * (row_sum(vir_face) + row_sum(vir_edge))) / area
            pressure_out[0] = p
            # Berendsen: d ln A / dt = (P - P_target) / (tau B)
            scale = 1.0 + baro_rate * (p - baro_target)
        old = noise[step % 2]
        new = noise[(step + 1) % 2]
        if parallel:
            update_pass(pos, vertex_faces, vertex_edges, face_force, edge_force, nx,
                        drift, amp, noise_mode, old, new, key, step, scale)
        else:
            update_pass_serial(pos, vertex_faces, vertex_edges, face_force, edge_force, nx,
                               drift, amp, noise_mode, old, new, key, step, scale)
        box_scale *= scale
        step += 1
    return box_scale, step


@njit(cache=True, parallel=True, error_model="numpy")
def face_health(pos, faces, nx, lx, ly, det_ref, out):
    """Per face: det g / det gb (degeneration) and the z component of the unit normal
    (flip of a face in a nearly flat sheet); out (F, 2)."""
    ny = faces.shape[0] // (2 * nx)
    ilx, ily = 1.0 / lx, 1.0 / ly
    for j in prange(ny):
        for f in range(2 * nx * j, 2 * nx * (j + 1)):
            e1x, e1y, e1z, e2x, e2y, e2z = face_geometry(
                pos, faces[f, 0], faces[f, 1], faces[f, 2], lx, ly, ilx, ily)
            mx = e1y * e2z - e1z * e2y
            my = e1z * e2x - e1x * e2z
            mz = e1x * e2y - e1y * e2x
            m2 = mx * mx + my * my + mz * mz
            out[f, 0] = m2 / det_ref
            out[f, 1] = mz / np.sqrt(m2) if m2 > 0 else -1.0
