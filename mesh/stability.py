"""The time-step stability of the mesh: its exact linear dt limits and the checks that
hold a run to them, and the measured limits of the nonlinear sheet.

The exact linear limit comes from the lattice's harmonic symbols H(q) (mesh.probe: the
force constants of a static 8 x 8 sheet at T = 0): the explicit step x <- x + dt Gamma F
is stable about the flat sheet iff |1 - dt Gamma lambda| < 1 for every eigenvalue lambda
of H(q) (docs/mesh.md, 'Time step stability'). `check_linear_dt` refuses a scene above
it (exit 2) before a run builds its solver (the mesh's `check_run`, mesh.method).
`python -m mesh.stability` prints the measured limits of the nonlinear sheet.
"""
from __future__ import annotations

import numpy as np

from oddmem.scene import Scene, SceneError

from .exponential import exponential_dt_limit
from .lattice import ROW_HEIGHT
from .precondition import accelerated_dt_limit, factors_of_scene, lattice_symbols
from .probe import force_constants, static_solver, symbols
from .solver import MeshSolver


def dt_limit_from_force_constants(offsets, phi, nx, ny, D, D_f):
    """Largest dt for which x <- x + dt Gamma F is linearly stable about the flat sheet:
    |1 - dt Gamma lambda| < 1 for every eigenvalue lambda of H(q) on every wavevector of
    an nx x ny lattice, i.e. dt < 2 Re(lambda) / (Gamma |lambda|^2); 0 if some mode has
    Re(lambda) <= 0 (the discrete sheet is unstable at any dt)."""
    qx = 2 * np.pi * np.fft.fftfreq(nx, d=1.0)
    qy = 2 * np.pi * np.fft.fftfreq(ny, d=ROW_HEIGHT)
    QX, QY = np.meshgrid(qx, qy)
    nonzero = (QX != 0) | (QY != 0)
    H = symbols(offsets, phi, QX[nonzero], QY[nonzero])
    lam = np.linalg.eigvals(H[:, :2, :2])
    flex = H[:, 2, 2].real
    if lam.real.min() <= 0 or flex.min() <= 0:
        return 0.0
    return min(np.min(2 * lam.real / (D * np.abs(lam) ** 2)), np.min(2.0 / (D_f * flex)))


def linear_dt_limit(sheet, n_cells=None):
    """dt_limit_from_force_constants for a sheet at T = 0 (mesh.sheet, >= 8 x 8) on its
    own lattice, or on an n_cells x n_cells one."""
    nz = sheet.scene.noise
    nx, ny = (n_cells, n_cells) if n_cells else (sheet.lat.nx, sheet.lat.ny)
    return dt_limit_from_force_constants(*force_constants(sheet), nx, ny, nz.D, nz.D_f)


def linear_dt_limit_of_scene(scene):
    """The linear dt limit of a scene's lattice, moduli and mobilities: force constants
    from an 8 x 8 probe sheet at T = 0, symbols on the scene's own wavevectors."""
    probe = static_solver(scene, n=(8, 8))
    nx, ny = scene.domain.n
    return dt_limit_from_force_constants(*force_constants(probe), nx, ny, scene.noise.D,
                                         scene.noise.D_f)


def check_linear_dt(scene):
    """Refuse (SceneError, exit 2) a scene whose dt exceeds the lattice's exact linear
    stability limit (`linear_dt_limit_of_scene`), or whose lattice is linearly unstable:
    above the limit the zone-boundary modes grow until the dihedral springs saturate, a
    corrupted state that no blow-up check can tell from a hot sheet. Called by
    `oddmem.solvers.validate` before a run builds its solver."""
    limit = linear_dt_limit_of_scene(scene)
    if limit == 0.0:
        raise SceneError("[model]", "the discrete sheet has a linearly unstable mode "
                         "at these moduli (an eigenvalue of the lattice's dynamical "
                         "matrix with Re <= 0), although the continuum is stable")
    if scene.mesh.inplane == "exponential":
        check_exponential_dt(scene)
        return
    if scene.run.dt > limit:
        raise SceneError("[run] dt", f"{scene.run.dt:g} exceeds the mesh's linear stability "
                         f"limit {limit:.4g} for these moduli and mobilities "
                         "(docs/mesh.md, 'Time step stability')")
    if scene.acceleration is not None:
        check_accelerated_dt(scene)


