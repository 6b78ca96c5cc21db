"""The shipped mesh sweep files of the paper's data sets (supplement Tables S1,
S2) parse, every point is a valid scene whose ratios are the tables', whose dt is inside
0.7 of the lattice's exact linear limit, and which the package data ships."""
from importlib.resources import files

import numpy as np
import pytest

from mesh.stability import step_linear_dt_limit
from oddmem.solvers import validate
from oddmem.sweep import load_sweep

SWEEPS = files("oddmem") / "sweeps" / "paper"
# (kappa/kT, K_odd/(lam+2mu), A_odd/(lam+2mu), C2/(lam+2mu)) of Tables S1 and S2
TABLE_S1 = [(k, K, 0.0, c) for k in (1, 10, 1e3, 1e5)
            for K, c in ((4.76, 0.048), (0.73, 0.007), (0.076, 8e-4))]
TABLE_S2 = [(k, 0.0, 0.1, 0.048) for k in (1, 10, 100, 1e3, 1e4, 1e5, 1e6)]
CASES = {"fig2_mesh.toml": TABLE_S1, "fig3_mesh.toml": TABLE_S2}


def points(name):
    return load_sweep(str(SWEEPS / name), workers=1).points


def test_package_data_ships_the_sweep_files():
    import tomllib
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    with open(root / "pyproject.toml", "rb") as f:
        data = tomllib.load(f)["tool"]["setuptools"]["package-data"]["oddmem"]
    assert "sweeps/paper/*.toml" in data
    for name in CASES:
        assert (SWEEPS / name).is_file()


@pytest.mark.parametrize("name", sorted(CASES))
def test_points_are_the_papers_data_sets(name):
    """One point per table row (as a set: the order is the run priority), the ratios to
    the input lam + 2 mu (DESIGN 3.4: the continuum lam is lam + 8 C2), kappa = 1, the
    36 x 40 lattice, zero pressure, FD, BAOAB-limit, conservative forces."""
    rows = []
    for p in points(name):
        s = p.scene
        m, B = s.model, s.model.lam + 2 * s.model.mu
        assert (m.kappa, s.domain.n, s.run.method) == (1.0, (36, 40), "mesh")
        assert s.barostat is not None and s.barostat.target == 0.0
        assert s.L == s.noise.D and s.L_f == s.noise.D_f  # fluctuation-dissipation
        assert s.mesh.integrator == "baoab" and s.mesh.force == "conservative"
        rows.append((m.kappa / s.noise.kT, m.K_odd / B, m.A_odd / B, s.mesh.C2 / B))
    assert len(rows) == len(CASES[name])
    for row, want in zip(sorted(rows), sorted(CASES[name])):
        assert np.allclose(row, want, rtol=1e-9, atol=1e-12), (row, want)


@pytest.mark.parametrize("name", sorted(CASES))
def test_every_point_passes_the_run_checks_and_samples_enough(name):
    """dt <= 0.7 of the exact linear limit of the point's step (docs/mesh.md; with
    [mesh] inplane = "exponential" the flexural one), the run's own checks pass
    (accelerated limit included), acceleration only where the sheet is harmonic
    (kappa/kT >= 1e3) and only flexural, >= 20 blocks."""
    for p in points(name):
        s = p.scene
        validate(s)
        assert s.run.dt <= 0.7 * step_linear_dt_limit(s) * (1 + 1e-9)
        if s.acceleration is not None:
            assert s.model.kappa / s.noise.kT >= 1e3
            assert not s.acceleration.inplane and s.acceleration.flexural
        assert s.run.steps // s.run.sample_every // s.run.block_samples >= 20
