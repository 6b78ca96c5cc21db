"""Every registered method passes the same solver-contract tests (as HOOMD's
hoomd/md/pytest/test_methods.py runs every test over a table of methods): the Protocol,
bitwise resume, kT = 0 (the flat sheet stays flat: exactly zero spectra) and the shape
and symmetries of the stored spectra. The table is `oddmem.solvers.REGISTRY` itself, so
a new method gets the suite for free, and a method whose module fails to import fails
here (no skip); the suite also runs over a method that only the tests define and
register (tests/toy_method.py), which shows that a method needs no edit of the core."""
from __future__ import annotations

import h5py
import numpy as np
import pytest

import oddmem
from oddmem import driver, methods, solvers
from oddmem.errors import Interrupted
from tests.mesh.test_dynamics import independent_pressure as mesh_pressure
from tests.scenes import variant
from tests.spectral.test_barostat import independent_pressure as spectral_pressure
from tests.toy_method import TOY

METHODS = sorted(solvers.REGISTRY)
# the pressure of a stored state computed by the tests, not by the solver: the spectral
# -tr<sigma>/2 from the slopes and eps0, the mesh's ideal term and -dE/dA of the
# reference energy; (relative, absolute) tolerance of each (the mesh's by central
# differences of the energy)
INDEPENDENT_PRESSURE = {"spectral": (spectral_pressure, 1e-9, 1e-12),
                        "mesh": (mesh_pressure, 1e-6, 1e-8),
                        TOY.name: (lambda s: -s.mu * float(np.mean(s.u ** 2)), 1e-12, 0.0)}


@pytest.fixture(params=METHODS + [TOY.name])
def method(request):
    """Each built-in method, and the tests' toy method registered for the test only."""
    if request.param == TOY.name:
        methods.register(TOY)
        request.addfinalizer(lambda: methods.unregister(TOY.name))
    return request.param


def test_registry_holds_both_methods_and_every_one_imports():
    assert METHODS == ["mesh", "spectral"]
    for name in METHODS:
        cls = solvers.REGISTRY[name].solver_class()   # an ImportError fails the test
        assert isinstance(cls, type)


def test_solver_satisfies_the_protocol(method):
    scene = variant(method)
    s = solvers.build(scene)
    assert isinstance(s, solvers.Solver)
    nx, ny = scene.domain.n
    assert s.qx.shape == (nx,) and s.qy.shape == (ny,) and s.dt == scene.run.dt
    # numpy fftfreq order of the reference box
    lx, ly = scene.box_lengths
    np.testing.assert_allclose(s.qx, 2 * np.pi * np.fft.fftfreq(nx, lx / nx), rtol=1e-12)
    np.testing.assert_allclose(s.qy, 2 * np.pi * np.fft.fftfreq(ny, ly / ny), rtol=1e-12)
    assert s.area == pytest.approx(lx * ly, rel=1e-12)
    acc = s.new_accumulator()
    assert acc["pressure"].shape == (1,) and not acc["pressure"].any()
    pressure_of, rel, abs_ = INDEPENDENT_PRESSURE[method]
    s.step()  # off the flat start (its pressure is 0 in the spectral sheet)
    start = pressure_of(s)
    s.step()
    s.accumulate(acc)
    # the sampled pressure: the spectral step's is that of the state it starts from (the
    # barostat's input, spectral.solver.pressure), the mesh's that of the stored state
    sampled = start if method == "spectral" else pressure_of(s)
    assert sampled != 0.0
    assert acc["pressure"][0] == pytest.approx(sampled, rel=rel, abs=abs_)
    ff, uu = s.full_spectra(acc, 1)
    assert ff.shape == (ny, nx) and uu.shape == (ny, nx, 2, 2)
    assert s.check() is None
    arrays, attrs = s.state()
    assert all(isinstance(v, np.ndarray) for v in arrays.values()) and isinstance(attrs, dict)
    assert all(isinstance(v, np.ndarray) for v in s.snapshot().values())


