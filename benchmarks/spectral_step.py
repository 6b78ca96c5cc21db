"""Spectral solver cost per step against the FFT-only cost of the same transforms.

    python benchmarks/spectral_step.py [--threads 1] [--sizes 64 128 256] [--repeats 5]

Prints, for each N (d_c = 1, default dealiasing 2x, default order 2): time per step, the
time of the step's FFTs alone (the same pyfftw plans, executed back to back in the same
run), their ratio and steps/s; then, at N = 128, the cost of odd terms, the barostat,
each dealiasing option, order 1, phonons not slaved (`[spectral] slaved_phonons`), the
harmonic-only path and d_c = 2 relative to the plain even run. Times are the minimum over repeats (this machine is shared and noisy).
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

BASE = """
[model]
lam = 20.0
mu = 20.0
kappa = 1.0
K_odd = {K}
A_odd = {A}
codim = {dc}
[noise]
kT = 1.0
[domain]
n = [{n}, {n}]
[run]
dt = 0.002
steps = 1
threads = {threads}
[spectral]
dealias = "{dealias}"
order = {order}
nonlinear = {nl}
slaved_phonons = {slaved}
{barostat}
"""


def make(n, threads, K=0.0, A=0.0, dc=1, dealias="2x", order=2, nl="true", barostat="",
         slaved="true"):
    from oddmem.scene import parse_scene
    from spectral.solver import SpectralSolver
    text = BASE.format(n=n, threads=threads, K=K, A=A, dc=dc, dealias=dealias, order=order,
                       nl=nl, barostat=barostat, slaved=slaved)
    s = SpectralSolver(parse_scene(text))
    for _ in range(20):
        s.step()
    return s


def best_time(fn, reps, inner):
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        best = min(best, (time.perf_counter() - t0) / inner)
    return best


def fft_only(s):
    plans = [t for t in (s.transforms, s.slave_transforms) if t is not None]
    evaluations = s.order

    def run():
        for _ in range(evaluations):
            for t in plans:
                t.inverse()
                t.forward()
    return run


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 128, 256])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"threads (FFTW and numba): {args.threads}; cpu count {os.cpu_count()}")
    print(f"{'N':>5} {'step ms':>9} {'FFT ms':>9} {'ratio':>6} {'steps/s':>9}")
    for n in args.sizes:
        s = make(n, args.threads)
        inner = max(3, int(2e5 / (n * n)))
        fft = fft_only(s)
        t_step = t_fft = np.inf
        for _ in range(args.repeats):  # alternate, so load changes hit both alike
            t_step = min(t_step, best_time(s.step, 1, inner))
            t_fft = min(t_fft, best_time(fft, 1, inner))
        print(f"{n:>5} {t_step * 1e3:9.3f} {t_fft * 1e3:9.3f} {t_step / t_fft:6.2f} "
              f"{1 / t_step:9.1f}")
    n = 128
    variants = {
        "plain even (2x, order 2)": {},
        "K_odd and A_odd": {"K": 2.0, "A": 1.0},
        "barostat": {"barostat": "[barostat]\ntau = 10.0"},
        "dealias 3/2": {"dealias": "3/2"},
        "dealias none": {"dealias": "none"},
        "order 1": {"order": 1},
        "phonons not slaved": {"slaved": "false"},
        "harmonic only": {"nl": "false"},
        "codim 2": {"dc": 2},
    }
    inner = max(3, int(2e5 / (n * n)))
    solvers = {k: make(n, args.threads, **v) for k, v in variants.items()}
    times = {k: np.inf for k in variants}
    for _ in range(args.repeats):  # interleaved, so drifts in machine load hit all alike
        for k, s in solvers.items():
            times[k] = min(times[k], best_time(s.step, 1, inner))
    ref = times["plain even (2x, order 2)"]
    print(f"\nN = {n}: cost relative to the plain even run")
    print(f"{'variant':<26} {'step ms':>9} {'relative':>9}")
    for k, t in times.items():
        print(f"{k:<26} {t * 1e3:9.3f} {t / ref:9.2f}")


if __name__ == "__main__":
    main()
