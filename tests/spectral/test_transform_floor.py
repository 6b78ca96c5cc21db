"""The nonlinear terms at their transform floor. The restructured evaluation
(stress formed in Fourier space, 4 d_c + 6 transforms, +1 with A_odd) against the
evaluation it replaced (tests/spectral/reference_nonlinear.py, numpy), for random fields,
even and odd moduli, d_c = 1 and 2, every dealiasing rule, phonons slaved or not."""
import numpy as np
import pytest

from spectral.solver import SpectralSolver

from ..scenes import COLD

from .reference_nonlinear import old_nonlinear_terms

SCENE = COLD.replace({"noise.D": 0.7, "noise.D_f": 1.3, "domain.n": [24, 20]})


def make(K, A, dc, dealias, slaved, nx=24, ny=20):
    return SpectralSolver(SCENE.replace({
        "model.K_odd": K, "model.A_odd": A, "model.codim": dc, "domain.n": [nx, ny],
        "domain.length": [nx * 1.1, ny * 0.9], "spectral.dealias": dealias,
        "spectral.slaved_phonons": slaved}))


def random_state(solver, seed):
    """Fields with the Hermitian symmetry of real fields, slopes and strains ~ 0.3."""
    g = solver.grid
    rng = np.random.default_rng(seed)
    n = g.nx * g.ny
    u = np.fft.rfft2(rng.standard_normal((2, g.ny, g.nx))) / n
    f = np.fft.rfft2(rng.standard_normal((solver.dc, g.ny, g.nx))) / n
    return u, f


MODULI = {"even": (0.0, 0.0), "K_odd": (0.8, 0.0), "odd": (0.4, -0.9)}


@pytest.mark.parametrize("dealias", ["2x", "3/2", "none"])
@pytest.mark.parametrize("slaved", [True, False])
@pytest.mark.parametrize("moduli", list(MODULI))
@pytest.mark.parametrize("dc", [1, 2])
def test_nonlinear_terms_equal_the_previous_evaluation(dealias, slaved, moduli, dc):
    """Same N_u, N_f to 1e-12 of their largest entry (exact arithmetic gives the same
    numbers: only the order of the roundoff differs), with the barostat's eps0 too."""
    s = make(*MODULI[moduli], dc, dealias, slaved)
    u, f = random_state(s, seed=dc * 7 + len(moduli))
    s.eps0 = -0.037
    out = [np.zeros_like(u), np.zeros_like(f)]
    tr_s = s.nonlinear_terms(u, f, out)
    ref_u, ref_f = old_nonlinear_terms(s, u, f, eps0=s.eps0)
    for new, ref in ((out[0], ref_u), (out[1], ref_f)):
        assert np.abs(ref).max() > 1e-3
        assert np.abs(new - ref).max() <= 1e-12 * np.abs(ref).max()
    g = s.grid
    kx, ky = g.derivative_wavenumbers()
    band = np.ones(g.shape_half)  # the nonlinear terms leave the Nyquist lines out
    band[g.ny // 2], band[:, -1] = 0.0, 0.0
    slopes2 = (band * g.half_weights() * (kx[None, :] ** 2 + ky[:, None] ** 2)
               * np.abs(f) ** 2).sum()
    assert tr_s == pytest.approx(0.5 * slopes2, rel=1e-12)  # tr<s> = <|grad f|^2> / 2


@pytest.mark.parametrize("moduli,dc,expected", [("even", 1, 10), ("odd", 1, 11),
                                                ("K_odd", 1, 10), ("even", 2, 14),
                                                ("odd", 2, 15)])
def test_an_evaluation_executes_the_minimal_transform_set(moduli, dc, expected):
    """Count the fields that actually go through FFTW in one evaluation: 2 d_c slopes
    back, s forward (3), the stress back (3, or 4 when A_odd makes it antisymmetric),
    the fluxes forward (2 d_c). Slaving the phonons costs no transform."""
    s = make(*MODULI[moduli], dc, "2x", slaved=True)
    count = [0]
    for t in s.transforms:
        for name, fields in (("forward", t.n_forward), ("inverse", t.n_inverse)):
            plan = getattr(t, name)

            def counted(plan=plan, fields=fields):
                count[0] += fields
                plan()
            setattr(t, name, counted)
    u, f = random_state(s, seed=3)
    s.nonlinear_terms(u, f, [np.zeros_like(u), np.zeros_like(f)])
    assert count[0] == expected == s.transforms_per_evaluation


def test_compile_notice_speaks_once_and_only_when_it_is_slow(monkeypatch):
    import io
    import time

    from oddmem.driver import CompileNotice
    monkeypatch.setattr(CompileNotice, "announced", False)
    fast = io.StringIO()
    with CompileNotice("spectral", after=0.5, stream=fast):
        pass
    with CompileNotice("mesh", enabled=False, after=0.0, stream=fast):
        time.sleep(0.05)
    assert fast.getvalue() == ""
    slow = io.StringIO()
    for _ in range(2):  # building the solver, then its first step: one line in all
        with CompileNotice("mesh", after=0.05, stream=slow):
            time.sleep(0.3)
    assert slow.getvalue() == "oddmem: compiling numba kernels (first run only, ~30 s)...\n"


def test_openmp_threads_sleep_when_idle_unless_the_user_chose():
    """numba and pyFFTW bring two OpenMP runtimes; long-spinning idle threads of one
    starve the other, threads that sleep at once make every parallel region wake them
    (docs/spectral.md, Threads). spectral.fft sets a short spin and then sleep, before
    either loads, in a fresh interpreter; a user's setting is kept."""
    import os
    import subprocess
    import sys
    code = ("import spectral.fft, os; "
            "print(os.environ['OMP_WAIT_POLICY'], os.environ.get('GOMP_SPINCOUNT'))")
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}

    def policy(**given):
        out = subprocess.run([sys.executable, "-c", code], env={**env, **given},
                             capture_output=True, text=True, check=True)
        return out.stdout.split()
    assert policy() == ["PASSIVE", "2000"]  # asleep after a short spin
    assert policy(OMP_WAIT_POLICY="ACTIVE") == ["ACTIVE", "None"]
    assert policy(OMP_WAIT_POLICY="PASSIVE") == ["PASSIVE", "None"]
    assert policy(GOMP_SPINCOUNT="0") == ["PASSIVE", "0"]