def test_interrupted_and_resumed_run_equals_the_straight_run_bitwise(method, tmp_path):
    """Interrupted mid-block (at its first periodic check, step 10 of 200), then resumed
    with oddmem.run(..., resume=True): spectra, blocks, pressure and final state equal
    those of an uninterrupted run bit for bit."""
    scene = variant(method, {"barostat": {"tau": 2.0}})
    straight, parts = tmp_path / "straight.h5", tmp_path / "parts.h5"
    oddmem.run(scene, straight, progress=False)
    with pytest.raises(Interrupted):
        driver.run(solvers.build(scene), scene, str(parts), progress=False,
                   should_stop=lambda: True)
    assert oddmem.open_run(parts).steps_done == 10
    oddmem.run(scene, parts, resume=True, progress=False)
    a, b = oddmem.open_run(straight), oddmem.open_run(parts)
    assert a.n_samples == b.n_samples == 100 and b.blocks["ff"].shape[0] == 10
    for name in ("ff", "uu"):
        assert np.array_equal(a.spectra[name], b.spectra[name])
        assert np.array_equal(a.blocks[name], b.blocks[name])
    assert np.isfinite(a.pressure) and a.pressure == b.pressure
    with h5py.File(straight) as fa, h5py.File(parts) as fb:
        ca, cb = fa["checkpoint"], fb["checkpoint"]
        assert sorted(ca) == sorted(cb)
        for name in ca:
            assert np.array_equal(ca[name][...], cb[name][...]), name


def test_zero_temperature_flat_sheet_stays_flat(method, tmp_path):
    """kT = 0 from the flat reference state: no noise and no force. The height stays
    exactly 0 (C_ff = 0 exactly); the in-plane fields and the pressure stay at round-off:
    the mesh's reference coordinates (rows at j sqrt 3 / 2) are not exact binary numbers,
    so its flat-sheet forces are ~1e-15, not 0 (measured: |u| 2e-16, |C_uu| 4e-34,
    |P| 3e-17; the spectral fields are exactly 0). Bounds: |u| < 1e3 eps L, |P| < 1e3 eps
    (lam + 2 mu); a real force or noise would exceed them by many orders."""
    scene = variant(method, {"noise.kT": 0.0})
    result = oddmem.run(scene, tmp_path / "cold.h5", progress=False)
    assert result.n_samples == 100
    assert not result.spectra["ff"].any() and not result.blocks["ff"].any()
    eps, m = np.finfo(float).eps, scene.model
    u_bound = 1e3 * eps * max(scene.box_lengths)
    for uu in (result.spectra["uu"], result.blocks["uu"]):
        assert np.abs(uu).max() < u_bound ** 2
    assert abs(result.pressure) < 1e3 * eps * (m.lam + 2 * m.mu)


def fields_in_fourier(method, snapshot, scene):
    """(f_q (ny, nx), u_q (ny, nx, 2)) of a snapshot, f_q = (1/N) sum_r f(r) e^{-i q.r}
    over the sites (DESIGN 3.3), written out: the spectral grid r = (i hx, j hy); the
    mesh's lattice sites r = (i + (j mod 2) / 2, j sqrt 3 / 2) (a fixed box: s = 1),
    f = z, u = r_xy - rbar_xy. q: the reference box's fftfreq order (protocol test)."""
    nx, ny = scene.domain.n
    lx, ly = scene.box_lengths
    if method == "spectral":
        f, u = snapshot["f"].mean(0), np.moveaxis(snapshot["u"], 0, -1)
        j, i = np.mgrid[0:ny, 0:nx]
        r = np.stack([i * lx / nx, j * ly / ny], -1).reshape(-1, 2)
        f, u = f.ravel(), u.reshape(-1, 2)
    else:
        j, i = np.divmod(np.arange(nx * ny), nx)
        r = np.stack([i + 0.5 * (j % 2), j * np.sqrt(3.0) / 2], -1)
        pos = snapshot["positions"]
        f, u = pos[:, 2], pos[:, :2] - r
    qx = 2 * np.pi * np.fft.fftfreq(nx, lx / nx)
    qy = 2 * np.pi * np.fft.fftfreq(ny, ly / ny)
    phase = np.exp(-1j * (np.multiply.outer(qy, r[:, 1])[:, None, :]
                          + np.multiply.outer(qx, r[:, 0])[None, :, :]))  # (ny, nx, N)
    return phase @ f / (nx * ny), np.einsum("yxn,na->yxa", phase, u) / (nx * ny)


