"""Linear-response probes of the discrete sheet: its exact harmonic symbols.

Plane-wave displacements of the flat reference sheet (T = 0, s = 1) and the kernel forces
they produce give the lattice's dynamical matrix M_lat(q) (in-plane, per unit area, so it
tends to the continuum M(q) = q_i C_ijkl q_k with lam + 8 C2) and its flexural symbol
S(q) (per vertex; kappa_lat(q) = S(q) / (a0 q^4) -> kappa with a0 = sqrt 3 / 2).
"""
from __future__ import annotations

import numpy as np

from .lattice import ROW_HEIGHT

AREA_PER_VERTEX = ROW_HEIGHT


def _projected_response(solver, q, component, amplitude):
    ref = solver.lat.ref
    phase = ref[:, :2] @ np.asarray(q, float)
    out = np.zeros((3, 2))  # rows: force components; cols: (Re, Im) of -H(q)
    pos = ref.copy()
    pos[:, component] += amplitude * np.cos(phase)
    force = solver.forces(pos)
    c, s = np.cos(phase), np.sin(phase)
    # cos and sin waves are orthogonal on the lattice; sum cos^2 = N/2 except where 2q is
    # a reciprocal vector (zone boundary), hence the explicit norms
    out[:, 0] = -(force * c[:, None]).sum(0) / (amplitude * (c @ c))
    if s @ s > 1e-9 * len(s):
        out[:, 1] = (force * s[:, None]).sum(0) / (amplitude * (s @ s))
    return out


def inplane_matrix(solver, q, amplitude=1e-6):
    """M_lat(q) (2, 2) complex: force density -a0^-1 H(q) u for u = e^{i q r}."""
    M = np.zeros((2, 2), complex)
    for l in range(2):
        r = _projected_response(solver, q, l, amplitude)
        M[:, l] = (r[:2, 0] + 1j * r[:2, 1]) / AREA_PER_VERTEX
    return M


def flexural_symbol(solver, q, amplitude=1e-4):
    """S(q) per vertex: E = (N/2) sum_q S(q) |f_q|^2 for the dihedral springs."""
    r = _projected_response(solver, q, 2, amplitude)
    return r[2, 0]


def lattice_wavevectors(n_cells=12):
    """All wavevectors of an n_cells x n_cells sheet (covers the Brillouin zone, K incl.)."""
    qx = 2 * np.pi * np.fft.fftfreq(n_cells, d=1.0)
    qy = 2 * np.pi * np.fft.fftfreq(n_cells, d=ROW_HEIGHT)
    return [(a, b) for a in qx for b in qy if a or b]


def linear_dt_limit(solver, n_cells=12):
    """Largest dt for which x <- x + dt Gamma F is linearly stable about the flat sheet:
    |1 - dt Gamma lambda| < 1 for every eigenvalue lambda of H(q) (in-plane, times D) and
    S(q) (flexural, times D_f), i.e. dt < 2 Re(lambda) / (Gamma |lambda|^2).
    solver must be built on an n_cells x n_cells lattice at T = 0."""
    nz = solver.scene.noise
    best = np.inf
    for q in lattice_wavevectors(n_cells):
        lam = np.linalg.eigvals(AREA_PER_VERTEX * inplane_matrix(solver, q))
        best = min(best, np.min(2 * lam.real / (nz.D * np.abs(lam) ** 2)))
        s = flexural_symbol(solver, q)
        best = min(best, 2.0 / (nz.D_f * s))
    return best


def survives(scene, steps, check_every=200):
    """True if a run of `steps` steps passes MeshSolver.check() throughout."""
    from .solver import MeshSolver
    s = MeshSolver(scene)
    for _ in range(steps // check_every):
        s.advance(check_every)
        if s.check():
            return False
    return True


def measured_dt_limit(make_scene, dt_hi, steps=20000, rel_tol=0.03):
    """Largest dt (bisection, relative tolerance rel_tol) at which make_scene(dt) survives
    `steps` steps; dt_hi must fail. Returns (dt_ok, dt_fail)."""
    lo, hi = 0.0, dt_hi
    while survives(make_scene(hi), steps):
        lo, hi = hi, 2 * hi
    lo = lo or hi / 64
    while not survives(make_scene(lo), steps):
        hi, lo = lo, lo / 2
    while hi - lo > rel_tol * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if survives(make_scene(mid), steps) else (lo, mid)
    return lo, hi


def _dt_table():
    """python -m mesh.probe: the measured dt stability limit against moduli and kT."""
    from oddmem.scene import parse_scene
    text = """
[model]
lam = {lam}
mu = {mu}
kappa = 1.0
K_odd = {K}
[noise]
kT = {kT}
[domain]
n = [12, 12]
[run]
method = "mesh"
dt = {dt}
steps = 1
seed = 3
[mesh]
C2 = {C2}
"""
    print("| lam | mu | K_odd | C2 | kT/kappa | linear limit | measured limit (12x12, 2e4 steps) |")
    print("|---|---|---|---|---|---|---|")
    for lam, mu, K, C2 in ((1.0, 1.0, 0.0, 0.0), (1.0, 1.0, 0.8, 0.25), (20.0, 20.0, 0.0, 0.0)):
        kw = dict(lam=lam, mu=mu, K=K, C2=C2)
        from .solver import MeshSolver
        lin = linear_dt_limit(MeshSolver(parse_scene(text.format(kT=0.0, dt=1.0, **kw))))
        for kT in (0.01, 0.1, 0.5, 1.0, 2.0):
            ok, fail = measured_dt_limit(
                lambda dt: parse_scene(text.format(kT=kT, dt=dt, **kw)), 1.2 * lin)
            print(f"| {lam:g} | {mu:g} | {K:g} | {C2:g} | {kT:g} | {lin:.4g} | "
                  f"{ok:.4g} (fails at {fail:.4g}) |", flush=True)


if __name__ == "__main__":
    _dt_table()
