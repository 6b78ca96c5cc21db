"""The shipped sweep files of the paper's data sets, spectral half.

oddmem/sweeps/paper/fig2_spectral.toml and fig3_spectral.toml must be the supplement's
Tables S1 and S2 (paper section "Data Tables"): L/a = 35, kappa = 1, the listed kappa/kT,
K_odd/(lam+2mu) or A_odd/(lam+2mu) and C2/(lam+2mu) with lam the *mesh* lam; the
spectral scene carries the continuum lam = lam_mesh + 8 C2 (DESIGN 3.4). Zero pressure,
FD noise, the box 35 x 40 sqrt(3)/2 (L/a = 35, 40 rows), plain dynamics, dt inside the documented
limits (spectral/limits.py, docs/choosing.md). Where the mesh's sweep files are shipped
too, every spectral point must have a mesh point with the same continuum moduli, kT and
box. Deterministic (parsing only), well under a second.
"""
from __future__ import annotations

import fnmatch
import importlib.resources
import math
import pathlib
import tomllib

import pytest

from spectral.limits import spectral_bias_number, spectral_dt_limit
from oddmem.linear import bending_young_modulus, young_modulus
from oddmem.sweep import load_sweep

PAPER = importlib.resources.files("oddmem") / "sweeps" / "paper"
PYPROJECT = pathlib.Path(__file__).resolve().parents[2] / "pyproject.toml"
BOX = (35.0, 40 * math.sqrt(3.0) / 2)          # L/a = 35, 40 triangular rows, a = 1
FIG2_ROWS = [(kk, r_odd, r_c) for r_odd, r_c in ((4.76, 0.048), (0.73, 0.007), (0.076, 8e-4))
             for kk in (1.0, 10.0, 1e3, 1e5)]                       # Table S1
FIG3_ROWS = [(kk, 0.1, 0.048) for kk in (1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6)]  # Table S2
TABLES = {"fig2": ("K_odd", FIG2_ROWS), "fig3": ("A_odd", FIG3_ROWS)}
MESH_LAM = 20.0   # mesh lam = mu of every point (fig*_mesh.toml) ...
# ... except this one: Fig. 2, kappa/kT = 1, K_odd/(lam+2mu) = 0.076 runs on lam = mu =
# 100 (at lam = mu = 20 its C2 = 0.048 lets the mesh's faces collapse at kT = kappa;
# fig2_mesh.toml, docs/validation/paper_mesh_runs.md)
STIFF_SHEET = {("fig2", 1.0, 0.076): 100.0}
DT_FRACTION_OF_BLOWUP = 0.6   # below the measured blow-up limit with margin
# D_f kappa q_max^4 dt: <= 1 at kappa/kT = 1 (the documented rule for numbers); at
# kappa/kT = 10 and 100 (fluctuations 10x, 100x weaker) <= 2.5: measured at kappa/kT = 1
# it is -2 % on the small-scale fluctuations at 2 (docs/spectral.md)
BIAS_LIMIT = {1.0: 1.0, 10.0: 2.5, 100.0: 2.5}
MIN_BLOCKS = 100
# K_odd raises the bending Young modulus (oddmem.linear.bending_young_modulus) and with it
# the explicit terms' dt bias: at K_odd = 285.6 (Y_odd = 4.1 Y), kappa/kT = 1e3, plain
# dt = 0.05 (s = 22) doubled C_ff(q < 0.4) against dt = 0.01 (s = 4.5), which agrees
# with an accelerated run at dt = 1e-4 within 2 % (docs/validation/acceleration_odd.md);
# strongly odd points (Y_odd >= 2 Y) up to kappa/kT = 1e3 therefore keep s <= 5
STRONGLY_ODD_Y_RATIO = 2.0
STRONGLY_ODD_BIAS_LIMIT = 5.0


def sweep(fig, method="spectral"):
    return load_sweep(str(PAPER / f"{fig}_{method}.toml"), workers=1)


def mesh_lam(scene, r_c):
    """The mesh lam of a continuum lam: lam_c = lam + 8 C2 with C2 = r_c (lam + 2 mu)."""
    return (scene.model.lam - 16 * r_c * scene.model.mu) / (1 + 8 * r_c)


@pytest.mark.parametrize("fig", ["fig2", "fig3"])
def test_sweep_file_ships_with_the_package(fig):
    patterns = tomllib.loads(PYPROJECT.read_text())["tool"]["setuptools"]["package-data"]
    name = f"sweeps/paper/{fig}_spectral.toml"
    assert any(fnmatch.fnmatch(name, p) for p in patterns["oddmem"]), patterns