@pytest.mark.parametrize("method", METHODS)
def test_stored_spectra_are_the_mean_squared_fourier_amplitudes_of_the_samples(
        method, tmp_path):
    """The run file's C_ff and <u u^H> are the means over the sampled states of |f_q|^2
    and u_q u_q^H with DESIGN 3.3's normalisation and transform (the mesh's lattice DFT,
    not a 2-D FFT of the vertex array), replayed here with a second solver of the same
    seed and computed from its snapshots; q = 0 stored as 0. (Spectra with the wrong
    norm, transform, q order or field fail; the symmetries below hold for any field.)"""
    scene = variant(method)
    r = oddmem.run(scene, tmp_path / "run.h5", progress=False)
    s, ff, uu, count = solvers.build(scene), 0.0, 0.0, 0
    for step in range(1, scene.run.steps + 1):
        s.step()
        if step % scene.run.sample_every == 0:
            fq, uq = fields_in_fourier(method, s.snapshot(), scene)
            ff = ff + np.abs(fq) ** 2
            uu = uu + uq[..., :, None] * uq[..., None, :].conj()
            count += 1
    assert count == r.n_samples
    ff, uu = ff / count, uu / count
    ff[0, 0], uu[0, 0] = 0.0, 0.0
    np.testing.assert_allclose(r.spectra["ff"], ff, rtol=1e-9, atol=1e-12 * ff.max())
    np.testing.assert_allclose(r.spectra["uu"], uu, rtol=1e-9, atol=1e-12 * np.abs(uu).max())


def test_stored_spectra_have_the_shape_and_symmetries_of_real_fields(method, tmp_path):
    """(ny, nx) / (ny, nx, 2, 2) on qx, qy; q = 0 set to 0; C_ff real, > 0 elsewhere and
    even in q (real fields; checked off the Nyquist lines, where -q is the stored q only
    up to a reciprocal vector that on the triangular lattice also shifts q_y); <u u^H>
    Hermitian with a positive diagonal; every block too."""
    scene = variant(method)
    r = oddmem.run(scene, tmp_path / "warm.h5", progress=False)
    nx, ny = scene.domain.n
    ff, uu = r.spectra["ff"], r.spectra["uu"]
    assert ff.shape == (ny, nx) and uu.shape == (ny, nx, 2, 2)
    assert r.blocks["ff"].shape == (10, ny, nx) and r.blocks["uu"].shape == (10, ny, nx, 2, 2)
    assert ff.dtype == np.float64 and uu.dtype == np.complex128
    assert ff[0, 0] == 0.0 and not uu[0, 0].any()
    nonzero = np.ones((ny, nx), bool)
    nonzero[0, 0] = False
    assert (ff[nonzero] > 0).all()
    # q -> -q: index k -> (-k) mod n on both axes
    flip = lambda a: np.roll(a[::-1, ::-1], 1, axis=(0, 1))
    inner = np.ix_(np.arange(ny) != ny // 2, np.arange(nx) != nx // 2)
    np.testing.assert_allclose(flip(ff)[inner], ff[inner], rtol=1e-10, atol=0)
    for x in (uu, r.blocks["uu"]):
        np.testing.assert_allclose(x, np.conj(np.swapaxes(x, -1, -2)), rtol=0,
                                   atol=1e-12 * np.abs(x).max())
    assert (uu[nonzero][:, [0, 1], [0, 1]].real > 0).all()
    assert np.isfinite(r.pressure)


def test_run_file_pressure_is_the_mean_of_pressure_at_the_samples(method, tmp_path):
    """The driver writes /spectra pressure = the mean of solver.pressure() over the
    sampled states (every sample_every steps): replayed here with a second solver of the
    same seed, step by step, it agrees to round-off of the summation order."""
    scene = variant(method, {"barostat": {"tau": 2.0}})
    r = oddmem.run(scene, tmp_path / "p.h5", progress=False)
    s, values = solvers.build(scene), []
    for step in range(1, scene.run.steps + 1):
        s.step()
        if step % scene.run.sample_every == 0:
            values.append(s.pressure())
    assert len(values) == r.n_samples and np.std(values) > 0
    assert r.pressure == pytest.approx(np.mean(values), rel=1e-12)
