"""The exponential in-plane step of the mesh ([mesh] inplane = "exponential",
mesh.exponential): the linear in-plane drift integrated exactly per lattice mode.

Statistical tests are seeded; errors are block standard errors (blocks >= 50 in-plane
relaxation times); each statistical test is one family at the suite's alpha = 1e-4
(`family_check` of tests/mesh/test_acceleration.py: chi-square and max |z|).
"""
import h5py
import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_lyapunov

from mesh.exponential import (exponential_dt_limit, inplane_symbols, packed_symbol,
                              partner_index)
from mesh.precondition import lattice_symbols
from mesh.stability import linear_dt_limit_of_scene, step_linear_dt_limit
from mesh.solver import MeshSolver
from oddmem.cli import main

from ..reference import scene_lattice_symbols
from ..scenes import bad_file_text, mesh_variant
from .conftest import sample_spectra
from .test_acceleration import diagonal_z_scores, distinct_modes, family_check

EXP = {"mesh.inplane": "exponential"}
# the Fig. 2 K_odd = 285.6 sheet (lam = mu = 20, C2 = 2.88) on 12 x 12: explicit linear
# limit 2.35e-4, flexural limit 0.048
STIFF_ODD = dict(n=(12, 12), lam=20.0, mu=20.0, C2=2.88, kappa=1.0, threads=1)


def exponential(**kw):
    return mesh_variant(changes=EXP, **kw)


def test_partner_is_minus_q_and_packed_symbols_act_on_x_and_y():
    """The lattice DFT of a real field at partner_index is the conjugate; a real symbol
    G acts on X + i Y through (alpha, beta) as on X and Y apart."""
    from mesh.spectra import TriangularDFT
    nx, ny = 12, 10
    dft = TriangularDFT(nx, ny)
    rng = np.random.default_rng(3)
    x, y = rng.normal(size=(2, nx * ny))
    X, Y = dft(x).ravel(), dft(y).ravel()
    p = partner_index(nx, ny)
    assert np.allclose(X[p], X.conj(), atol=1e-12)
    G = rng.normal(size=(nx * ny, 2, 2)) + 1j * rng.normal(size=(nx * ny, 2, 2))
    alpha, beta = packed_symbol(G)
    Z = X + 1j * Y
    W = alpha * Z + beta * Z[p].conj()
    Wx = G[:, 0, 0] * X + G[:, 0, 1] * Y
    Wy = G[:, 1, 0] * X + G[:, 1, 1] * Y
    assert np.allclose(W, Wx + 1j * Wy, atol=1e-12)


def test_noise_symbol_gives_the_exact_ou_increment_covariance():
    """On every mode q != 0: B B^+ N = C - E C E^+ (C: the lattice Lyapunov covariance,
    E = e^{dt A}, A = -D H) and 1 + G A = E (x + G F(x) = E x for the harmonic force)."""
    scene = exponential(**STIFF_ODD, K_odd=285.6, kT=1.0, dt=0.01)
    H = lattice_symbols(scene)
    dt, n = 0.01, 144
    G, B = inplane_symbols(H, dt, 1.0, 1.0, 1.0)
    for iy, ix in distinct_modes(12, 12):
        A = -H[iy, ix, :2, :2]
        E = expm(dt * A)
        C = solve_continuous_lyapunov(A, -2.0 * n * np.eye(2))
        Q = B[iy, ix] @ B[iy, ix].conj().T * n
        assert np.allclose(Q, C - E @ C @ E.conj().T, rtol=1e-9, atol=1e-12 * abs(C).max())
        assert np.allclose(np.eye(2) + G[iy, ix] @ A, E, atol=1e-12)


def plane_wave(solver, q, u0):
    """pos = ref + Re(u0 e^{i q r}) in x, y (u0 real (2,)); returns the phases q . r."""
    ph = solver.lat.ref[:, :2] @ np.asarray(q)
    solver.pos[:, :2] += np.cos(ph)[:, None] * u0
    return ph


def amplitude(solver, ph):
    """Complex amplitude c (2,) of u = Re(c e^{i q r}) (q not self-conjugate)."""
    d = solver.pos[:, :2] - solver.lat.ref[:, :2]
    return 2 * (d * np.exp(-1j * ph)[:, None]).sum(0) / solver.n


