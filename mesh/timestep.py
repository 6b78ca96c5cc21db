"""Time-stepping schemes of the mesh (paper S-2 "Integrator"; DESIGN 3.4), separate from
the physics: `mesh.kernels` computes the forces (`forces_pass`: T-scheme, area potential,
dihedral bending) and the Berendsen factor (`barostat_factor`); a scheme turns the forces
and the step's normals into the new positions.

    BAOAB limit (Leimkuhler-Matthews), [mesh] integrator = "baoab":
        x_{n+1} = x_n + dt Gamma F(x_n) + sqrt(kT dt L / 2) (R_n + R_{n+1})
    Euler-Maruyama, [mesh] integrator = "euler":
        x_{n+1} = x_n + dt Gamma F(x_n) + sqrt(2 kT dt L) R_{n+1}

Gamma = diag(D, D, D_f), L = diag(L, L, L_f); the paper's SI Eq. S52 writes the BAOAB
limit with dt/2 (same scheme, other time unit). With the barostat, x and y of x_{n+1} are
multiplied by the box factor s'/s. A scheme is data (`Integrator`: dt Gamma, the noise
amplitude and which noise term), so one update kernel serves both; R_n, the BAOAB
memory, is part of the solver's state (noise[step % 2]).

Fourier acceleration (mesh.precondition): F and R are replaced by P F and P^(1/2) R,
applied by the preconditioner between `accelerated_forces` and `accelerated_update`.
The exponential in-plane step (mesh.exponential) uses the same `accelerated_forces`, its
propagator's transforms, then `exponential_update`.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit, prange

from . import kernels as K

NOISE_NONE, NOISE_BAOAB, NOISE_EULER = 0, 1, 2

Integrator = namedtuple("Integrator", ["drift", "amp", "noise_mode"])
Integrator.__doc__ = """One scheme as data: drift (3,) = dt Gamma per component x, y, z,
amp (3,) the noise amplitude, noise_mode NOISE_BAOAB (amp (R_n + R_{n+1})), NOISE_EULER
(amp R_{n+1}) or NOISE_NONE (kT = 0: no draws)."""

# [mesh] integrator -> (noise mode, amp^2 / (kT dt L))
SCHEMES = {"baoab": (NOISE_BAOAB, 0.5), "euler": (NOISE_EULER, 2.0)}


def integrator_for(scene):
    """The `Integrator` of the scene's [mesh] integrator, dt, mobilities and noise."""
    nz, dt = scene.noise, scene.run.dt
    drift = dt * np.array([nz.D, nz.D, nz.D_f])
    if nz.kT == 0.0:
        return Integrator(drift, np.zeros(3), NOISE_NONE)
    mode, variance = SCHEMES[scene.mesh.integrator]
    strength = np.array([scene.L, scene.L, scene.L_f])
    return Integrator(drift, np.sqrt(variance * nz.kT * dt * strength), mode)


def plain(bundle):
    """A bundle as the plain tuple of its fields, for a call from Python into a compiled
    step, which rebuilds the namedtuple (`K.Material(*material)`, free): numba's
    dispatcher types a plain tuple in C but a namedtuple in Python, ~2 us per bundle and
    call, which the driver's one call per step would pay (docs/validation/schemes.md)."""
    return tuple(bundle)


def start_memory(integrator, noise, seed2, nx, scratch):
    """BAOAB limit: R_0 into noise[0], from an independent stream (key seed2); the other
    schemes keep no memory."""
    if integrator.noise_mode == NOISE_BAOAB:
        K.fill_normals(noise[0], np.uint64(seed2), 0, nx, scratch)


@njit(cache=True, inline="always", error_model="numpy")
def _update_row(P, FF, nx, c, j, jd, odd, d, a, sc, nold, nnew, mode):
    """Component c of the vertices of row j; nold, nnew: this row's noise (3 n_x)."""
    for k in range(1, nx + 1):
        x = P[c, j, k] + d * K.vertex_force(FF, c, j, jd, odd, k)
        if mode == NOISE_BAOAB:
            x += a * (nold[3 * (k - 1) + c] + nnew[3 * (k - 1) + c])
        elif mode == NOISE_EULER:
            x += a * nnew[3 * (k - 1) + c]
        P[c, j, k] = sc * x  # sc = 1 for z: exact
    K.fill_ghosts(P[c, j], nx)