@pytest.mark.parametrize("fig", ["fig2", "fig3"])
def test_points_are_the_papers_table(fig):
    """Each table row is exactly one point, with the mesh lam = mu = 20 of the sweep, or
    the stiffer sheet where STIFF_SHEET documents one."""
    odd_key, rows = TABLES[fig]
    points = [p.scene for p in sweep(fig).points]
    assert len(points) == len(rows)
    matched, lams = set(), {}
    for kk, r_odd, r_c in rows:
        hits = []
        for i, s in enumerate(points):
            lam_m = mesh_lam(s, r_c)
            odd = getattr(s.model, odd_key)
            if (math.isclose(s.model.kappa / s.noise.kT, kk, rel_tol=1e-9)
                    and math.isclose(odd / (lam_m + 2 * s.model.mu), r_odd, rel_tol=1e-6)):
                hits.append(i)
                lams[(kk, r_odd)] = (round(lam_m, 9), s.model.mu)
        assert len(hits) == 1, (kk, r_odd, r_c, hits)
        matched.add(hits[0])
    assert matched == set(range(len(points)))
    want = {(kk, r_odd): (STIFF_SHEET.get((fig, kk, r_odd), MESH_LAM),) * 2
            for kk, r_odd, _ in rows}
    assert lams == want


@pytest.mark.parametrize("fig", ["fig2", "fig3"])
def test_common_settings(fig):
    """kappa = 1, FD noise, zero pressure, the mesh's box, plain dynamics, one seed with
    independent streams, a single odd modulus per figure."""
    odd_key, _ = TABLES[fig]
    other = {"K_odd": "A_odd", "A_odd": "K_odd"}[odd_key]
    points = sweep(fig).points
    scenes = [p.scene for p in points]
    for s in scenes:
        assert s.run.method == "spectral" and s.model.kappa == 1.0 and s.model.codim == 1
        assert getattr(s.model, other) == 0.0 and s.model.sigma0 == 0.0
        assert s.noise.L is None and s.noise.L_f is None and s.noise.D == s.noise.D_f == 1.0
        assert s.barostat is not None and s.barostat.target == 0.0
        assert s.acceleration is None
        assert s.box_lengths == pytest.approx(BOX, abs=1e-6)
        assert s.domain.n == (36, 36) or list(s.domain.n) == [36, 36]
    assert len({s.run.seed for s in scenes}) == 1
    assert sorted(s.run.stream for s in scenes) == list(range(len(scenes)))


@pytest.mark.parametrize("fig", ["fig2", "fig3"])
def test_dt_and_sampling_inside_the_documented_limits(fig):
    for p in sweep(fig).points:
        s = p.scene
        kk = s.model.kappa / s.noise.kT
        limit = spectral_dt_limit(s)
        assert limit is None or s.run.dt <= DT_FRACTION_OF_BLOWUP * limit, (p.id, limit)
        if kk in BIAS_LIMIT:
            assert spectral_bias_number(s) <= BIAS_LIMIT[kk], (p.id, spectral_bias_number(s))
        m = s.model
        y_ratio = bending_young_modulus(m.lam, m.mu, m.K_odd, m.A_odd) / young_modulus(m.lam, m.mu)
        if y_ratio >= STRONGLY_ODD_Y_RATIO and kk <= 1e3:
            assert spectral_bias_number(s) <= STRONGLY_ODD_BIAS_LIMIT, (p.id, y_ratio)
        if kk <= 10:  # deep in the anharmonic regime the harmonic start blows up
            assert s.run.initial == "flat"
        blocks = s.run.steps // (s.run.sample_every * s.run.block_samples)
        assert blocks >= MIN_BLOCKS, (p.id, blocks)


@pytest.mark.parametrize("fig", ["fig2", "fig3"])
def test_same_data_sets_as_the_mesh_sweep(fig):
    """Every spectral point has a mesh point with the same kT and continuum moduli, and
    the boxes differ only as documented: the mesh needs an even column count, so its
    lattice is 36 x 40 (36 x 34.64) against the spectral 35 x 34.64
    (docs/validation/paper_spectral_runs.md)."""
    if not (PAPER / f"{fig}_mesh.toml").is_file():
        pytest.skip(f"{fig}_mesh.toml is not shipped on this branch")
    meshes = [p.scene for p in sweep(fig, "mesh").points]
    spectral = [p.scene for p in sweep(fig).points]

    def key(s):
        m = s.model
        return tuple(round(x, 6) for x in (s.noise.kT, s.lam_continuum, m.mu, m.K_odd,
                                           m.A_odd, m.kappa))
    assert sorted(key(s) for s in meshes) == sorted(key(s) for s in spectral)
    for s in meshes:
        (lx, ly), (sx, sy) = s.box_lengths, BOX
        assert ly == pytest.approx(sy, abs=1e-6) and abs(lx - sx) <= 1.0
