"""Scenes for tests, derived with `Scene.replace` (no string templates): a small base
scene per method and `variant(method, {"section.key": value, ...})`."""
from __future__ import annotations

from oddmem.scene import Scene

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