def update_pass_py(P, FF, nx, integrator, noise_old, noise_new, key, step, scale, scratch):
    """x_{n+1} = s' [x_n + dt Gamma F(x_n) + noise] (x, y scaled by the barostat factor
    s'; z not). noise: BAOAB-limit amp (R_n + R_{n+1}), amp = sqrt(kT dt L / 2) (DESIGN
    3.4; paper SI Eq. S52 with dt -> 2 dt); Euler-Maruyama amp R_{n+1}, amp = sqrt(2 kT dt L).
    noise_new (N, 3) is filled here with the draws of this step (counter-based)."""
    ny = P.shape[1]
    n = nx * ny
    drift, amp, noise_mode = integrator.drift, integrator.amp, integrator.noise_mode
    base = np.uint64(step) * np.uint64(3 * n)
    nold = noise_old.reshape(3 * n)
    nnew = noise_new.reshape(3 * n)
    for j in prange(ny):
        jd = j - 1 if j > 0 else ny - 1
        odd = j & 1
        if noise_mode != NOISE_NONE:
            K.normals_into(nnew, scratch[j], key, base, 3 * nx * j, 3 * nx * (j + 1))
        ro = nold[3 * nx * j:3 * nx * (j + 1)]
        rn = nnew[3 * nx * j:3 * nx * (j + 1)]
        for c in range(3):
            sc = scale if c < 2 else 1.0
            if noise_mode == NOISE_BAOAB:
                _update_row(P, FF, nx, c, j, jd, odd, drift[c], amp[c], sc, ro, rn,
                            NOISE_BAOAB)
            elif noise_mode == NOISE_EULER:
                _update_row(P, FF, nx, c, j, jd, odd, drift[c], amp[c], sc, ro, rn,
                            NOISE_EULER)
            else:
                _update_row(P, FF, nx, c, j, jd, odd, drift[c], amp[c], sc, ro, rn,
                            NOISE_NONE)


def accelerated_load_py(FF, nx, noise_mode, key, step, raw, scratch, buf):
    """Fourier-accelerated step, part 1 (mesh.precondition): the gathered forces and this
    step's normals R_{n+1} (drawn as `update_pass` draws them, into raw (N, 3)) into the
    preconditioner's buffer: buf[0] = F_x + i F_y, buf[1] = R_x + i R_y, buf[2] = F_z,
    buf[3] = R_z (zero noise rows at kT = 0)."""
    ny = FF.shape[2]
    n = nx * ny
    base = np.uint64(step) * np.uint64(3 * n)
    flat = raw.reshape(3 * n)
    for j in prange(ny):
        jd = j - 1 if j > 0 else ny - 1
        odd = j & 1
        if noise_mode != NOISE_NONE:
            K.normals_into(flat, scratch[j], key, base, 3 * nx * j, 3 * nx * (j + 1))
        for k in range(1, nx + 1):
            i = k - 1
            fx = K.vertex_force(FF, 0, j, jd, odd, k)
            fy = K.vertex_force(FF, 1, j, jd, odd, k)
            buf[0, j, i] = fx + 1j * fy
            buf[2, j, i] = K.vertex_force(FF, 2, j, jd, odd, k)
            if noise_mode != NOISE_NONE:
                v = 3 * (j * nx + i)
                buf[1, j, i] = flat[v] + 1j * flat[v + 1]
                buf[3, j, i] = flat[v + 2]
            else:
                buf[1, j, i] = 0.0
                buf[3, j, i] = 0.0


@njit(cache=True, inline="always", error_model="numpy")
def with_noise(x, amp, noise_old, noise_new, v, c, noise_mode):
    """x plus component c of vertex v's noise term: amp (R_n + R_{n+1}) (BAOAB limit),
    amp R_{n+1} (Euler), nothing (kT = 0)."""
    if noise_mode == NOISE_BAOAB:
        return x + amp[c] * (noise_old[v, c] + noise_new[v, c])
    if noise_mode == NOISE_EULER:
        return x + amp[c] * noise_new[v, c]
    return x


@njit(cache=True, inline="always", error_model="numpy")
def store_position(P, j, i, x, y, z, scale):
    """The new position of vertex (j, i): in-plane coordinates times the barostat's
    scale s'."""
    P[0, j, i + 1] = scale * x
    P[1, j, i + 1] = scale * y
    P[2, j, i + 1] = z


@njit(cache=True, inline="always", error_model="numpy")
def fill_row_ghosts(P, j, nx):
    for c in range(3):
        K.fill_ghosts(P[c, j], nx)


def accelerated_update_py(P, buf, nx, integrator, qnoise_old, qnoise_new, scale):
    """Fourier-accelerated step, part 2: buf holds P F and P^(1/2) R_{n+1} (after
    `LatticePreconditioner.apply`). x_{n+1} = s' [x_n + dt Gamma P F + amp (Q R_n +
    Q R_{n+1})] (BAOAB limit; Euler: amp Q R_{n+1}), Q = P^(1/2); Q R_{n+1} is kept in
    qnoise_new (N, 3) for the next step. integrator: the namedtuple or its `plain` tuple."""
    ny = P.shape[1]
    drift, amp, noise_mode = integrator  # (drift, amp, noise_mode), as in Integrator
    for j in prange(ny):
        for i in range(nx):
            v = j * nx + i
            d0 = buf[0, j, i].real
            d1 = buf[0, j, i].imag
            d2 = buf[2, j, i].real
            if noise_mode != NOISE_NONE:
                qnoise_new[v, 0] = buf[1, j, i].real
                qnoise_new[v, 1] = buf[1, j, i].imag
                qnoise_new[v, 2] = buf[3, j, i].real
            x = with_noise(P[0, j, i + 1] + drift[0] * d0, amp, qnoise_old, qnoise_new,
                           v, 0, noise_mode)
            y = with_noise(P[1, j, i + 1] + drift[1] * d1, amp, qnoise_old, qnoise_new,
                           v, 1, noise_mode)
            z = with_noise(P[2, j, i + 1] + drift[2] * d2, amp, qnoise_old, qnoise_new,
                           v, 2, noise_mode)
            store_position(P, j, i, x, y, z, scale)
        fill_row_ghosts(P, j, nx)


