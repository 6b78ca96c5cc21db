"""Why spectral and mesh runs of the anharmonic agreement scene differ, and by how much.

    python benchmarks/agreement_anharmonic.py [--time T] [--workers W] [--only NAME ...]

Scene of the slow agreement test (tests/compare/test_agreement.py): 16 x 16, kappa = 1,
zero pressure (barostat tau = 10), seed 3, T time units (default 4000) after 200 of
equilibration. Each row is one run; the table gives the measured spectrum over its exact
harmonic value at q = 2 pi/16 and 4 pi/16 along (q, 0): for spectral runs the continuum
value, for mesh runs the lattice value (mesh.probe symbols), so that a ratio above 1
is anharmonic softening, below 1 stiffening (kappa^R / kappa = 1 / ratio for C_ff).
Errors: block standard errors with the integrated autocorrelation time (compare.measure).

Rows vary one thing at a time (the "weak" rows run 25 T at g = kT Y / kappa^2 = 1.07,
where compare.theory.one_loop_kappa_shift, printed below the table, applies): the
spectral time step, the spectral box (square or the mesh's 16 x 8 sqrt(3)), the spectral UV cut-off (8^2 and 12^2 grids in the same box),
the mesh time step, a mesh with frozen bending (kappa = 1000, D_f = 0.001: in-plane
nonlinearity alone), and a second scene with the same kT Y / kappa^2 at half kT/kappa
(kT = 0.1, lam = mu = 20), where FvK statics are identical (f -> f sqrt(kT/kappa)) and
only the mesh's beyond-FvK terms change. The "weak" rows also repeat the mesh at half and a
quarter of kT/kappa with kT Y / kappa^2 fixed (the same FvK statics, beyond-FvK terms
halved and quartered), and a second table gives, for the weak rows, delta kappa / kappa =
1/ratio - 1 at the modes (1,0), (0,1), (1,1), (2,0), (3,0) next to the first order of the
continuum (compare.theory.one_loop_kappa_shift) and of the lattice (mesh.first_order).
Results: docs/validation/tradeoff.md section 1.
"""
import argparse
import math
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from compare.lattice import LatticeSymbols

SCENE_KEYS = dict(lam="model.lam", mu="model.mu", kappa="model.kappa", kT="noise.kT",
                  D_f="noise.D_f", slaved_phonons="spectral.slaved_phonons")


def scene_of(method, dt, n, ly, kappa, D_f, tau, steps, equil, every, block, **physics):
    """The base scene (seed 3, barostat, box 16 x ly) with the run layout and `physics`
    (lam, mu, kT, slaved_phonons) set; spectral runs start from the harmonic state."""
    from oddmem.scene import Scene
    base = Scene.from_toml("""
[model]
lam = 1.0
mu = 1.0
kappa = 1.0
[noise]
kT = 1.0
[domain]
n = [16, 16]
[run]
dt = 0.01
steps = 1
seed = 3
[barostat]
tau = 10.0
""")
    return base.replace({
        "run.method": method, "run.dt": dt, "domain.n": [n, n], "domain.length": [16.0, ly],
        "model.kappa": kappa, "noise.D_f": D_f, "barostat.tau": tau, "run.steps": steps,
        "run.equilibrate": equil, "run.sample_every": every, "run.block_samples": block,
        **({"run.initial": "harmonic"} if method == "spectral" else {}),
        **{SCENE_KEYS[k]: v for k, v in physics.items()}})