def test_zero_noise_mode_evolves_exactly_at_a_dt_where_the_explicit_step_diverges():
    """kT = 0, the slowest in-plane plane wave (q = (2 pi / 12, 0)) of the K_odd = 285.6
    sheet, dt = 0.02 (85x the explicit linear limit): after 8 steps its amplitude is
    e^{t A(q)} u0 to 1e-10 of |u0| (cubic terms are O(|u0 q|^2) ~ 3e-11 relative:
    amplitude 1e-5), while the explicit step's amplitude of the same mode has grown
    (|1 + dt lambda| = 1.6 for lambda = -12 +- 66 i)."""
    kw = dict(STIFF_ODD, K_odd=285.6, kT=0.0, dt=0.02)
    scene = exponential(**kw)
    assert 0.02 > 80 * linear_dt_limit_of_scene(scene)
    H = scene_lattice_symbols(scene)
    iy, ix, steps = 0, 1, 8
    u0 = 1e-5 * np.array([1.0, 0.3])
    s = MeshSolver(scene)
    q = (s.qx[ix], s.qy[iy])
    ph = plane_wave(s, q, u0)
    s.advance(steps)
    A = -H[iy, ix, :2, :2]
    exact = expm(steps * 0.02 * A) @ u0
    assert np.abs(exact).max() > 0.1 * np.abs(u0).max()  # not decayed away
    assert np.abs(amplitude(s, ph) - exact).max() < 1e-10 * np.abs(u0).max()
    explicit = MeshSolver(mesh_variant(**kw))
    plane_wave(explicit, q, u0)
    explicit.advance(steps)
    assert np.abs(np.linalg.eigvals(np.eye(2) + 0.02 * A)).min() > 1.5
    assert np.abs(amplitude(explicit, ph)).max() > 10 * np.abs(u0).max()


@pytest.mark.parametrize("odd, integrator", [(dict(K_odd=285.6), "baoab"),
                                              (dict(K_odd=285.6), "euler"),
                                              (dict(A_odd=100.0), "baoab")],
                         ids=["K_odd-baoab", "K_odd-euler", "A_odd-baoab"])
def test_harmonic_inplane_statics_are_the_lattice_lyapunov_covariance(odd, integrator):
    """kT = 1e-4 (harmonic sheet), fixed box, dt = 0.02: 85x the explicit limit with
    K_odd = 285.6 (at which the explicit step diverges), 0.4 of the flexural limit. Every
    mode's measured <u u^+> (real parts of 11, 22, 12) against the exact continuous
    lattice Lyapunov covariance (H C + C H^+ = 2 kT / N, H written out in
    tests/reference.py), which the exponential step
    samples at any dt (the in-plane noise is exact whatever the flexural scheme); one
    family per case."""
    kT, dt = 1e-4, 0.02
    scene = exponential(**STIFF_ODD, **odd, kT=kT, dt=dt, seed=23, integrator=integrator)
    assert dt > 5 * linear_dt_limit_of_scene(scene)
    H = scene_lattice_symbols(scene)
    s = MeshSolver(scene)
    n_blocks = 40
    _, uu, _, uu_err = sample_spectra(s, equilibrate=500, n_blocks=n_blocks,
                                      block_steps=500, sample_every=5)
    z = []
    for iy, ix in distinct_modes(12, 12):
        exact = solve_continuous_lyapunov(H[iy, ix, :2, :2], 2 * kT / s.n * np.eye(2))
        for i, j in ((0, 0), (1, 1), (0, 1)):
            z.append((uu[iy, ix, i, j].real - exact[i, j].real) / uu_err[iy, ix, i, j])
    assert family_check(z, n_blocks, f"{odd}, {integrator}, exponential, dt = {dt}")


def equal_even_statics(kT, n, blocks, block_steps, every, seed, **moduli):
    """Even moduli, anharmonic, fixed box: per-mode z of the exponential minus the plain
    step's C_ff, C_u1u1, C_u2u2 (both at a quarter of the plain linear limit: dt bias
    of either negligible against the errors)."""
    kw = dict(n=n, kappa=1.0, kT=kT, threads=1, **moduli)
    dt = 0.25 * linear_dt_limit_of_scene(mesh_variant(**kw, dt=0.01))
    plain = MeshSolver(mesh_variant(**kw, dt=dt, seed=seed))
    expo = MeshSolver(exponential(**kw, dt=dt, seed=seed + 1))
    H = lattice_symbols(mesh_variant(**kw, dt=dt))
    relax = int(20 / (dt * H[0, 1, 2, 2].real))  # 20 slowest flexural times
    p = sample_spectra(plain, relax, blocks, block_steps, every)
    e = sample_spectra(expo, relax, blocks, block_steps, every)
    return diagonal_z_scores(e, p, n)


