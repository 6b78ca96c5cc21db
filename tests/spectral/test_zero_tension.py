"""DESIGN 3.5: a fixed box puts the sheet under tension (a q^2 term in 1/C_ff); the
zero-pressure barostat removes it. Both are read off run files by `compare`'s fit, the
analysis a user runs (`oddmem fit`), in a weakly anharmonic scene (l_th ~ 12 > q_min^-1)."""
import pytest

from compare.commands import fit_report
from oddmem.cli import main

SCENE = """
[model]
lam = 20.0
mu = 20.0
kappa = 1.0
[noise]
kT = 0.02
[domain]
n = [32, 32]
[run]
dt = 0.1
steps = 40000
equilibrate = 10000
sample_every = 20
block_samples = 25
initial = "harmonic"
seed = 7
"""


def fitted_tension(tmp_path, extra):
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE + extra)
    out = tmp_path / "run.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet", "--force"]) == 0
    return fit_report(out)[1]["tension"]


def test_fixed_box_has_tension_and_zero_pressure_has_none(tmp_path):
    fixed = fitted_tension(tmp_path, "")
    free = fitted_tension(tmp_path, "[barostat]\ntarget = 0.0\ntau = 20.0\n")
    # measured (seed 7): fixed 0.141 +- 0.039, zero pressure 0.040 +- 0.034
    assert fixed["value"] > 3 * fixed["error"]
    assert abs(free["value"]) < 3 * free["error"]
    assert free["value"] < fixed["value"]
