"""Fourier-accelerated mesh dynamics ([acceleration], mesh.precondition).

Statistical tests are seeded; errors are block standard errors (blocks much longer than
the accelerated relaxation time, a few steps); each statistical test is one family at
the suite's alpha = 1e-4 (`family_check`: chi-square and max |z| of the per-mode z).
"""
import h5py
import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov, solve_discrete_lyapunov

from mesh.precondition import (LatticePreconditioner, accelerated_dt_limit,
                               factors_of_scene, lattice_symbols)
from mesh.solver import MeshSolver
from oddmem.cli import main
from oddmem.scene import parse_scene

from ..reference import scene_lattice_symbols
from ..scenes import bad_file_text, mesh_variant
from ..stat_family import ALPHA, chi2_p_value, max_z_p_value, t_to_z
from .conftest import sample_spectra

BARE = {"reference": "bare"}
MEASURED = {"reference": "measured"}
KT = 1e-4
HARMONIC = dict(n=(12, 12), lam=1.0, mu=1.0, C2=0.25, kappa=1.0, kT=KT, threads=1)


def accelerated(acceleration=BARE, **kw):
    """A mesh scene (mesh_variant's keywords) with these [acceleration] keys."""
    return mesh_variant(changes={"acceleration": acceleration}, **kw)


def dense(pc, field, power):
    n = pc.nx * pc.ny
    return np.array([pc.matvec(np.eye(n)[v], field, power) for v in range(n)]).T


@pytest.mark.parametrize("odd", [dict(), dict(K_odd=0.8), dict(A_odd=2.0)],
                         ids=["even", "K_odd", "A_odd"])
def test_preconditioner_is_symmetric_positive_with_the_factors_as_spectrum(odd):
    s = MeshSolver(accelerated(n=(8, 6), lam=1.0, mu=1.0, C2=0.25, dt=0.01, **odd))
    pc = s.precond
    for field, a in (("f", pc.a_f), ("u", pc.a_u)):
        P, Q = dense(pc, field, 1.0), dense(pc, field, 0.5)
        eig = np.linalg.eigvalsh(0.5 * (P + P.T))
        print(field, "a in", a.min(), a.max(), "|P - P^T|", np.abs(P - P.T).max())
        assert a.min() == 1.0 and a.max() > 10.0  # a >= 1, a = 1 at the fastest mode
        assert a[0, 0] == 1.0                     # translations keep their dynamics
        assert np.abs(P - P.T).max() < 1e-12 * a.max()
        assert eig.min() > 0 and np.allclose(np.sort(eig), np.sort(a.ravel()), rtol=1e-10)
        assert np.abs(Q @ Q - P).max() < 1e-12 * a.max()
        assert np.abs(Q - Q.T).max() < 1e-12 * a.max()
    # P maps real fields to real fields (a(q) = a(-q) on this lattice's q-set)
    z = np.random.default_rng(0).normal(size=s.n)
    pc.buf[...] = 0.0
    pc.buf[2] = z.reshape(pc.ny, pc.nx)
    pc.apply()
    assert np.abs(pc.buf[2].imag).max() < 1e-12 * np.abs(pc.buf[2].real).max()


def test_lattice_dft_diagonalises_the_flexural_dynamical_matrix(scene_of):
    """F^-1 diag(H_zz(q)) F z = -(linear force on z): the transform is the lattice's
    translation-diagonal one (a plain 2-D FFT of the vertex array is not)."""
    scene = scene_of(n=(10, 8), lam=1.0, mu=1.0, kappa=1.3)
    H = lattice_symbols(scene)
    pc = LatticePreconditioner(np.ones(H.shape[:2]), H[..., 2, 2].real)
    s = MeshSolver(scene)
    z = 1e-5 * np.random.default_rng(1).normal(size=s.n)
    pos = s.lat.ref.copy()
    pos[:, 2] = z
    force = s.forces(pos)[:, 2]
    assert np.abs(pc.matvec(z, "f", 1.0) + force).max() < 1e-6 * np.abs(force).max()


def test_factors_follow_the_contract():
    scene = accelerated(**HARMONIC, dt=0.01, K_odd=0.5)
    H = lattice_symbols(scene)
    a_u, a_f = factors_of_scene(scene, H)
    r_f = H[..., 2, 2].real
    r_u = np.linalg.eigvals(H[..., :2, :2]).real.min(-1)
    mask = np.ones(r_f.shape, bool)
    mask[0, 0] = False
    assert np.allclose((a_f * r_f)[mask], r_f[mask].max())
    assert np.allclose((a_u * r_u)[mask], r_u[mask].max())
    capped = factors_of_scene(accelerated(
        dict(BARE, max_factor=20.0, inplane=False), **HARMONIC, dt=0.01, K_odd=0.5), H)
    assert np.array_equal(capped[0], np.ones_like(a_u))
    assert np.allclose(capped[1], np.minimum(a_f, 20.0)) and capped[1].max() == 20.0


