"""Scenes for tests, derived with `Scene.replace` (no string templates): a small base
scene per method and `variant(method, {"section.key": value, ...})`."""
from __future__ import annotations

from oddmem.scene import Scene, SceneError, toml_text

# small, harmonic-regime, fast: lam = mu = kappa = 1, kT = 0.1, an 8 x 8 grid / lattice;
# dt = 0.02 is below both methods' limits (mesh: the 8 x 8 lattice's linear limit 0.049)
BASE = Scene.from_toml("""
[model]
lam = 1.0
mu = 1.0
kappa = 1.0
[noise]
kT = 0.1
[domain]
n = [8, 8]
[run]
dt = 0.02
steps = 200
sample_every = 2
block_samples = 10
seed = 5
check_every = 10
""")


def variant(method="spectral", changes=None):
    """BASE for `method` with `changes` ({"noise.kT": 0.0, "barostat": {}} ...) applied."""
    return BASE.replace({"run.method": method, **(changes or {})})

# the anharmonic spectral sheet: lam = mu = 20, kappa = kT = 1 on 16 x 16, dt = 0.005,
# sampled and checked at the schema's defaults
SHEET = BASE.replace({"model.lam": 20.0, "model.mu": 20.0, "noise.kT": 1.0,
                      "domain.n": [16, 16], "run.dt": 0.005, "run.sample_every": 1,
                      "run.check_every": 100})
# a short spectral run sampled every step: lam = 2, mu = kappa = 1, kT = 0.1, 8 x 8
SMALL_RUN = BASE.replace({"model.lam": 2.0, "run.dt": 0.002, "run.sample_every": 1,
                          "run.block_samples": 5, "run.seed": 1, "run.check_every": 50})
# one-step solvers on 16 x 16, sampled and checked at the schema's defaults: the linear
# sheet lam = 2, mu = kappa = kT = 1 (harmonic and acceleration tests) and the T = 0
# sheet lam = 3, mu = 2, dt = 0.01 (exact tests of the nonlinear terms)
ONE_STEP = BASE.replace({"noise.kT": 1.0, "domain.n": [16, 16], "run.steps": 1,
                         "run.sample_every": 1, "run.check_every": 100, "run.seed": 1})
LINEAR = ONE_STEP.replace({"model.lam": 2.0, "run.seed": 3})
COLD = ONE_STEP.replace({"model.lam": 3.0, "model.mu": 2.0, "noise.kT": 0.0,
                         "run.dt": 0.01})

# the mesh tests' sheet: lam = 2, mu = 1.5, kappa = 1 at T = 0 on 8 x 8 vertices, dt = 0.01
# (a fifth of the lattice's linear limit), 100 steps sampled every step
MESH = variant("mesh", {"model.lam": 2.0, "model.mu": 1.5, "noise.kT": 0.0, "run.dt": 0.01,
                        "run.steps": 100, "run.sample_every": 1, "run.seed": 1,
                        "run.check_every": 100})
# mesh_variant's keywords and the scene keys they set
MESH_KEYWORDS = {
    "n": "domain.n", "lam": "model.lam", "mu": "model.mu", "kappa": "model.kappa",
    "K_odd": "model.K_odd", "A_odd": "model.A_odd", "kT": "noise.kT", "D": "noise.D",
    "D_f": "noise.D_f", "dt": "run.dt", "steps": "run.steps",
    "equilibrate": "run.equilibrate", "sample_every": "run.sample_every",
    "block_samples": "run.block_samples", "seed": "run.seed", "threads": "run.threads",
    "check_every": "run.check_every", "C2": "mesh.C2", "force": "mesh.force",
    "integrator": "mesh.integrator"}


def mesh_variant(barostat=None, changes=None, **keywords):
    """MESH with keyword values (n=(12, 12), kT=0.1, C2=0.2, integrator="euler", ...: see
    MESH_KEYWORDS), barostat=(target, tau) for a [barostat] table, and any further
    {"section.key": value} changes ({"run.stream": 1, "acceleration": {...}})."""
    values = {MESH_KEYWORDS[k]: v for k, v in keywords.items()}
    if barostat is not None:
        values["barostat"] = {"target": barostat[0], "tau": barostat[1]}
    return MESH.replace({**values, **(changes or {})})


def bad_file_text(scene, changes):
    """TOML text of `scene` with `changes` ({"section.key": value, "section": {...}}, a
    value None drops the key or section) written in unchecked: for the files a test
    means to be refused (invalid values, unknown keys), which a valid Scene cannot
    hold."""
    data = scene.to_dict()
    for path, value in changes.items():
        section, _, key = path.partition(".")
        if not key:
            data.pop(section, None)
            if value is not None:
                data[section] = dict(value)
            continue
        table = data.setdefault(section, {})
        if value is None:
            table.pop(key, None)
        else:
            table[key] = value
    return toml_text(data)


def file_text(scene, changes):
    """TOML text of scene.replace(changes); where that is no valid scene, the same
    changes written in unchecked (`bad_file_text`): the file a test means the command
    line to refuse."""
    try:
        return scene.replace(changes).to_toml()
    except SceneError:
        return bad_file_text(scene, changes)


def inline_base(scene):
    """The scene's sections as the [base.*] tables of a sweep file."""
    return toml_text({f"base.{name}": table for name, table in scene.to_dict().items()})
