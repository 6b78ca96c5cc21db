"""Measured time-step limit of the explicit nonlinear terms of the spectral solver.

    python benchmarks/spectral_dt_limit.py [--n 32] [--time 20]

For each (kappa/kT, lam = mu, odd moduli) the largest stable dt is bracketed by bisection
(a run is unstable when `check()` reports non-finite or runaway fields within --time
time units after starting flat, barostat on). The linear terms are exact, so the limit
comes from the explicit flexural flux d_i(sigma_ij d_j f): printed next to it is the
estimate dt_nl = 2 / (D_f sigma_rms q_max^2) with sigma_rms measured in a stable run.
"""
from __future__ import annotations

import argparse

import numpy as np

MODULI_KEYS = dict(lam="model.lam", mu="model.mu", kappa="model.kappa", K="model.K_odd",
                   A="model.A_odd")


def scene_of(dt, n, **moduli):
    """The base scene (kT = 1, barostat on, seed 4) with dt, an n x n grid and `moduli`
    (lam, mu, kappa, K, A) set."""
    from oddmem.scene import Scene
    base = Scene.from_toml("""
[model]
lam = 1.0
mu = 1.0
kappa = 1.0
[noise]
kT = 1.0
[domain]
n = [32, 32]
[run]
dt = 0.01
steps = 1
seed = 4
[barostat]
tau = 2.0
""")
    return base.replace({"run.dt": dt, "domain.n": [n, n],
                         **{MODULI_KEYS[k]: v for k, v in moduli.items()}})


def stable(dt, n, t_total, **moduli):
    from spectral.solver import SpectralSolver
    s = SpectralSolver(scene_of(dt, n, **moduli))
    steps = int(t_total / dt)
    for i in range(steps):
        s.step()
        if i % 50 == 0 and s.check():
            return False, s
    return s.check() is None, s


def rms_stress(s):
    """rms of sigma_11 = lam tr u + 2 mu u_11 over the grid, recomputed from the state."""
    g, m = s.grid, s.scene.model
    n = g.nx * g.ny

    def real(field_hat):
        return np.fft.irfft2(field_hat, s=(g.ny, g.nx)) * n

    dx, dy = 1j * g.kx[None, :], 1j * g.ky[:, None]
    gx, gy = real(dx * s.f[0]), real(dy * s.f[0])
    u11 = real(dx * s.u[0]) + 0.5 * gx ** 2 + s.eps0
    u22 = real(dy * s.u[1]) + 0.5 * gy ** 2 + s.eps0
    sig11 = m.lam * (u11 + u22) + 2 * m.mu * u11
    return float(np.sqrt(np.mean(sig11 ** 2)))


def limit(n, t_total, lo=1e-4, hi=0.2, iters=7, **moduli):
    ok_lo, s_lo = stable(lo, n, t_total, **moduli)
    if not ok_lo:
        return np.nan, np.nan
    for _ in range(iters):
        mid = np.sqrt(lo * hi)
        ok, s = stable(mid, n, t_total, **moduli)
        if ok:
            lo, s_lo = mid, s
        else:
            hi = mid
    q_max2 = (np.pi / s_lo.grid.hx) ** 2 + (np.pi / s_lo.grid.hy) ** 2
    return lo, 2.0 / (rms_stress(s_lo) * q_max2)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=32)
    ap.add_argument("--time", type=float, default=20.0)
    args = ap.parse_args()
    cases = [
        dict(kappa=1.0, lam=20.0, mu=20.0, K=0.0, A=0.0),
        dict(kappa=10.0, lam=20.0, mu=20.0, K=0.0, A=0.0),
        dict(kappa=100.0, lam=20.0, mu=20.0, K=0.0, A=0.0),
        dict(kappa=1.0, lam=5.0, mu=5.0, K=0.0, A=0.0),
        dict(kappa=1.0, lam=80.0, mu=80.0, K=0.0, A=0.0),
        dict(kappa=1.0, lam=20.0, mu=20.0, K=10.0, A=0.0),
        dict(kappa=1.0, lam=20.0, mu=20.0, K=0.0, A=10.0),
    ]
    print(f"n = {args.n}, kT = 1, run length {args.time} time units, barostat on, order 2")
    print(f"{'kappa/kT':>9} {'lam=mu':>7} {'K_odd':>6} {'A_odd':>6} {'dt_max':>9} "
          f"{'2/(sig q^2)':>12}")
    for c in cases:
        dt_max, est = limit(args.n, args.time, **c)
        print(f"{c['kappa']:9g} {c['lam']:7g} {c['K']:6g} {c['A']:6g} {dt_max:9.2e} "
              f"{est:12.2e}")


if __name__ == "__main__":
    main()
