"""The spectral step at its FFT floor: the serial and the row-parallel variants of the
nonlinear passes give the same numbers, [run] threads = 1 and 2 give the same run, and the
slaved stress formed in the frame of each k equals the per-k 2x2 solve."""
import numba
import numpy as np
import pytest

import spectral.kernels as K
from oddmem.linear import elastic_tensor
from spectral.propagators import slaved_phonon_stress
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


@pytest.mark.parametrize("moduli", list(MODULI))
@pytest.mark.parametrize("dealias", ["2x", "none"])
def test_slaved_stress_in_the_frame_of_k_equals_the_per_k_solve(moduli, dealias):
    """Outside the band the kernel maps s to C : s plus the slaved phonons' stress with
    one fixed map in the frame of each k (C is rotation invariant, odd moduli included);
    against C : s plus `propagators.slaved_phonon_stress` (numpy, a 2x2 solve per k)
    for random complex s at every out-of-band k, to 1e-12."""
    sol = make(*MODULI[moduli], 1, dealias, slaved=True)
    g, m = sol.grid, sol.scene.model
    _, S = sol.transforms
    rng = np.random.default_rng(7)
    spec = rng.standard_normal(S.spec.shape) + 1j * rng.standard_normal(S.spec.shape)
    strain = spec[:3].copy()
    sol._passes.stress_spectrum(spec, np.zeros_like(sol.u), sol.kx_d, sol.ky_d, sol.kx_parts,
                                sol.ky_pad, m.lam, m.mu, m.K_odd, m.A_odd, sol.odd, 0.0,
                                1.0, True, 1.0, np.zeros_like(sol.u))
    slaved, out = slaved_phonon_stress(g, m.lam, m.mu, m.K_odd, m.A_odd)  # (My, Mxh, 4, 3)
    basis = np.zeros((3, 2, 2))  # s11, s12 = s21, s22
    basis[0, 0, 0] = basis[2, 1, 1] = 1.0
    basis[1, 0, 1] = basis[1, 1, 0] = 1.0
    elastic = np.einsum("ijkl,bkl->ijb", elastic_tensor(m.lam, m.mu, m.K_odd, m.A_odd),
                        basis).reshape(4, 3)
    expected = np.einsum("yxtb,byx->tyx", slaved + elastic, strain)
    stored = [0, 1, 2, 3] if spec.shape[0] == 4 else [0, 1, 3]  # t21 = t12 when A = 0
    got, want = spec[:, out], expected[stored][:, out]
    assert out.sum() > 0 and np.abs(want).max() > 1.0
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()


def test_the_step_benchmark_times_what_the_solver_runs():
    """benchmarks/spectral_step.py (the measurement in docs/spectral.md, Cost): its numpy
    step agrees with the solver's unslaved terms, its per-pass jobs call the solver's
    own buffers and kernels, and its FFT-only job executes 10 transforms per evaluation."""
    from benchmarks import spectral_step as bench
    bench.check_numpy_step("spectral")
    s = bench.make("spectral", bench.scene_of(16), warm=1)
    for fn, calls in bench.pass_jobs(s).values():
        assert calls in (1, 2)
        fn()
    assert bench.transform_calls(s)[1] == 10
    bench.fft_only(s)()