SQUARE, MESH_BOX = 16.0, 8 * math.sqrt(3)
SCENE_1 = dict(kT=0.2, lam=10.0, mu=10.0)
SCENE_2 = dict(kT=0.1, lam=20.0, mu=20.0)
WEAK = dict(kT=0.1, lam=4.0, mu=4.0)   # g = kT Y / kappa^2 = 1.07: first order applies
WEAK_HALF = dict(kT=0.05, lam=8.0, mu=8.0)  # same g, half kT/kappa, a quarter of kT/mu
WEAK_QUARTER = dict(kT=0.025, lam=16.0, mu=16.0)
WEAK_NOT_SLAVED = dict(WEAK, slaved_phonons=False)  # before the fix
ROWS = {  # name: (method, dt, n, box L_y, scene, kappa, D_f, barostat tau, time factor)
    "spectral dt=0.02": ("spectral", 0.02, 16, SQUARE, SCENE_1, 1.0, 1.0, 10.0, 1),
    "spectral dt=0.005": ("spectral", 0.005, 16, SQUARE, SCENE_1, 1.0, 1.0, 10.0, 1),
    "spectral dt=0.0025": ("spectral", 0.0025, 16, SQUARE, SCENE_1, 1.0, 1.0, 10.0, 1),
    "spectral dt=0.0025 mesh box": ("spectral", 0.0025, 16, MESH_BOX, SCENE_1, 1.0, 1.0,
                                    10.0, 1),
    "spectral 8^2 (q_max pi/2) dt=0.04": ("spectral", 0.04, 8, SQUARE, SCENE_1, 1.0, 1.0,
                                          10.0, 1),
    "spectral 12^2 dt=0.0079": ("spectral", 0.0079, 12, SQUARE, SCENE_1, 1.0, 1.0, 10.0, 1),
    "mesh dt=0.005": ("mesh", 0.005, 16, MESH_BOX, SCENE_1, 1.0, 1.0, 10.0, 1),
    "mesh dt=0.0025": ("mesh", 0.0025, 16, MESH_BOX, SCENE_1, 1.0, 1.0, 10.0, 1),
    "mesh frozen bending dt=0.005": ("mesh", 0.005, 16, MESH_BOX, SCENE_1, 1000.0, 0.001,
                                     10.0, 1),
    "scene 2: spectral dt=0.0025 mesh box": ("spectral", 0.0025, 16, MESH_BOX, SCENE_2,
                                             1.0, 1.0, 10.0, 1),
    "scene 2: mesh dt=0.005": ("mesh", 0.005, 16, MESH_BOX, SCENE_2, 1.0, 1.0, 10.0, 1),
    "weak: spectral 8^2 mesh box dt=0.04 tau=0.001": ("spectral", 0.04, 8, MESH_BOX, WEAK,
                                                      1.0, 1.0, 0.001, 25),
    "weak: spectral 8^2 mesh box dt=0.04": ("spectral", 0.04, 8, MESH_BOX, WEAK, 1.0, 1.0,
                                            10.0, 25),
    "weak: mesh dt=0.02": ("mesh", 0.02, 16, MESH_BOX, WEAK, 1.0, 1.0, 10.0, 25),
    "weak: mesh kT/kappa 0.05 dt=0.01": ("mesh", 0.01, 16, MESH_BOX, WEAK_HALF, 1.0, 1.0,
                                         10.0, 15),
    "weak: mesh kT/kappa 0.025 dt=0.005": ("mesh", 0.005, 16, MESH_BOX, WEAK_QUARTER, 1.0,
                                           1.0, 10.0, 15),
    "weak: spectral 16^2 mesh box dt=0.005 tau=0.001": ("spectral", 0.005, 16, MESH_BOX,
                                                        WEAK, 1.0, 1.0, 0.001, 8),
    "weak: spectral 16^2 not slaved dt=0.005 tau=0.001": ("spectral", 0.005, 16, MESH_BOX,
                                                          WEAK_NOT_SLAVED, 1.0, 1.0, 0.001,
                                                          8),
}
WEAK_MODES = ((1, 0), (0, 1), (1, 1), (2, 0), (3, 0))  # (i, j): q = (2 pi i/16, 2 pi j/L_y)


def run_row(name, total_time, workdir):
    from oddmem.solvers import build as make_solver
    from oddmem.driver import run
    method, dt, n, ly, sc, kappa, D_f, tau, factor = ROWS[name]
    total_time *= factor
    every = max(1, int(round(1.0 / dt)))
    block = max(1, int(total_time / (every * dt)) // 50)
    scene = scene_of(method, dt, n, ly, kappa, D_f, tau, steps=block * 50 * every,
                     equil=int(200 / dt), every=every, block=block, **sc)
    path = os.path.join(workdir, f"row{list(ROWS).index(name)}.h5")
    t0 = time.process_time()
    run(make_solver(scene), scene, path, progress=False)
    return name, path, time.process_time() - t0


def harmonic_ratios(path):
    """(value, error) of measured / exact harmonic for ff(q1), ff(q2), u1u1(q1), u2u2(q1)."""
    from compare import agreement as ag, measure
    r = measure.load(path)
    m = r.moduli
    sp, X = ag._points_of_run(r, "axis")
    lattice = LatticeSymbols(r.scene, m) if r.method == "mesh" else None
    out = []
    for key, i, harm, col in (("ff", 0, m.kT / m.kappa, 0), ("ff", 1, m.kT / m.kappa, 0),
                              ("u1u1", 0, m.kT / (m.lam + 2 * m.mu), 1),
                              ("u2u2", 0, m.kT / m.mu, 3)):
        mean, se, _ = measure.mean_and_error(X[key])
        delta = 0.0 if lattice is None else lattice.frame(sp.q[i], 0.0)[col]
        ref = harm * (1 + delta)
        out.append((mean[i] / ref, se[i] / ref))
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--time", type=float, default=4000.0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--only", nargs="*", default=list(ROWS))
    a = p.parse_args()
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(a.workers) as pool:
        done = list(pool.map(run_row, a.only, [a.time] * len(a.only), [tmp] * len(a.only)))
        print(f"{a.time:g} time units per run; ratio = measured / exact harmonic "
              "(continuum for spectral, lattice for mesh)")
        print("| run | CPU s | C_ff q=0.39 | C_ff q=0.79 | C_u1u1 q=0.39 | C_u2u2 q=0.39 |")
        print("|---|---:|---:|---:|---:|---:|")
        for name, path, cpu in done:
            cells = " | ".join(f"{v:.3f} ± {e:.3f}" for v, e in harmonic_ratios(path))
            print(f"| {name} | {cpu:.0f} | {cells} |", flush=True)
        print_first_order_prediction()
        weak = [(name, path) for name, path, _ in done if name.startswith("weak")]
        if weak:
            print_weak_modes(weak)


