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
steps = 160000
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


@pytest.mark.slow  # measured ~8 min on the loaded 2-core machine (4 x 2 min runs)
def test_fixed_box_has_tension_and_zero_pressure_has_none(tmp_path):
    """160000 steps (4x the former run): the errors halve, so the assertions can say
    that the barostat removes most of the fixed box's tension, not only some of it."""
    fixed = fitted_tension(tmp_path, "")
    free = fitted_tension(tmp_path, "[barostat]\ntarget = 0.0\ntau = 20.0\n")
    print("fixed", fixed, "free", free)
    assert fixed["value"] > 5 * fixed["error"]
    assert abs(free["value"]) < 4 * free["error"]
    # at most a quarter of the fixed box's tension is left (one-sided, 3 sigma)
    assert free["value"] + 3 * free["error"] < 0.25 * fixed["value"]
