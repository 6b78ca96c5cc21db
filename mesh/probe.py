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


def linear_dt_limit_of_scene(scene, n_cells=12):
    """linear_dt_limit for a scene's moduli and mobilities (T = 0 probe sheet)."""
    from oddmem.scene import build_scene

    from .solver import MeshSolver
    data = scene.to_dict()
    data["domain"]["n"] = [n_cells, n_cells]
    data["noise"]["kT"] = 0.0
    data.pop("barostat", None)
    return linear_dt_limit(MeshSolver(build_scene(data), validate_dt=False), n_cells)


def survives(scene, time, check_every=200):
    """True if a run over simulated `time` passes MeshSolver.check() throughout."""
    from .solver import MeshSolver
    s = MeshSolver(scene, validate_dt=False)
    steps = int(np.ceil(time / scene.run.dt))
    for _ in range(max(1, steps // check_every)):
        s.advance(check_every)
        if s.check():
            return False
    return True


def measured_dt_limit(make_scene, dt_hi, time=200.0, rel_tol=0.03):
    """Largest dt (bisection to rel_tol) at which make_scene(dt) survives a run of
    simulated `time` (fixed physical time, so a smaller dt is never "safer" merely by
    simulating less). Returns (dt_ok, dt_fail); dt_ok = 0 if even dt_hi / 64 fails."""
    lo, hi = 0.0, dt_hi
    while survives(make_scene(hi), time):
        lo, hi = hi, 2 * hi
    floor = dt_hi / 64
    if lo == 0.0:
        lo = hi / 2
        while not survives(make_scene(lo), time):
            hi, lo = lo, lo / 2
            if lo < floor:
                return 0.0, hi
    while hi - lo > rel_tol * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if survives(make_scene(mid), time) else (lo, mid)
    return lo, hi


def _dt_table():
    """python -m mesh.probe: the measured dt stability limit against moduli and kT."""
    from oddmem.scene import parse_scene

    from .solver import MeshSolver
    text = """
[model]
lam = {lam}
mu = {mu}
kappa = 1.0
K_odd = {K}
A_odd = {A}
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
    print("| lam | mu | K_odd | A_odd | C2 | kT/kappa | linear limit | measured limit "
          "(12x12, t = 200) |")
    print("|---|---|---|---|---|---|---|---|")
    for lam, mu, K, A, C2 in ((20.0, 20.0, 0.0, 0.0, 0.0), (20.0, 20.0, 10.0, 0.0, 1.0),
                              (20.0, 20.0, 0.0, 10.0, 1.0), (2.0, 2.0, 0.0, 0.0, 0.0)):
        kw = dict(lam=lam, mu=mu, K=K, A=A, C2=C2)
        lin = linear_dt_limit(MeshSolver(parse_scene(text.format(kT=0.0, dt=1e-3, **kw)),
                                         validate_dt=False))
        for kT in (0.01, 0.1, 0.5, 1.0, 2.0):
            ok, fail = measured_dt_limit(
                lambda dt: parse_scene(text.format(kT=kT, dt=dt, **kw)), 1.2 * lin)
            print(f"| {lam:g} | {mu:g} | {K:g} | {A:g} | {C2:g} | {kT:g} | {lin:.4g} | "
                  f"{ok:.4g} (fails at {fail:.4g}) |", flush=True)


if __name__ == "__main__":
    _dt_table()