def test_even_anharmonic_statics_equal_plain_short():
    """kT / kappa = 0.5 on 8 x 8 (lam = mu = 2, C2 = 0.5): the exponential step's C_ff,
    C_uu equal the plain step's mode by mode (one family)."""
    z = equal_even_statics(0.5, (8, 8), 30, 3000, 50, seed=51, lam=2.0, mu=2.0, C2=0.5)
    assert family_check(z, 30, "even, anharmonic, 8x8")


@pytest.mark.slow
@pytest.mark.timeout(3600)  # 10-30x the short test's run
def test_even_anharmonic_statics_equal_plain_long():
    """kT / kappa = 1 on 16 x 16, lam = mu = 20, C2 = 1."""
    z = equal_even_statics(1.0, (16, 16), 40, 15000, 100, seed=61, lam=20.0, mu=20.0,
                           C2=1.0)
    assert family_check(z, 40, "even, anharmonic, 16x16")


RUN = dict(n=(8, 8), lam=20.0, mu=20.0, K_odd=285.6, C2=2.88, kT=0.1, dt=0.004,
           steps=400, equilibrate=100, sample_every=10, block_samples=5,
           barostat=(0.0, 1.0), threads=1, check_every=50)


def test_resume_is_bitwise(tmp_path):
    """A run split by --resume equals the full run bitwise (spectra, blocks, state)."""
    scene = tmp_path / "s.toml"
    scene.write_text(exponential(**RUN).to_toml())
    full, part = str(tmp_path / "full.h5"), str(tmp_path / "part.h5")
    assert main(["run", str(scene), "--out", full, "--quiet"]) == 0
    assert main(["run", str(scene), "--out", part, "--quiet", "--steps", "200"]) == 0
    assert main(["run", str(scene), "--out", part, "--quiet", "--resume"]) == 0
    names = ("spectra/ff", "spectra/uu", "spectra/blocks/uu", "checkpoint/positions",
             "checkpoint/noise")
    with h5py.File(full, "r") as a, h5py.File(part, "r") as b:
        for name in names:
            assert np.array_equal(a[name][...], b[name][...]), name
        assert np.isfinite(a["spectra/uu"][...]).all()


@pytest.mark.parametrize("table, key", [
    ({"mesh.inplane": "implicit"}, "[mesh] inplane"),
    ({"mesh.inplane": 1}, "[mesh] inplane"),
    ({"mesh.inplane": "exponential", "acceleration": {"reference": "bare"}},
     "[mesh] inplane"),
    ({"mesh.inplane": "exponential", "run.dt": 0.05}, "[run] dt"),  # flexural 0.048
    ({"run.dt": 0.004}, "[run] dt"),  # the explicit step's limit is 2.35e-4
])
def test_bad_inplane_values_exit_2(tmp_path, capsys, table, key):
    path = tmp_path / "bad.toml"
    path.write_text(bad_file_text(mesh_variant(**RUN), table))
    out = tmp_path / "bad.h5"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("oddmem: ") and key in last
    assert not out.exists()


def test_exponential_limit_is_the_flexural_one():
    """The exponential step's dt limit is the explicit flexural step's, dt D_f S(q) < 2
    on every mode, with S(q) the dihedral symbol written out in tests/reference.py
    (D_f = 0.5: the mobility enters; the in-plane modes, whose explicit limit is 80x
    smaller here, do not)."""
    scene = exponential(**STIFF_ODD, K_odd=285.6, kT=0.0, dt=0.01, D_f=0.5)
    S = scene_lattice_symbols(scene)[..., 2, 2].real
    expected = 2 / (0.5 * S.max())
    assert exponential_dt_limit(lattice_symbols(scene), 0.5) == pytest.approx(expected)
    assert step_linear_dt_limit(scene) == pytest.approx(expected)
    assert expected > 80 * linear_dt_limit_of_scene(scene.replace({"mesh.inplane": "explicit"}))
