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
from tests.scenes import variant
from tests.toy_method import TOY

METHODS = sorted(solvers.REGISTRY)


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
    s.step()
    s.accumulate(acc)
    assert acc["pressure"][0] == s.pressure()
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