def exponential_update_py(P, buf, nx, integrator, noise_old, noise_new, scale):
    """Exponential in-plane step, last part (mesh.exponential): buf[0], buf[1] hold the
    in-plane increments G F and B R (real part x, imaginary y), buf[2] F_z; z follows the
    scheme (BAOAB limit amp (R_n + R_{n+1}), Euler amp R_{n+1}, with the raw normals of
    noise_old / noise_new). x_{n+1} = s' (x_n + G F + B R), z_{n+1} = z_n + dt D_f F_z +
    noise."""
    ny = P.shape[1]
    drift, amp, noise_mode = integrator
    for j in prange(ny):
        for i in range(nx):
            v = j * nx + i
            x = P[0, j, i + 1] + buf[0, j, i].real + buf[1, j, i].real
            y = P[1, j, i + 1] + buf[0, j, i].imag + buf[1, j, i].imag
            z = with_noise(P[2, j, i + 1] + drift[2] * buf[2, j, i].real, amp, noise_old,
                           noise_new, v, 2, noise_mode)
            store_position(P, j, i, x, y, z, scale)
        fill_row_ghosts(P, j, nx)


# Each pass compiled twice, as in mesh.kernels: parallel over rows and serial (bitwise
# the same results).
_opts = dict(cache=True, error_model="numpy")
update_pass = njit(parallel=True, **_opts)(update_pass_py)
update_pass_serial = njit(**_opts)(update_pass_py)
accelerated_load = njit(parallel=True, **_opts)(accelerated_load_py)
accelerated_load_serial = njit(**_opts)(accelerated_load_py)
accelerated_update = njit(parallel=True, **_opts)(accelerated_update_py)
accelerated_update_serial = njit(**_opts)(accelerated_update_py)
exponential_update = njit(parallel=True, **_opts)(exponential_update_py)
exponential_update_serial = njit(**_opts)(exponential_update_py)


@njit(cache=True, error_model="numpy")
def advance(n_steps, parallel, pos, P, nx, box0, box_scale, material, baro, integrator,
            noise, key, step, work):
    """n_steps steps of the scheme on pos (N, 3) (packed into P for the run): forces of
    the material in the box s box0, the barostat's factor, the update; returns
    (box_scale, step). noise (2, N, 3): R_n lives in noise[step % 2]. The bundles come
    as namedtuples or as `plain` tuples."""
    material, baro = K.Material(*material), K.Barostat(*baro)
    integrator, work = Integrator(*integrator), K.Workspace(*work)
    K.pack_positions(pos, nx, P)
    for _ in range(n_steps):
        lx = box0[0] * box_scale
        ly = box0[1] * box_scale
        K.forces_pass(parallel, P, nx, lx, ly, material, work)
        scale = K.barostat_factor(baro, work.VIR, box_scale, work.pressure)
        old = noise[step % 2]
        new = noise[(step + 1) % 2]
        if parallel:
            update_pass(P, work.FF, nx, integrator, old, new, key, step, scale,
                        work.uniforms)
        else:
            update_pass_serial(P, work.FF, nx, integrator, old, new, key, step, scale,
                               work.uniforms)
        box_scale *= scale
        step += 1
    K.unpack_positions(P, nx, pos)
    return box_scale, step


@njit(cache=True, error_model="numpy")
def accelerated_forces(parallel, P, nx, box0, box_scale, material, baro, noise_mode, key,
                       step, work, raw, buf):
    """One accelerated step up to the transform: forces at the current positions P, the
    Berendsen factor (returned, as in `advance`), forces and fresh normals into buf
    (bundles: namedtuples or `plain` tuples)."""
    material, baro, work = K.Material(*material), K.Barostat(*baro), K.Workspace(*work)
    lx = box0[0] * box_scale
    ly = box0[1] * box_scale
    K.forces_pass(parallel, P, nx, lx, ly, material, work)
    scale = K.barostat_factor(baro, work.VIR, box_scale, work.pressure)
    if parallel:
        accelerated_load(work.FF, nx, noise_mode, key, step, raw, work.uniforms, buf)
    else:
        accelerated_load_serial(work.FF, nx, noise_mode, key, step, raw, work.uniforms, buf)
    return scale
