"""The mesh's closed-form linear dt limit and its pre-run warning (`oddmem run` prints
one line to stderr; docs/validation/dt_warning.md), and its advice on [acceleration].
The exact limits of the lattice, which a run is held to, are in mesh.stability.

mesh: the exact linear limit of the lattice about the flat sheet
    dt < min(1 / (12 sqrt3 D_f kappa), sqrt3 / (4 D (lam + 8 C2 + 2 mu)))
    (docs/mesh.md; the solver itself refuses a dt above the probe's exact value with
    exit 2). Finite temperature lowers it to 0.7-0.99x (docs/mesh.md). Hot, soft or
    odd-held sheets degenerate or fold at any dt: the predictor is the harmonic in-plane
    strain `mesh_strain_number` (docs/validation/dt_warning.md).
"""
from __future__ import annotations

import math

from oddmem.acceleration import odd_moduli_warning
from oddmem.linear import inplane_covariance

MESH_STRAIN_LIMIT = 0.1          # harmonic mean |grad u|^2 of the sheet: see below
MESH_SAFE_FRACTION = 0.7         # of the linear limit, at finite temperature


def mesh_linear_dt_limit(scene):
    """Closed-form linear limit of the lattice (bending and in-plane branches; the
    bending branch alone with [mesh] inplane = "exponential", whose in-plane linear part
    is exact: mesh.exponential)."""
    m, n = scene.model, scene.noise
    bending = 1.0 / (12.0 * math.sqrt(3.0) * n.D_f * m.kappa)
    if scene.mesh.inplane == "exponential":
        return bending
    longitudinal = scene.lam_continuum + 2.0 * m.mu
    if not longitudinal > 0:   # odd-stabilized auxetic sheet: formula not applicable
        return bending
    return min(bending, math.sqrt(3.0) / (4.0 * n.D * longitudinal))


def mesh_strain_number(scene):
    """Harmonic mean |grad u|^2 over the sheet's sites: sum over its wavevectors of
    q^2 tr S(q), S the continuum Lyapunov covariance with lam + 8 C2 (odd moduli and
    L != D included). q^2 S(q) does not depend on |q| (nor on its direction), so the sum
    is (N - 1) tr S(q = (1, 0)), with no grid allocated."""
    m, nz = scene.model, scene.noise
    (lx, ly), (nx, ny) = scene.box_lengths, scene.domain.n
    S = inplane_covariance(1.0, 0.0, scene.lam_continuum, m.mu, m.K_odd, m.A_odd, nz.kT,
                           nz.D, scene.L, lx * ly)
    return float((nx * ny - 1) * (S[0, 0] + S[1, 1]))


def mesh_dt_warning(scene):
    lin = mesh_linear_dt_limit(scene)
    dt = scene.run.dt
    if dt > lin:
        return (f"warning: [run] dt = {dt:g} exceeds the mesh's linear stability limit "
                f"~{lin:.3g} (docs/mesh.md): the mesh refuses a dt above its exact limit "
                "(exit 2)")
    if scene.noise.kT <= 0:
        return None
    strain = mesh_strain_number(scene)
    if strain >= MESH_STRAIN_LIMIT:
        box = ("with [barostat] every measured run with it >= 0.15 degenerated or folded "
               "at every dt tried; expect exit 3" if scene.barostat is not None else
               "fixed boxes survived up to 0.38 at dt <= 0.16 dt_lin, barostat runs "
               "folded from 0.15 at every dt tried; it may end with exit 3")
        return (f"warning: the sheet's harmonic in-plane strain, mean |grad u|^2 = "
                f"{strain:.3g}, is >= {MESH_STRAIN_LIMIT:g} (hot or soft, or held up by odd "
                f"moduli; docs/validation/dt_warning.md): {box}")
    if dt > MESH_SAFE_FRACTION * lin:
        return (f"warning: [run] dt = {dt:g} is {dt / lin:.2g}x the mesh's linear limit "
                f"{lin:.3g}: at finite temperature the limit is lower (docs/mesh.md: "
                "0.7-0.99x); it may blow up (exit 3): at 0.9x 4 of 6 measured runs did "
                "within 5.2 time units, at 0.3x and 0.6x none of 12 in 200 "
                "(docs/validation/dt_warning.md)")
    return None




# --- [acceleration] (oddmem.acceleration.run_notes; docs/validation/acceleration_mesh.md)
# mesh, kappa/kT = 1, lam = mu = 20, C2 = 1, odd modulus 10, 16x16 and 32x32
# (docs/validation/acceleration_mesh.md)
ODD_FINDING = ("measured on the mesh at kappa/kT = 1, lam = mu = 20, C2 = 1, 16x16 and "
               "32x32: C_ff and the diagonal C_uu agree within 5-10 %, but the "
               "accelerated C_u1u2 is 10-30 % smaller with K_odd = 10 and about half "
               "with A_odd = 10 (32x32: chi^2 161/55); use plain dynamics for odd production runs")
# mesh, kappa/kT = 1: "measured" factors at 0.41-0.5 of the accelerated linear dt limit
# blew up at 32x32 and 36x36, at 72x72 even at 0.2 unless max_factor <= 1e4
ACCELERATED_SAFE_FRACTION = 0.2
MESH_LARGE_SHEET_CAP = 1e4


def acceleration_notes(scene):
    """The mesh's measured advice for a scene with [acceleration]."""
    return (odd_moduli_warning(scene, ODD_FINDING + " (docs/validation/acceleration_mesh.md)")
            + mesh_notes(scene))


def mesh_notes(scene):
    """The mesh's measured stability advice for accelerated runs at kT/kappa >= 0.1."""
    if scene.noise.kT / scene.model.kappa < 0.1:
        return []
    cap = scene.acceleration.max_factor
    large = max(scene.domain.n) >= 64 and (cap is None or cap > MESH_LARGE_SHEET_CAP)
    return [f"note: with [acceleration] at kappa/kT = 1 the mesh blew up above "
            f"{ACCELERATED_SAFE_FRACTION:g} of the accelerated linear dt limit on "
            "32x32-72x72 sheets" + (f", and on 72x72 without max_factor <= {MESH_LARGE_SHEET_CAP:g}"
                        if large else "")
            + " (docs/validation/acceleration_mesh.md)"]
