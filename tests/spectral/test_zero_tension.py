"""DESIGN 3.5 (slow): a fixed box puts the sheet under tension (a q^2 term in 1/C_ff); the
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


@pytest.mark.slow  # measured 21 min on the loaded 2-core machine (2 runs of 160000 steps)
def test_fixed_box_has_tension_and_zero_pressure_removes_most_of_it(tmp_path):
    """160000 steps (4x the former default-suite run, whose errors, 0.039 and 0.034, could
    not tell a removed tension from one mostly left). Measured (seed 7): fixed box
    0.174 +- 0.014, zero pressure 0.051 +- 0.011. The zero-pressure residual is 4.8 of
    its errors from 0 and is not yet explained (issue 16 note; a candidate: the
    first-order anharmonic kappa shift ~ 3 kT Y / (32 pi kappa q^2) = 0.03 / q^2 here,
    which the fit model's tension term absorbs). The default suite checks the barostat's
    stress exactly instead (tests/spectral/test_barostat.py: the mean pressure of the
    stored states, and the tension a nonzero target sets in C_ff)."""
    fixed = fitted_tension(tmp_path, "")
    free = fitted_tension(tmp_path, "[barostat]\ntarget = 0.0\ntau = 20.0\n")
    print("fixed", fixed, "free", free)
    assert fixed["value"] > 5 * fixed["error"]
    difference_error = (fixed["error"] ** 2 + free["error"] ** 2) ** 0.5
    assert fixed["value"] - free["value"] > 5 * difference_error
    assert free["value"] < 0.4 * fixed["value"]  # at least 60 % of it removed
