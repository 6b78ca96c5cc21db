"""The zero-pressure barostat on the homogeneous strain (docs/spectral.md)."""
import numpy as np
import pytest

from spectral.solver import SpectralSolver

from ..scenes import SHEET
from ..stat_family import assert_family, family_p_values, mean_p_value

SCENE = SHEET.replace({"run.steps": 1, "run.seed": 2,
                       "barostat": {"target": 0.0, "tau": 2.0}})


def barostat_scene(sigma0, kT, target, K, A):
    """SCENE with the tension sigma0, kT, the barostat's target and the odd moduli set."""
    return SCENE.replace({"model.sigma0": sigma0, "model.K_odd": K, "model.A_odd": A,
                          "noise.kT": kT, "barostat.target": target})


def independent_pressure(s):
    """P = -tr<sigma>/2 of the stored state, computed here: tr sigma = 2 (lam + mu) tr u
    for any K_odd, A_odd (E_iikl and eps_ii vanish), tr u = 2 eps0 + sum_a <|grad f^a|^2>/2
    (the mean of grad u is zero), so P = -(lam + mu)(2 eps0 + sum_a <|grad f^a|^2>/2)
    - sigma0; the slopes from numpy's FFT of the real-space snapshot, without the
    Nyquist lines (spectral/grid.py: they are left out of the nonlinear terms)."""
    m, snap = s.scene.model, s.snapshot()
    f = snap["f"]
    ny, nx = f.shape[1:]
    kx = 2 * np.pi * np.fft.fftfreq(nx, d=s.grid.hx)
    ky = 2 * np.pi * np.fft.fftfreq(ny, d=s.grid.hy)
    fq = np.fft.fft2(f)
    fq[:, ny // 2, :] = 0.0
    fq[:, :, nx // 2] = 0.0
    gx = np.fft.ifft2(1j * kx[None, None, :] * fq).real
    gy = np.fft.ifft2(1j * ky[None, :, None] * fq).real
    slope2 = float(np.sum(np.mean(gx ** 2 + gy ** 2, axis=(1, 2))))
    return -(m.lam + m.mu) * (2 * float(snap["eps0"]) + slope2 / 2) - m.sigma0


def run_blocks(s, n_blocks, per_block, every=50):
    """Block means of the independently computed pressure of the stored state, sampled
    every `every` steps; each sample is also checked against the solver's own pressure
    (which step() computes from the state it starts from)."""
    means = []
    for _ in range(n_blocks):
        p = []
        for i in range(per_block):
            if i % every == 0:
                p.append(independent_pressure(s))
                s.step()
                assert s.pressure() == pytest.approx(p[-1], rel=1e-9, abs=1e-12)
            else:
                s.step()
        means.append(np.mean(p))
    return np.array(means)


@pytest.mark.parametrize("target", [0.0, 0.5, -0.3])
def test_barostat_drives_mean_pressure_to_target(target):
    """The mean of the pressure computed from the stored states (not the barostat's own
    number) equals the target, with odd moduli at target 0.5 (they drop out of the
    trace); one test at alpha = 1e-4."""
    odd = dict(K=0.8, A=0.5) if target == 0.5 else dict(K=0.0, A=0.0)  # one odd case
    s = SpectralSolver(barostat_scene(sigma0=0.0, kT=1.0, target=target, **odd))
    for _ in range(4000):  # 10 tau
        s.step()
    blocks = run_blocks(s, 20, 1000)
    assert_family(mean_p_value(blocks, target, "<P>"))
    err = blocks.std(ddof=1) / np.sqrt(blocks.size)
    # the fixed-box tension it removes is much larger than the residual
    fixed = SpectralSolver(barostat_scene(sigma0=0.0, kT=1.0, target=0.0, **odd)
                           .replace({"barostat": None}))
    for _ in range(2000):
        fixed.step()
    p_fixed = run_blocks(fixed, 1, 2000)[0]
    assert p_fixed < -20 * err  # a fixed box is under tension (negative pressure)


@pytest.mark.parametrize("acceleration, dt", [(None, 0.05),
                                              ({"reference": "bare", "max_factor": 4.0},
                                               0.0125)], ids=["plain", "accelerated"])
def test_nonzero_target_at_finite_temperature_sets_the_membrane_tension(acceleration, dt):
    """Target P = -0.3 at kT = 1e-5 (anharmonic corrections ~1e-5): the homogeneous
    stress the barostat holds is the tension -P, so the measured flexural spectrum is
    the exact kT / (area (kappa q^4 + 0.3 q^2)) at every q < 1 (one family at
    alpha = 1e-4 per case), and not the tension-free one. With Fourier acceleration
    (factors capped at 4, a = 4 at every q < 1, dt / 4: the same a dt as the plain run
    there, hence the same small bias of the explicit tension term) the statics are the
    same: the barostat's stress enters each mode's nonlinear term with its a dt; left
    at dt, the accelerated modes would feel a quarter of the tension."""
    target = -0.3
    s = SpectralSolver(barostat_scene(sigma0=0.0, kT=1e-5, target=target, K=0.0, A=0.0)
                       .replace({"run.dt": dt, "acceleration": acceleration}))
    if acceleration is not None:
        q2 = s.grid.q2()
        assert np.all(s.a_f[(q2 > 0) & (q2 < 1.0)] == 4.0)
    g = s.grid
    for _ in range(4000):  # 10 barostat times and > 10 slowest flexural times
        s.step()
    blocks = []
    for _ in range(24):
        acc = s.new_accumulator()
        for _ in range(600):
            s.step()
            s.accumulate(acc)
        blocks.append(s.full_spectra(acc, 600)[0])
    blocks = np.array(blocks)
    qx, qy = np.meshgrid(g.qx_full, g.qy_full)
    q2 = qx ** 2 + qy ** 2
    # |q| < 1: there the explicit (ETD) treatment of the barostat's stress biases C_ff
    # by about dt * 0.3 q^2 / 2 < 1 %, far below the errors (~5 %); at larger q it is not
    # negligible (measured: z ~ -3 at q ~ 2, dt = 0.05)
    keep = (q2 > 0) & (q2 < 1.0) & ((qx > 0) | ((qx == 0) & (qy > 0)))
    exact = 1e-5 / (g.area * (q2[keep] ** 2 - target * q2[keep]))
    assert_family(family_p_values(blocks[:, keep], exact, "C_ff"))
    tension_free = 1e-5 / (g.area * q2[keep] ** 2)
    ratio = blocks[:, keep].mean(0) / tension_free
    assert ratio.min() < 0.5  # the tension is there: at the smallest q C_ff is < half


def test_barostat_relaxes_homogeneous_stress_with_time_constant_tau():
    """At kT = 0 the mean pressure is exactly -(lam + mu) 2 eps0 - sigma0 and relaxes as
    exp(-t / tau) to the target: eps0 -> -(sigma0 + target) / (2 (lam + mu))."""
    sigma0, target, tau = 1.0, 0.2, 2.0
    s = SpectralSolver(barostat_scene(sigma0=sigma0, kT=0.0, target=target, K=0.0, A=0.0))
    p0 = -sigma0
    done = 0
    for n in (400, 800):
        for _ in range(n - done):
            s.step()
        done = n
        t = n * s.dt
        expected = target + (p0 - target) * np.exp(-(t - s.dt) / tau)
        assert abs(s.pressure() - expected) < 1e-9
    for _ in range(8000):
        s.step()
    assert abs(s.eps0 + (sigma0 + target) / 80.0) < 1e-9

