"""The pre-run dt warning predicts what the run does, checked against the cheap
rows of its calibration matrix (benchmarks/dt_warning_matrix.py, the same scenes and
seeds; docs/validation/dt_warning.md has every row). Each case runs `oddmem run`
in-process and requires the warning's verdict ("expect exit 3", "may blow up", none) and
the exit code the matrix measured (the trajectories are deterministic: same seed, same
steps; the driver only checks more often)."""
from __future__ import annotations

import math

import pytest

# the matrix's base scenes, and scene_of(base, lam=..., dt=...) that derives its rows
from benchmarks.dt_warning_matrix import MESH, SPECTRAL, scene_of
from oddmem.cli import main
from mesh.limits import mesh_strain_number
from oddmem.limits import dt_warning
from spectral.limits import odd_runaway_number

A_C_2 = -13.0      # lam = mu = 2, K_odd = 1: det = 13 + A
A_C_20 = -1201.0   # lam = mu = 20, K_odd = 1

# (name, template, values, matrix time, verdict, exit code measured by the matrix)
CASES = [
    # silent before; blew up at the first check (t = 25): Y_odd puts its limit 21x lower
    ("spectral just-stable A_odd, lam=mu=2", SPECTRAL,
     dict(lam=2.0, mu=2.0, K=1.0, A=0.9 * A_C_2, dt=0.2498, seed=1), 40, "expect", 3),
    # silent before; ran away at t = 0.09 (dt-independent: g = 3.2e3 >= 120)
    ("spectral strong odd runaway, lam=mu=20", SPECTRAL,
     dict(lam=20.0, mu=20.0, K=1.0, A=0.9 * A_C_20, dt=0.0008984, seed=1), 40, "expect", 3),
    # said "expect a blow-up (exit 3)" before; a blow-up is likely, not certain: with the
    # a numpy noise stream seed 2 ran 40 time units cleanly, 7 of seeds 1-8 blew up; with
    # the counter-based noise seeds 1-6 all blow up within 40
    ("spectral 1.25x limit, lam=mu=5, seed 2", SPECTRAL,
     dict(lam=5.0, mu=5.0, K=0.0, A=0.0, dt=0.1462, seed=2), 40, "may", 3),
    ("spectral 0.5x limit, lam=mu=5", SPECTRAL,
     dict(lam=5.0, mu=5.0, K=0.0, A=0.0, dt=0.05848, seed=1), 40, None, 0),
    # silent before; folded at t = 7.06 (harmonic mean |grad u|^2 = 1.75)
    ("mesh just-stable A_odd, kT=0.1", MESH,
     dict(lam=2.0, mu=2.0, K=1.0, A=0.9 * A_C_2, kT=0.1, dt=0.03531, seed=1), 200,
     "expect", 3),
    # silent before; blew up at t = 2.6 (0.9x the linear limit at finite temperature)
    ("mesh 0.9x linear limit, lam=mu=5, kT=0.2", MESH,
     dict(lam=5.0, mu=5.0, K=0.0, A=0.0, kT=0.2, dt=0.02598, seed=1), 200, "may", 3),
]


def verdict(warning):
    if warning is None:
        return None
    return "expect" if "expect" in warning else "may" if "may" in warning else "?"


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_warning_predicts_the_matrix_row(case, tmp_path, capsys):
    name, template, values, t_total, expected, code = case
    derived = scene_of(template, steps=math.ceil(t_total / values["dt"]), **values)
    assert verdict(dt_warning(derived)) == expected
    scene = tmp_path / "scene.toml"
    scene.write_text(derived.to_toml())
    rc = main(["run", str(scene), "--out", str(tmp_path / "run.h5"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == code, err
    warnings = [line for line in err.splitlines() if line.startswith("oddmem: warning:")]
    assert len(warnings) == (expected is not None), err


def test_numbers_behind_the_rules():
    """The two predictors reduce to closed forms: the mesh's harmonic strain is (N - 1)
    tr S(q) for any q (q^2 S(q) is constant in the isotropic continuum), here checked
    against the explicit sum over the 16 x 16 lattice's wavevectors; the odd runaway
    number vanishes where K_odd and A_odd have the same sign."""
    import numpy as np

    from oddmem.linear import inplane_covariance
    scene = scene_of(MESH, lam=2.0, mu=2.0, K=1.0, A=0.9 * A_C_2, kT=0.1, dt=0.01, steps=1,
                     seed=1)
    qx = 2 * np.pi * np.fft.fftfreq(16, 1.0)
    qy = 2 * np.pi * np.fft.fftfreq(16, np.sqrt(3) / 2)
    QX, QY = np.meshgrid(qx, qy)
    S = inplane_covariance(QX, QY, 2.0, 2.0, 1.0, 0.9 * A_C_2, 0.1, 1.0, None,
                           16 * 16 * np.sqrt(3) / 2)
    explicit = np.nansum((QX ** 2 + QY ** 2) * (S[..., 0, 0] + S[..., 1, 1]))
    assert mesh_strain_number(scene) == pytest.approx(explicit, rel=1e-10)
    def g(K, A):
        return odd_runaway_number(scene_of(SPECTRAL, lam=20.0, mu=20.0, K=K, A=A,
                                           dt=0.01, steps=1, seed=1))
    assert g(1.0, 300.0) == 0.0                      # same signs: outside the rule
    assert g(0.0, 300.0) == pytest.approx(225.0)     # ran away at t = 6.3 (matrix)
    assert g(1.0, -200.0) == pytest.approx(99.0025)  # ran 10 time units
