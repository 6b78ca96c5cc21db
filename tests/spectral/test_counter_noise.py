"""The spectral step draws its noise from the counter-based stream shared with the mesh
(oddmem.counter_noise), row by row inside the linear stage (spectral.kernels
`linear_passes`).

* With numpy SFC64 noise fed in (SFC64 normals + a Hermitian fix-up, rebuilt here), the
  step reproduces the trajectories recorded with that noise to rounding
  (tests/data/spectral_sfc64_trajectories.npz, recorded on a Xeon by the code that drew
  SFC64 noise itself, at commit 900c9c2): the noise source is the only thing the counter
  stream changed, not the nonlinear terms, the linear stage, the corrector, the barostat
  or the acceleration factors. The tolerance and how it was measured are those of
  tests/test_recorded_trajectories.py (measured on an AMD EPYC against the Xeon's
  record: at most 7 ulps of the scale in bounded cases, 330 in the order-2 measured-
  acceleration case, whose rounding grows 285-fold; within 3 % of the tolerance).
* The noise of a step depends only on (key, step): threads = 1 and 2 give bitwise the same
  noisy run, a resume from a checkpoint is bitwise the uninterrupted run, and the serial
  and the parallel kernels write the same bits.
* The normals have the statistics the exact OU step needs, per mode class.

Statistical checks: 4.5 standard errors each (two-sided false-alarm rate 7e-6 per check,
< 1e-4 for the file's 12 checks; seeded, so a failure is a change of the generator, not
bad luck).
"""
from __future__ import annotations

from pathlib import Path

import numba
import numpy as np
import pytest

import spectral.kernels as K
from oddmem.rng import stream
from spectral.solver import SpectralSolver

from ..test_recorded_trajectories import (CASES, CHUNKS, assert_matches_to_rounding, record,
                                         trajectory)
from .test_transform_floor import SCENE

OLD = Path(__file__).parents[1] / "data" / "spectral_sfc64_trajectories.npz"
Z_SIGMA = 4.5