def mode_ratios(path, modes=WEAK_MODES):
    """(value, error) of C_ff / exact harmonic at modes (i, j) and their sign partners,
    block standard errors (50 blocks of >= 25 relaxation times at these q)."""
    import h5py
    import numpy as np
    from mesh.probe import flexural_symbol, static_solver
    from oddmem.scene import parse_scene
    with h5py.File(path, "r") as f:
        scene = parse_scene(f.attrs["scene"])
        qx, qy, blocks = f["spectra/qx"][...], f["spectra/qy"][...], f["spectra/blocks/ff"][...]
        area = f["spectra"].attrs["area"]
    lattice = static_solver(scene) if scene.run.method == "mesh" else None
    out = []
    for i, j in modes:
        partners = {(j, i), (-j % len(qy), -i % len(qx)), (j, -i % len(qx)), (-j % len(qy), i)}
        b = np.mean([blocks[:, a, c] for a, c in partners], 0)
        q = (qx[i], qy[j])
        harmonic = (scene.noise.kT / (area * scene.model.kappa * (q[0] ** 2 + q[1] ** 2) ** 2)
                    if lattice is None
                    else scene.noise.kT / (len(qx) * len(qy) * flexural_symbol(lattice, q)))
        r = b / harmonic
        out.append((r.mean(), r.std(ddof=1) / np.sqrt(len(r))))
    return out


def print_weak_modes(weak):
    """delta kappa / kappa = 1/ratio - 1 per mode, with both first orders."""
    import numpy as np
    from compare.theory import one_loop_kappa_shift
    from mesh.first_order import first_order_kappa_shift
    kx = 2 * np.pi * np.fft.fftfreq(16, 1.0)
    ky = 2 * np.pi * np.fft.fftfreq(16, MESH_BOX / 16)
    scene = scene_of("mesh", 0.02, 16, MESH_BOX, kappa=1.0, D_f=1.0, tau=10.0, steps=1,
                     equil=0, every=1, block=1, **WEAK)
    heads = [f"({i},{j}) q={math.hypot(kx[i], ky[j]):.3f}" for i, j in WEAK_MODES]
    print("\nweak coupling, delta kappa / kappa = 1/ratio - 1 (g = 1.07 in every row)")
    print("| run | " + " | ".join(heads) + " |")
    print("|---|" + "---:|" * len(heads))
    first = {"first order, continuum (16^2 spectral modes)": [
        one_loop_kappa_shift((kx[i], ky[j]), kx, ky, SQUARE * MESH_BOX, WEAK["kT"], 1.0,
                             WEAK["lam"], WEAK["mu"])["total"] for i, j in WEAK_MODES],
        "first order, lattice (mesh.first_order)": [
            first_order_kappa_shift(scene, (kx[i], ky[j]))["total"] for i, j in WEAK_MODES]}
    for name, values in first.items():
        print(f"| {name} | " + " | ".join(f"{v:.3f}" for v in values) + " |")
    for name, path in weak:
        cells = [f"{1 / v - 1:.3f} ± {e / v ** 2:.3f}" for v, e in mode_ratios(path)]
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


def print_first_order_prediction():
    """compare.theory.one_loop_kappa_shift for the weak-coupling rows' C_ff(q_min)."""
    import numpy as np
    from compare.theory import one_loop_kappa_shift
    for n in (8, 16):
        kx = 2 * np.pi * np.fft.fftfreq(n, SQUARE / n)
        ky = 2 * np.pi * np.fft.fftfreq(n, MESH_BOX / n)
        r = one_loop_kappa_shift((2 * np.pi / SQUARE, 0.0), kx, ky, SQUARE * MESH_BOX,
                                 WEAK["kT"], 1.0, WEAK["lam"], WEAK["mu"])
        terms = ", ".join(f"{k} {v:+.3f}" for k, v in r.items())
        print(f"weak scene, first order on the {n}^2 modes of the mesh box: {terms}; "
              f"C_ff(q_min) ratio {1 / (1 + r['total']):.3f}")


if __name__ == "__main__":
    main()
