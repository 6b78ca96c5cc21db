"""The zero-pressure barostat on the homogeneous strain (docs/spectral.md)."""
import numpy as np
import pytest

from oddmem.scene import parse_scene
from spectral.solver import SpectralSolver

SCENE = """
[model]
lam = 20.0
mu = 20.0
kappa = 1.0
sigma0 = {sigma0}
[noise]
kT = {kT}
[domain]
n = [16, 16]
[run]
dt = 0.005
steps = 1
seed = 2
[barostat]
target = {target}
tau = 2.0
"""


def run_blocks(s, n_blocks, per_block):
    means = []
    for _ in range(n_blocks):
        p = 0.0
        for _ in range(per_block):
            s.step()
            p += s.pressure()
        means.append(p / per_block)
    return np.array(means)


@pytest.mark.parametrize("target", [0.0, 0.5, -0.3])
def test_barostat_drives_mean_pressure_to_target(target):
    s = SpectralSolver(parse_scene(SCENE.format(sigma0=0.0, kT=1.0, target=target)))
    run_blocks(s, 1, 4000)  # 10 tau
    blocks = run_blocks(s, 20, 1000)
    mean, err = blocks.mean(), blocks.std(ddof=1) / np.sqrt(blocks.size)
    assert abs(mean - target) < 4 * err + 1e-3
    # the fixed-box tension it removes is much larger than the residual
    fixed = SpectralSolver(parse_scene(SCENE.format(sigma0=0.0, kT=1.0, target=0.0)
                                       .split("[barostat]")[0]))
    p_fixed = run_blocks(fixed, 1, 4000)[0]
    assert p_fixed < -20 * err  # a fixed box is under tension (negative pressure)


def test_barostat_relaxes_homogeneous_stress_with_time_constant_tau():
    """At kT = 0 the mean pressure is exactly -(lam + mu) 2 eps0 - sigma0 and relaxes as
    exp(-t / tau) to the target: eps0 -> -(sigma0 + target) / (2 (lam + mu))."""
    sigma0, target, tau = 1.0, 0.2, 2.0
    s = SpectralSolver(parse_scene(SCENE.format(sigma0=sigma0, kT=0.0, target=target)))
    p0 = -sigma0
    done = 0
    for n in (400, 800):
        for _ in range(n - done):
            s.step()
        done = n
        t = n * s.dt
        expected = target + (p0 - target) * np.exp(-(t - s.dt) / tau)
        assert abs(s.pressure() - expected) < 1e-9
    for _ in range(8000):
        s.step()
    assert abs(s.eps0 + (sigma0 + target) / 80.0) < 1e-9