def distinct_modes(nx, ny):
    """(iy, ix) of one of each pair q, -q (mod the reciprocal lattice) of the lattice DFT,
    q = 0 left out. -q of (ix, iy) is (-ix, -iy), except on the column qx = -pi, where it
    is (ix, n_y / 2 - iy): (pi, -qy) - b_1 with b_1 = 2 pi (1, -1 / sqrt 3)."""
    seen, out = set(), []
    for iy in range(ny):
        for ix in range(nx):
            if (iy, ix) == (0, 0) or (iy, ix) in seen:
                continue
            partner = ((ny // 2 - iy) % ny, ix) if 2 * ix == nx else ((-iy) % ny,
                                                                     (-ix) % nx)
            seen.update({(iy, ix), partner})
            out.append((iy, ix))
    return out


def diagonal_z_scores(a, b, n):
    """Per-mode z-scores of C_ff, C_u1u1, C_u2u2 between two `sample_spectra` results a,
    b of an n = (nx, ny) lattice: (a - b) / sqrt(se_a^2 + se_b^2) on every distinct mode."""
    z = []
    for iy, ix in distinct_modes(*n):
        z.append((a[0][iy, ix] - b[0][iy, ix]) / np.hypot(a[2][iy, ix], b[2][iy, ix]))
        for i in range(2):
            z.append((a[1][iy, ix, i, i].real - b[1][iy, ix, i, i].real)
                     / np.hypot(a[3][iy, ix, i, i], b[3][iy, ix, i, i]))
    return z


def scheme_covariance(H, a_u, dt, kT, D, n_sites):
    """Exact stationary <u_q u_q^+> (n_y, n_x, 2, 2) of the accelerated BAOAB-limit
    recursion u' = B u + c (R + R'), B = 1 - dt a D H_xy, c^2 = kT dt a D / (2 N): with
    y = u - c R, y' = B y + (B + 1) c R, so cov y solves a discrete Lyapunov equation and
    cov u = cov y + c^2. Equal to the continuous Lyapunov solution for even moduli; for
    odd moduli it differs at O(dt a) (docs/validation/acceleration_mesh.md)."""
    ny, nx = a_u.shape
    out = np.zeros((ny, nx, 2, 2), complex)
    one = np.eye(2)
    for iy in range(ny):
        for ix in range(nx):
            if (iy, ix) == (0, 0):
                continue
            B = one - dt * a_u[iy, ix] * D * H[iy, ix, :2, :2]
            c2 = kT * dt * a_u[iy, ix] * D / (2 * n_sites)
            Y = solve_discrete_lyapunov(B, c2 * (B + one) @ (B + one).conj().T)
            out[iy, ix] = Y + c2 * one
    return out


def family_check(z, n_blocks, label):
    """One family at the suite's alpha (tests/stat_family.py, tests/README.md): the
    per-mode z from n_blocks block means (Student t with n_blocks - 1 dof) mapped to
    normal, their chi-square and their largest |z| (Sidak), Bonferroni over the two.
    True if no sub-test is below alpha / 2."""
    z = t_to_z(np.asarray(z, float), n_blocks - 1)
    p = {**chi2_p_value(z, label), **max_z_p_value(z, label)}
    print({k: f"{v:.3g}" for k, v in p.items()})
    return min(p.values()) >= ALPHA / len(p)


@pytest.mark.parametrize("odd", [dict(K_odd=0.8), dict(A_odd=2.0)], ids=["K_odd", "A_odd"])
def test_harmonic_statics_with_odd_moduli_are_the_schemes_exact_ones(odd):
    """kT = 1e-4 (harmonic sheet), fixed box, dt half the accelerated linear limit. Every
    mode's measured <u u^+> and <|f|^2> against the exact stationary covariance of the
    accelerated step (lattice symbols, discrete Lyapunov); flexural: kT / (N H_zz), exact
    at any dt. The continuous lattice Lyapunov covariance differs from the scheme's by
    up to ~5 % here; the test also shows that the data tell the two apart (it fails).
    H(q): the symbols written out in tests/reference.py; a(q): the run's own factors."""
    probe = accelerated(**HARMONIC, dt=0.01, **odd)
    H = scene_lattice_symbols(probe)
    a_u, a_f = factors_of_scene(probe)
    dt = 0.5 * accelerated_dt_limit(H, a_u, a_f, 1.0, 1.0)
    s = MeshSolver(accelerated(**HARMONIC, dt=dt, seed=21, **odd))
    n_blocks = 40
    ff, uu, ff_err, uu_err = sample_spectra(s, equilibrate=500, n_blocks=n_blocks,
                                            block_steps=1000, sample_every=5)
    exact = scheme_covariance(H, a_u, dt, KT, 1.0, s.n)
    z, z_cont = [], []
    for iy, ix in distinct_modes(s.lat.nx, s.lat.ny):
        cont = solve_continuous_lyapunov(H[iy, ix, :2, :2], 2 * KT / s.n * np.eye(2))
        for i, j in ((0, 0), (1, 1), (0, 1)):
            err = uu_err[iy, ix, i, j]
            z.append((uu[iy, ix, i, j].real - exact[iy, ix, i, j].real) / err)
            z_cont.append((uu[iy, ix, i, j].real - cont[i, j].real) / err)
        z.append((ff[iy, ix] - KT / (s.n * H[iy, ix, 2, 2].real)) / ff_err[iy, ix])
    assert family_check(z, n_blocks, f"{odd} vs the scheme's covariance")
    assert not family_check(z_cont, n_blocks, f"{odd} vs continuous-time Lyapunov")


def equal_statics(kT, n, blocks, block_steps, plain_every, seed, C2=0.5, lam=2.0, mu=2.0,
                  acc_fraction=0.25):
    """Even moduli, anharmonic, fixed box: per-mode z of accelerated minus plain C_ff,
    C_u1u1, C_u2u2 (plain at a quarter of its linear dt limit, accelerated at
    acc_fraction of its own: dt bias negligible)."""
    kw = dict(n=n, lam=lam, mu=mu, C2=C2, kappa=1.0, kT=kT, threads=1)
    plain_scene = mesh_variant(**kw, dt=0.01)
    H = lattice_symbols(plain_scene)
    one = np.ones(H.shape[:2])
    a_u, a_f = factors_of_scene(accelerated(**kw, dt=0.01), H)
    dt_plain = 0.25 * accelerated_dt_limit(H, one, one, 1.0, 1.0)
    dt_acc = acc_fraction * accelerated_dt_limit(H, a_u, a_f, 1.0, 1.0)
    plain = MeshSolver(mesh_variant(**kw, dt=dt_plain, seed=seed))
    acc = MeshSolver(accelerated(**kw, dt=dt_acc, seed=seed + 1))
    relax = int(20 / (dt_plain * H[0, 1, 2, 2].real))  # 20 slowest flexural times
    p = sample_spectra(plain, relax, blocks, block_steps * plain_every, plain_every * 5)
    a = sample_spectra(acc, 200, blocks, block_steps, 5)
    z = diagonal_z_scores(a, p, n)
    ratio = a[0][0, 1] / p[0][0, 1]
    print(f"kT = {kT}, n = {n}: C_ff(q_min) accelerated / plain = {ratio:.4f}; "
          f"dt {dt_acc:.4g} / {dt_plain:.4g}; <|f_qmin|^2> harmonic ratio "
          f"{p[0][0, 1] * n[0] * n[1] * H[0, 1, 2, 2].real / kT:.3f}")
    return z, blocks


def test_even_anharmonic_statics_equal_plain_short():
    """kT / kappa = 0.5 on 8 x 8: the Boltzmann distribution is stationary for any
    symmetric positive mobility, so C_ff, C_uu agree mode by mode (one family)."""
    z, blocks = equal_statics(0.5, (8, 8), 30, 600, 10, seed=31)
    assert family_check(z, blocks, "even, anharmonic, 8x8")


@pytest.mark.slow
@pytest.mark.timeout(3600)  # 10-30x the short test's run
def test_even_anharmonic_statics_equal_plain_long():
    """kT / kappa = 1 on 16 x 16 (lam = mu = 20, C2 = 1: a soft sheet degenerates at this
    kT); bare factors are stiff here, hence 0.1 of the accelerated bound."""
    z, blocks = equal_statics(1.0, (16, 16), 40, 3000, 30, seed=41, C2=1.0, lam=20.0,
                              mu=20.0, acc_fraction=0.1)
    assert family_check(z, blocks, "even, anharmonic, 16x16")


RUN = dict(n=(8, 8), lam=1.0, mu=1.0, K_odd=0.3, C2=0.2, kT=0.02, dt=0.01, steps=400,
           equilibrate=100, sample_every=10, block_samples=5, barostat=(0.0, 2.0),
           threads=1, check_every=50)


def write(tmp_path, name, acceleration=BARE, **kw):
    """The scene file of RUN (with kw) and these [acceleration] keys."""
    p = tmp_path / name
    p.write_text(mesh_variant(**dict(RUN, **kw), changes={"acceleration": acceleration})
                 .to_toml())
    return str(p)


def write_bad(tmp_path, name, table, **kw):
    """A file a valid Scene cannot hold: RUN (with kw) and these [acceleration] values
    (reference = "bare" unless the table names its own) written in unchecked."""
    p = tmp_path / name
    table = {"acceleration.reference": "bare", **table}
    p.write_text(bad_file_text(mesh_variant(**dict(RUN, **kw)), table))
    return str(p)


def read(path):
    with h5py.File(path, "r") as f:
        return (f["spectra/ff"][...], f["spectra/uu"][...], f["spectra/blocks/uu"][...],
                f["checkpoint/positions"][...], f["checkpoint/noise"][...],
                f["acceleration/a_f"][...], f["acceleration/a_u"][...])


def contract_factors(scene):
    """(a_u, a_f) of the [acceleration] contract (docs/DESIGN.md 4.1) written out from
    tests/reference.py's lattice symbols: r_f = D_f S(q), r_u = D min Re eig H_xy(q),
    a(q) = min(max_factor, max_q' r(q') / r(q)) over q != 0, a(0) = 1."""
    H = scene_lattice_symbols(scene)
    acc, noise = scene.acceleration, scene.noise
    rates = (noise.D * np.linalg.eigvals(H[..., :2, :2]).real.min(-1),
             noise.D_f * H[..., 2, 2].real)
    out = []
    for rate, on in zip(rates, (acc.inplane, acc.flexural)):
        a = np.ones(rate.shape)
        if on:
            live = np.ones(rate.shape, bool)
            live[0, 0] = False
            a[live] = rate[live].max() / rate[live]
            if acc.max_factor is not None:
                a = np.minimum(a, acc.max_factor)
        out.append(a)
    return tuple(out)


def test_resume_is_bitwise_and_the_run_file_records_the_factors(tmp_path):
    scene = write(tmp_path, "s.toml")
    full, part = str(tmp_path / "full.h5"), str(tmp_path / "part.h5")
    assert main(["run", scene, "--out", full, "--quiet"]) == 0
    assert main(["run", scene, "--out", part, "--quiet", "--steps", "200"]) == 0
    assert main(["run", scene, "--out", part, "--quiet", "--resume"]) == 0
    for a, b in zip(read(full), read(part)):
        assert np.array_equal(a, b)
    a_f, a_u = read(full)[-2:]
    assert a_f.shape == a_u.shape == (8, 8) and a_f.dtype == a_u.dtype == np.float64
    expected = contract_factors(parse_scene(open(scene).read()))
    assert a_f.max() > 10 and a_u.max() > 10 and a_f[0, 0] == a_u[0, 0] == 1.0
    assert np.allclose(a_u, expected[0], rtol=1e-7) and np.allclose(a_f, expected[1], rtol=1e-7)
    plain = str(tmp_path / "plain.toml")
    with open(plain, "w") as fh:
        fh.write(mesh_variant(**RUN).to_toml())
    assert main(["run", plain, "--out", str(tmp_path / "plain.h5"), "--quiet"]) == 0
    with h5py.File(tmp_path / "plain.h5") as f:
        assert "acceleration" not in f


@pytest.mark.parametrize("table, key", [
    ({"acceleration.max_factor": 0.5}, "[acceleration] max_factor"),
    ({"acceleration.max_factor": "big"}, "[acceleration] max_factor"),
    ({"acceleration.inplane": 1}, "[acceleration] inplane"),
    ({"acceleration.flexural": "yes"}, "[acceleration] flexural"),
    ({"acceleration.reference": "rg"}, "[acceleration] reference"),
    ({"acceleration.speed": 2}, "[acceleration] speed"),
    ({}, "[run] dt"),  # above the accelerated linear limit
])
def test_bad_acceleration_values_exit_2(tmp_path, capsys, table, key):
    dt = 0.045 if key == "[run] dt" else 0.01  # plain limit 0.048, accelerated lower
    scene = write_bad(tmp_path, "bad.toml", table, dt=dt)
    out = tmp_path / "bad.h5"
    assert main(["run", scene, "--out", str(out), "--quiet"]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]  # after any run notes
    assert last.startswith("oddmem: ") and key in last
    assert not out.exists()


def test_an_empty_table_is_the_measured_reference():
    s = MeshSolver(accelerated({}, **dict(RUN, equilibrate=100)))
    assert s.measured is not None and np.all(s.precond.a_f == 1.0)


def test_measured_factors_equal_bare_ones_for_the_harmonic_sheet():
    """kT = 1e-4: the spectra are the lattice's harmonic ones, so the measured factors
    are the bare ones up to the window's sampling noise (a window: 1000 steps, 200
    nearly independent samples, |f_q|^2 exponential: 7 % per mode; bound 40 %)."""
    s = MeshSolver(accelerated(MEASURED, **HARMONIC, dt=0.02, equilibrate=8000,
                               sample_every=5))
    bare_u, bare_f = factors_of_scene(s.scene)
    assert np.all(s.precond.a_f == 1.0)  # starts plain
    s.advance(8000)
    for a, bare in ((s.precond.a_u, bare_u), (s.precond.a_f, bare_f)):
        ratio = a / bare
        print("measured / bare:", ratio.min(), np.median(ratio))
        assert np.all(ratio <= 1.0) and ratio.min() > 0.6 and np.median(ratio) > 0.85
    frozen = s.precond.a_f.copy()
    s.advance(500)
    assert np.array_equal(frozen, s.precond.a_f)  # frozen at the end of equilibration


def test_measured_factors_are_below_bare_where_the_sheet_is_renormalised():
    """kT / kappa = 1: kappa^R(q_min) > kappa, so a_f(q_min) falls below its bare value
    (the cause of the bare reference's instability, docs/validation)."""
    s = MeshSolver(accelerated(MEASURED, n=(12, 12), lam=20.0, mu=20.0, C2=1.0,
                               kT=1.0, dt=0.001, equilibrate=8000, sample_every=10,
                               barostat=(0.0, 1.0)))
    bare_u, bare_f = factors_of_scene(s.scene)
    s.advance(8000)
    assert s.check() is None
    print("a_f(q_min): measured", s.precond.a_f[0, 1], "bare", bare_f[0, 1])
    assert s.precond.a_f[0, 1] < 0.5 * bare_f[0, 1]


def test_measured_reference_resumes_bitwise_inside_equilibration():
    kw = dict(RUN, equilibrate=400, sample_every=10)
    scene = accelerated(MEASURED, **kw)
    straight = MeshSolver(scene)
    straight.advance(530)
    first = MeshSolver(scene)
    first.advance(230)  # inside the fifth window, mid-equilibration
    arrays, attrs = first.state()
    second = MeshSolver(scene)
    second.set_state({k: v.copy() for k, v in arrays.items()}, dict(attrs))
    second.advance(300)
    assert np.array_equal(straight.pos, second.pos)
    assert straight.box_scale == second.box_scale
    assert np.array_equal(straight.precond.a_f, second.precond.a_f)
    assert np.array_equal(straight.precond.a_u, second.precond.a_u)


def test_run_file_records_the_frozen_measured_factors(tmp_path):
    scene = write(tmp_path, "m.toml", MEASURED, equilibrate=200, sample_every=10)
    out = str(tmp_path / "m.h5")
    assert main(["run", scene, "--out", out, "--quiet"]) == 0
    with h5py.File(out) as f:
        a_f, a_u = f["acceleration/a_f"][...], f["acceleration/a_u"][...]
        assert np.array_equal(a_f, f["checkpoint/acceleration_a_f"][...])
        assert np.array_equal(a_u, f["checkpoint/acceleration_a_u"][...])
    bare_u, bare_f = factors_of_scene(parse_scene(open(scene).read()))
    assert a_f.max() > 1.0 and np.all(a_f <= bare_f) and np.all(a_u <= bare_u)


def test_measured_reference_needs_an_equilibration(tmp_path, capsys):
    scene = write_bad(tmp_path, "m.toml", {"acceleration.reference": "measured"},
                      equilibrate=50, sample_every=10)
    out = tmp_path / "m.h5"
    assert main(["run", scene, "--out", str(out), "--quiet"]) == 2
    assert "[acceleration] reference" in capsys.readouterr().err and not out.exists()