def sfc64_noise(rng, z):
    """numpy SFC64 normals into z's float64 view, then the Hermitian fix-up of the kx = 0
    and Nyquist columns (the draw of the code that recorded OLD)."""
    rng.standard_normal(out=z.view(np.float64))
    ny = z.shape[1]
    for col in (0, z.shape[2] - 1):
        z[:, ny - ny // 2 + 1:, col] = np.conj(z[:, ny // 2 - 1:0:-1, col])
        z[:, 0, col] = np.sqrt(2.0) * z[:, 0, col].real
        z[:, ny // 2, col] = np.sqrt(2.0) * z[:, ny // 2, col].real


def old_trajectory(scene, before_chunk=None):
    """`test_recorded_trajectories.trajectory` with SFC64 noise fed to the step."""
    solver = SpectralSolver(scene)
    rng = stream(scene.run.seed, (scene.run.stream,))
    solver._noise.mode = K.NOISE_GIVEN

    def advance(n):
        for _ in range(n):
            sfc64_noise(rng, solver._z)
            solver.step()
    return record(solver, advance, before_chunk)


SPECTRAL_CASES = sorted(c for c in CASES if c.startswith("spectral"))


@pytest.fixture(scope="module")
def old_reference():
    with np.load(OLD) as z:
        return {name: z[name] for name in z.files}


@pytest.mark.parametrize("case", SPECTRAL_CASES)
def test_sfc64_noise_fed_in_matches_its_recorded_trajectory_to_rounding(case, old_reference):
    want = {k.split(":", 1)[1]: v for k, v in old_reference.items()
            if k.split(":", 1)[0] == case}
    assert want
    assert_matches_to_rounding(case, want, lambda hook: old_trajectory(CASES[case], hook))


def test_the_counter_noise_trajectory_differs_from_the_sfc64_one_only_through_the_noise(old_reference):
    """The regenerated scheme_trajectories.npz is a new noise realisation: same keys and
    shapes, other numbers (the new trajectory is what the solver now gives:
    test_recorded_trajectories). And the step is a function of its normals alone: the new
    stream's own normals, drawn outside the step and fed in through the path the old ones
    take above (NOISE_GIVEN), give the free run bitwise; so with the old normals fed in
    giving the old trajectory, the two references differ only through the noise."""
    scene = CASES["spectral_order2"]
    got = trajectory(scene)
    old = {k.split(":", 1)[1]: v for k, v in old_reference.items()
           if k.split(":", 1)[0] == "spectral_order2"}
    assert set(got) == set(old) and all(got[k].shape == old[k].shape for k in old)
    assert not np.array_equal(got["1/u"], old["1/u"])
    free, fed = SpectralSolver(scene), SpectralSolver(scene)
    fed._noise.mode = K.NOISE_GIVEN
    for _ in range(sum(CHUNKS)):
        free.step()
        fed._draw_noise()
        fed.step()
    assert np.array_equal(free.u, got["1/u"]) and np.array_equal(free.f, got["1/f"])
    assert np.array_equal(fed.u, free.u) and np.array_equal(fed.f, free.f)
    assert fed.eps0 == free.eps0


def noisy_scene(threads=1, n=32):
    return SCENE.replace({
        "model.K_odd": 0.5, "model.A_odd": 0.3, "noise.kT": 0.05, "domain.n": [n, n],
        "run.threads": threads, "run.seed": 4, "barostat": {"tau": 1.0}})


def run(solver, steps):
    for _ in range(steps):
        solver.step()
    return solver


def test_one_and_two_threads_give_bitwise_the_same_noisy_run():
    """Ten noisy order-2 steps with odd moduli and the barostat on 32 x 32: counter-based
    noise, row-parallel passes that compute what the serial ones do, and FFTW's threaded
    plans (estimate; the same codelets on this machine kind) give identical bits."""
    one, two = run(SpectralSolver(noisy_scene(1)), 10), run(SpectralSolver(noisy_scene(2)), 10)
    assert two.scheme.passes is K.linear_passes(True)
    assert np.abs(one.f).max() > 1e-4 and np.abs(one.u).max() > 1e-5
    assert np.array_equal(one.u, two.u) and np.array_equal(one.f, two.f)
    assert one.eps0 == two.eps0


def test_resume_from_a_checkpoint_is_bitwise_the_uninterrupted_run():
    """The checkpoint holds the key and the step, no generator state; an old checkpoint
    (numpy SFC64 state) is read with a warning and continues on the counter stream of its
    step, which is then the same as the new code's uninterrupted run."""
    whole = run(SpectralSolver(noisy_scene()), 9)
    first = run(SpectralSolver(noisy_scene()), 4)
    arrays, attrs = first.state()
    assert attrs["rng"]["kind"] == "splitmix64-counter-ziggurat"
    assert attrs["rng"]["position"] == 4 * first._noise_per_step
    resumed = SpectralSolver(noisy_scene())
    resumed.set_state(arrays, attrs)
    run(resumed, 5)
    old = SpectralSolver(noisy_scene())
    sfc64 = dict(attrs, rng={"bit_generator": "SFC64", "state": {"state": [1, 2, 3, 4]}})
    with pytest.warns(UserWarning, match="SFC64 noise state"):
        old.set_state(arrays, sfc64)
    run(old, 5)
    for other in (resumed, old):
        assert np.array_equal(other.u, whole.u) and np.array_equal(other.f, whole.f)
        assert other.eps0 == whole.eps0


def test_serial_and_parallel_draws_agree_bitwise_and_the_step_uses_the_draw():
    s = SpectralSolver(noisy_scene())
    n = s._noise
    draws = []
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    try:
        for parallel in (False, True):
            K.linear_passes(parallel).draw_noise(n.z, n.zr, n.miss, n.key, np.uint64(12345))
            draws.append(n.z.copy())
    finally:
        numba.set_num_threads(1)
    assert np.array_equal(*draws)
    s._draw_noise()  # the noise of the next step, alone
    alone = s._z.copy()
    s._z[...] = 0.0
    s.step()  # draws the same numbers inside its linear stage
    assert np.array_equal(s._z, alone)


def test_the_serial_and_parallel_linear_passes_are_cached_apart():
    serial, par = K.linear_passes(False), K.linear_passes(True)
    for a, b in zip(serial, par):
        cells = [[c.cell_contents for c in fn.py_func.__closure__] for fn in (a, b)]
        assert a is not b and cells[0] != cells[1]


def within(x, expected, standard_error):
    return abs(x - expected) < Z_SIGMA * standard_error


def test_counter_noise_statistics_per_mode_class():
    """1500 steps of a 16 x 16 grid, d_c = 1 (3 fields): general modes have independent
    real and imaginary parts N(0, 1); the rows ky > ny/2 of the kx = 0 and Nyquist columns
    are exactly the conjugates of rows ny - ky; the four self-conjugate modes per field
    are real N(0, 2); successive steps, neighbouring modes and the harmonic initial
    state's draw (the second key) are uncorrelated with a step's noise."""
    from scipy import stats
    s = SpectralSolver(SCENE.replace({"domain.n": [16, 16], "noise.kT": 1.0,
                                      "run.seed": 21}))
    steps = 1500
    ny, nxh = s._z.shape[1:]
    z = np.empty((steps,) + s._z.shape, complex)
    for k in range(steps):
        s._draw_noise(step=k)
        z[k] = s._z
    cols = [0, nxh - 1]
    general = np.ones((ny, nxh), bool)
    general[:, cols] = False
    general[1:ny // 2, cols] = True  # one of each conjugate pair
    mirror = np.zeros((ny, nxh), bool)
    mirror[ny // 2 + 1:, cols] = True
    selfconj = np.zeros((ny, nxh), bool)
    selfconj[np.ix_([0, ny // 2], cols)] = True
    assert np.array_equal(z[:, :, ny // 2 + 1:, cols],
                          np.conj(z[:, :, ny // 2 - 1:0:-1, cols]))
    assert np.all(z[:, :, selfconj].imag == 0.0)
    g = z[:, :, general]
    for part in (g.real.ravel(), g.imag.ravel()):
        n = part.size
        assert within(part.mean(), 0.0, 1 / np.sqrt(n))
        assert within(part.var(), 1.0, np.sqrt(2 / n))
    assert stats.kstest(g.real.ravel(), "norm").pvalue > 1e-4
    sc = z[:, :, selfconj].real.ravel()
    assert within(sc.mean(), 0.0, np.sqrt(2 / sc.size))
    assert within(sc.var() / 2, 1.0, np.sqrt(2 / sc.size))
    n_pairs = g[1:].real.size
    assert within(np.mean(g[1:].real * g[:-1].real), 0.0, 1 / np.sqrt(n_pairs))  # steps
    assert within(np.mean(g.real * g.imag), 0.0, 1 / np.sqrt(g.real.size))     # re, im
    assert within(np.mean(z[:, 0, 1:, 1:].real * z[:, 0, 1:, :-1].real), 0.0,
                  1 / np.sqrt(z[:, 0, 1:, 1:].size))                            # kx, kx + 1
    assert within(np.mean(z[:, 0, 1:, 1:-1].real * z[:, 1, 1:, 1:-1].real), 0.0,
                  1 / np.sqrt(z[:, 0, 1:, 1:-1].size))                          # fields
    s._draw_noise(s._start_key, 0)
    start = s._z[:, general]
    assert within(np.mean(start.real * z[0][:, general].real), 0.0,
                  1 / np.sqrt(start.size))