def check_accelerated_dt(scene):
    """With [acceleration]: dt against the accelerated step's exact linear limit, with the
    bare factors (reference "bare") or with a = 1 (reference "measured", whose factors
    start at 1 and stay bounded by the bare ones; mesh.precondition)."""
    nz = scene.noise
    H = lattice_symbols(scene)
    one = np.ones(H.shape[:2])
    a_u, a_f = (one, one) if scene.acceleration.reference == "measured" else \
        factors_of_scene(scene, H)
    limit = accelerated_dt_limit(H, a_u, a_f, nz.D, nz.D_f)
    if scene.run.dt > limit:
        raise SceneError("[run] dt", f"{scene.run.dt:g} exceeds the mesh's linear "
                         f"stability limit {limit:.4g} with [acceleration] for these"
                         " moduli and mobilities (docs/mesh.md, 'Time step "
                         "stability'; a smaller [acceleration] max_factor raises it)")


def step_linear_dt_limit(scene):
    """The exact linear dt limit of the scene's own step: the explicit one
    (`linear_dt_limit_of_scene`) or, with [mesh] inplane = "exponential", the flexural
    one (the in-plane linear part is exact)."""
    if scene.mesh.inplane == "exponential":
        return exponential_dt_limit(lattice_symbols(scene), scene.noise.D_f)
    return linear_dt_limit_of_scene(scene)


def check_exponential_dt(scene):
    """[mesh] inplane = "exponential": the in-plane linear part is exact, so dt is held
    only against the explicit flexural limit (mesh.exponential.exponential_dt_limit)."""
    limit = step_linear_dt_limit(scene)
    if scene.run.dt > limit:
        raise SceneError("[run] dt", f"{scene.run.dt:g} exceeds the mesh's flexural linear "
                         f"stability limit {limit:.4g} ([mesh] inplane = 'exponential'; "
                         "docs/mesh.md, 'Time step stability')")


def survives(scene, time, check_every=200):
    """True if a run over simulated `time` passes MeshSolver.check() throughout."""
    s = MeshSolver(scene)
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
    """python -m mesh.stability: the measured dt stability limit against moduli and kT."""
    base = Scene.from_toml("""
[model]
lam = 1.0
mu = 1.0
kappa = 1.0
[noise]
kT = 0.0
[domain]
n = [12, 12]
[run]
method = "mesh"
dt = 1e-3
steps = 1
seed = 3
""")
    print("| lam | mu | K_odd | A_odd | C2 | kT/kappa | linear limit | measured limit "
          "(12x12, t = 200) |")
    print("|---|---|---|---|---|---|---|---|")
    for lam, mu, K, A, C2 in ((20.0, 20.0, 0.0, 0.0, 0.0), (20.0, 20.0, 10.0, 0.0, 1.0),
                              (20.0, 20.0, 0.0, 10.0, 1.0), (2.0, 2.0, 0.0, 0.0, 0.0)):
        sheet = base.replace({"model.lam": lam, "model.mu": mu, "model.K_odd": K,
                              "model.A_odd": A, "mesh.C2": C2})
        lin = linear_dt_limit(MeshSolver(sheet))
        for kT in (0.01, 0.1, 0.5, 1.0, 2.0):
            ok, fail = measured_dt_limit(
                lambda dt, sheet=sheet, kT=kT: sheet.replace({"noise.kT": kT, "run.dt": dt}),
                1.2 * lin)
            print(f"| {lam:g} | {mu:g} | {K:g} | {A:g} | {C2:g} | {kT:g} | {lin:.4g} | "
                  f"{ok:.4g} (fails at {fail:.4g}) |", flush=True)


if __name__ == "__main__":
    _dt_table()
