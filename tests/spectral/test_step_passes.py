"""Issue 14 (step at its FFT floor): the serial and the row-parallel variants of the
nonlinear passes give the same numbers, [run] threads = 1 and 2 give the same run, and the
closed-form slaved stress of even moduli equals the general 2x2 solve."""
import numba
import numpy as np
import pytest

import spectral.kernels as K
from spectral.solver import SpectralSolver

from .test_transform_floor import MODULI, SCENE, make, random_state


def evaluate(solver, passes, u, f):
    solver._passes = passes
    out = [np.zeros_like(u), np.zeros_like(f)]
    tr_s = solver.nonlinear_terms(u, f, out)
    return out, tr_s


@pytest.mark.parametrize("moduli,dc,dealias", [("even", 1, "2x"), ("odd", 2, "2x"),
                                               ("K_odd", 1, "3/2")])
def test_serial_and_parallel_passes_agree_bitwise(moduli, dc, dealias):
    """The same arithmetic in the same order: identical bits, not merely close (on as
    many numba threads as NUMBA_NUM_THREADS allows)."""
    s = make(*MODULI[moduli], dc, dealias, slaved=True)
    u, f = random_state(s, seed=11)
    serial, tr_serial = evaluate(s, K.nonlinear_passes(dc, parallel=False), u, f)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    try:
        par, tr_par = evaluate(s, K.nonlinear_passes(dc, parallel=True), u, f)
    finally:
        numba.set_num_threads(1)
    assert np.array_equal(serial[0], par[0]) and np.array_equal(serial[1], par[1])
    assert tr_serial == tr_par


def test_the_two_variants_are_cached_apart():
    """numba's cache key holds the bytecode and the closure cells, not the parallel
    flag: the variants must differ in their cells, or one would load the other's code."""
    serial, par = K.nonlinear_passes(1, False), K.nonlinear_passes(1, True)
    for a, b in zip(serial, par):
        assert a is not b
        cells = [[c.cell_contents for c in fn.py_func.__closure__] for fn in (a, b)]
        assert cells[0] != cells[1]


def test_one_and_two_threads_give_the_same_run():
    """Ten noisy order-2 steps with odd moduli and the barostat: FFTW's and numba's
    threads change only the order of roundoff (1e-12 of the field's largest entry)."""
    runs = []
    for threads in (1, 2):
        s = SpectralSolver(SCENE.replace({
            "model.K_odd": 0.5, "model.A_odd": 0.3, "noise.kT": 0.05, "domain.n": [32, 32],
            "run.threads": threads, "run.seed": 4, "barostat": {"tau": 1.0}}))
        assert s._passes is K.nonlinear_passes(1, parallel=threads > 1)
        for _ in range(10):
            s.step()
        runs.append(s)
    one, two = runs
    for a, b in ((one.u, two.u), (one.f, two.f)):
        assert np.abs(a).max() > 1e-4
        assert np.abs(a - b).max() <= 1e-12 * np.abs(a).max()
    assert two.eps0 == pytest.approx(one.eps0, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("dealias", ["2x", "none"])
def test_closed_form_slaved_stress_equals_the_2x2_solve(dealias):
    """Even moduli: Y (P : s) P (the transverse projector P, 2-D Young modulus Y) against
    the general per-k solve of `slaved_phonon_map`, which the kernel uses for odd moduli
    (here forced with odd = True and K = A = 0)."""
    s = make(0.0, 0.0, 1, dealias, slaved=True)
    u, f = random_state(s, seed=5)
    G, S = s.transforms
    P, m = s._passes, s.scene.model
    P.fill_slopes(f, s.kx_d, s.ky_d, G.spec)
    G.inverse()
    P.membrane_strain(G.padded, S.padded, s.grid.mx)
    S.forward()
    spectra = []
    for odd in (False, True):
        spec, nl_u = S.spec.copy(), np.zeros_like(u)
        P.stress_spectrum(spec, u, s.kx_d, s.ky_d, s.kx_pad, s.ky_pad, m.lam, m.mu, 0.0,
                          0.0, odd, 0.0, 1.0 / G.sites, True, 1.0, nl_u)
        spectra.append(spec)
    closed, solved = spectra
    assert np.abs(closed - solved).max() <= 1e-13 * np.abs(solved).max()
