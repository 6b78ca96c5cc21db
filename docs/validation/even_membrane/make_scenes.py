"""The even-membrane scenes (docs/validation/even_membrane.md): kappa = kT = 1, continuum
lam = mu = 20 (mesh: lam = 12 with C2 = 1, which adds 8 C2), zero pressure (barostat tau =
25 dt), Fourier-accelerated (measured factors; the mesh capped at 3000, dt 0.2 of its
accelerated linear limit), both methods, several boxes and seeds.

    python docs/validation/even_membrane/make_scenes.py OUT_DIR

writes NAME.toml per run and spec.queue / mesh.queue / checks.queue (the names, in the
order run; checks: dt = 4e-5 and the barostat at tau = dt, reduced into checks/).
"""
import sys
from pathlib import Path

from oddmem.scene import Scene
from mesh.precondition import accelerated_dt_limit, factors_of_scene, lattice_symbols

# one template for both methods; the mesh's constitutive lam is 12 (+ 8 C2 = 20)
SCENE = """[model]
lam = {lam}
mu = 20.0
kappa = 1.0
[noise]
kT = 1.0
[domain]
n = [{n}, {n}]
[run]
method = "{method}"
dt = {dt}
steps = {steps}
equilibrate = {eq}
sample_every = 20
block_samples = {bs}
seed = {seed}
threads = 1
checkpoint_seconds = 120.0
{mesh}[barostat]
target = 0.0
tau = {tau}
[acceleration]
"""
SPEC = SCENE.replace("{lam}", "20.0").replace("{method}", "spectral").replace("{mesh}", "")
MESH = (SCENE.replace("{lam}", "12.0").replace("{method}", "mesh")
        .replace("{mesh}", "[mesh]\nC2 = 1.0\n")
        + 'reference = "measured"\nmax_factor = {cap}\n')


def spec(n, seed, eq, steps, dt=2e-5, tau_steps=25, max_factor=None):
    """A spectral scene; tau_steps: the barostat time in steps (25; 1 for the box check);
    max_factor: the cap on the measured factors (None: uncapped)."""
    txt = SPEC.format(n=n, dt=dt, steps=steps, eq=eq, bs=steps // 20 // 20, seed=seed,
                      tau=tau_steps * dt)
    if max_factor is not None:
        txt += f"max_factor = {max_factor!r}\n"
    name = (f"spec{n}_s{seed}" + ("" if dt == 2e-5 else f"_dt{dt:g}")
            + ("" if tau_steps == 25 else "_taudt") + ("" if max_factor is None else "_cap"))
    (OUT / f"{name}.toml").write_text(txt)
    return name


def mesh_dt(n, cap):
    sc = Scene.from_toml(MESH.format(n=n, dt=1e-4, steps=1, eq=1000, bs=1, seed=1, tau=1,
                                     cap=cap))
    H = lattice_symbols(sc)
    a_u, a_f = factors_of_scene(sc, H)
    return 0.2 * accelerated_dt_limit(H, a_u, a_f, 1.0, 1.0)


def mesh(n, seed, eq, steps, cap=3000.0):
    dt = float(f"{mesh_dt(n, cap):.3g}")
    txt = MESH.format(n=n, dt=dt, steps=steps, eq=eq, bs=steps // 20 // 20, seed=seed,
                      tau=float(f"{25 * dt:.3g}"), cap=cap)
    name = f"mesh{n}_s{seed}"
    (OUT / f"{name}.toml").write_text(txt)
    return name


OUT = Path(sys.argv[1])
OUT.mkdir(parents=True, exist_ok=True)
specs = [spec(32, s, 32000, 400000) for s in (1, 2, 3)]
specs += [spec(64, s, 40000, 400000) for s in (1, 2, 3)]
specs += [spec(128, 1, 80000, 200000)]
# seed 2 uncapped blew up 100 steps after the factors froze (step 80100): rerun capped
specs += [spec(128, 2, 80000, 200000, max_factor=1e5)]
checks = [spec(64, 1, 20000, 200000, dt=4e-5)]
checks += [spec(n, 1, eq, 400000, tau_steps=1) for n, eq in ((32, 32000), (64, 40000))]
meshes = [mesh(36, s, 40000, 400000) for s in (1, 2, 3)]
meshes += [mesh(72, s, 80000, 400000) for s in (1, 2, 3)]
meshes += [mesh(144, 1, 120000, 150000)]
(OUT / "spec.queue").write_text("\n".join(specs) + "\n")
(OUT / "mesh.queue").write_text("\n".join(meshes) + "\n")
(OUT / "checks.queue").write_text("\n".join(checks) + "\n")
