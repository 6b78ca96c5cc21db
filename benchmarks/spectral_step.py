"""Spectral solver cost per step: against the FFT-only cost of the transforms it does, and
against a straightforward numpy implementation of the same equations.

    python benchmarks/spectral_step.py [--threads 1 2] [--sizes 64 128 256 512]
                                       [--repeats 5] [--planner estimate]
                                       [--baseline DIR] [--variants] [--passes]

For each N and thread count (d_c = 1, even moduli lam = mu = 20, kT = 1, dealias 2x,
phonons slaved): the step at order 2 (the default) and order 1; the FFT-only time of the
transforms that step does (the solver's own pyfftw plans executed back to back, the same
number of times); the noise draw of one step alone (the step draws it row by row inside
its linear stage; before issue 14's counter-based noise: one numpy SFC64 call and the
Hermitian fix-up); the transforms per evaluation of the nonlinear terms; and the step of
`NumpyStep` below (exponential Euler, phonons not slaved, numpy.fft, one thread) timed in
the same run (load averages printed; OMP_WAIT_POLICY and GOMP_SPINCOUNT as
spectral/fft.py sets them unless set, for the baseline too: libgomp reads them once per
process, so before/after with threads > 1 and the baseline's own settings needs a
second process, e.g. OMP_WAIT_POLICY=PASSIVE for the code before session 7).
`--baseline DIR` also times an earlier copy of the solver, a package `spectral_base` in
DIR, e.g. made with

    mkdir -p /tmp/base && git archive <commit> spectral | tar -x -C /tmp/base &&
    mv /tmp/base/spectral /tmp/base/spectral_base

so that before and after come from one run on one machine. `--variants` adds, at
N = 128, the cost of odd moduli, the barostat, each dealiasing rule, phonons not slaved,
the harmonic-only path and d_c = 2 relative to the default. All timings are interleaved
(every configuration once per repeat) and the minimum over repeats is kept: this machine
is shared and noisy. Threads are FFTW's and numba's (`[run] threads`). `--passes` adds,
per N and thread count, the time of each transform and each pointwise pass of the
order-2 step (where the step's time beyond its transforms goes), and the floor that
sets for step / FFT-only: the ratio a step would have if it cost no more than its parts
timed alone.
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import os
import sys
import time

import numba
import numpy as np

import spectral.fft  # noqa: F401  (first: its OpenMP wait settings govern the process)
from oddmem.scene import Scene
from spectral import kernels as K

BASE = Scene.from_toml("""
[model]
lam = 20.0
mu = 20.0
kappa = 1.0
[noise]
kT = 1.0
[domain]
n = [32, 32]
[run]
dt = 0.002
steps = 1
[spectral]
planner = "estimate"
""")


def scene_of(n, threads=1, planner="estimate", changes=None):
    """BASE on an n x n grid with `threads`, the FFTW `planner` and `changes`."""
    return BASE.replace({"domain.n": [n, n], "run.threads": threads,
                         "spectral.planner": planner, **(changes or {})})


def make(package, scene, warm=20):
    solver_cls = importlib.import_module(f"{package}.solver").SpectralSolver
    s = solver_cls(scene)
    s.threads = scene.run.threads
    for _ in range(warm):
        s.step()
    return s


class NumpyStep:
    """The step a user would write: exponential Euler, x' = E x + dt phi1 N(x) + noise,
    N from numpy.fft on the 2x grid (strain and slopes back, stress and fluxes pointwise,
    s and fluxes forward: 5 + 5 transforms at d_c = 1), phonons not slaved. Uses the
    solver's own linear operators and noise factors."""

    def __init__(self, solver):
        s = solver
        self.s, g = s, s.grid
        self.m, self.noise = s.scene.model, s.scene.noise
        self.u, self.f = s.u.copy(), s.f.copy()
        kx, ky = g.derivative_wavenumbers()
        self.ikx, self.iky = 1j * kx[None, :], 1j * ky[:, None]
        self.M = (g.my, g.mx)
        half = g.ny // 2
        self.rows = np.r_[0:half, g.my - half + 1:g.my]
        self.src = np.r_[0:half, g.ny - half + 1:g.ny]
        self.band = np.zeros(g.shape_half, bool)
        self.band[self.src[:, None], np.arange(g.nx // 2)[None, :]] = True
        self.rng = np.random.default_rng(1)

    def pad(self, x):
        g = self.s.grid
        out = np.zeros(x.shape[:-2] + (g.my, g.mx // 2 + 1), complex)
        out[..., self.rows, : g.nx // 2] = x[..., self.src, : g.nx // 2]
        return out

    def truncate(self, x):
        g = self.s.grid
        out = np.zeros(x.shape[:-2] + g.shape_half, complex)
        out[..., self.src, : g.nx // 2] = x[..., self.rows, : g.nx // 2]
        return out

    def nonlinear(self, u, f):
        m, ikx, iky = self.m, self.ikx, self.iky
        spec = np.concatenate([ikx * u[:1], 0.5 * (iky * u[:1] + ikx * u[1:]), iky * u[1:],
                               ikx * f, iky * f]) * self.band
        sites = self.M[0] * self.M[1]
        e11, e12, e22, gx, gy = np.fft.irfft2(self.pad(spec), s=self.M) * sites
        s11, s12, s22 = 0.5 * gx * gx, 0.5 * gx * gy, 0.5 * gy * gy
        t11, t12, t21, t22 = stress(e11 + s11 + self.s.eps0, e12 + s12,
                                    e22 + s22 + self.s.eps0, m)
        out = np.fft.rfft2(np.array([s11, s12, s22, t11 * gx + t12 * gy,
                                     t21 * gx + t22 * gy])) / sites
        c11, c12, c21, c22 = stress(*self.truncate(out[:3]), m)
        fx, fy = self.truncate(out[3:])
        n_u = self.noise.D * np.array([ikx * c11 + iky * c21, ikx * c12 + iky * c22])
        n_f = self.noise.D_f * (ikx * fx + iky * fy)[None]
        return n_u * self.band, n_f * self.band

    def step(self):
        lu, lf = self.s.lin_u, self.s.lin_f
        n_u, n_f = self.nonlinear(self.u, self.f)
        z = self.rng.standard_normal((3,) + self.u.shape[1:] + (2,)).view(complex)[..., 0]
        self.u = (np.einsum("yxij,jyx->iyx", lu.E, self.u)
                  + self.s.dt * np.einsum("yxij,jyx->iyx", lu.phi1, n_u)
                  + np.einsum("yxij,jyx->iyx", lu.noise, z[:2]))
        self.f = lf.E * self.f + self.s.dt * lf.phi1 * n_f + lf.noise * z[2:]


def stress(e11, e12, e22, m):
    """sigma = C : e (paper Eq. 1), (s11, s12, s21, s22)."""
    tr = e11 + e22
    s11, s22, s12 = m.lam * tr + 2 * m.mu * e11, m.lam * tr + 2 * m.mu * e22, 2 * m.mu * e12
    dev = m.K_odd * (e22 - e11)
    return (s11 + 2 * m.K_odd * e12, s12 + dev - m.A_odd * tr, s12 + dev + m.A_odd * tr,
            s22 - 2 * m.K_odd * e12)


def check_numpy_step(package):
    """The numpy step's nonlinear terms equal the solver's unslaved ones (odd moduli)."""
    s = make(package, scene_of(32, changes={
        "model.K_odd": 0.7, "model.A_odd": -0.4, "spectral.slaved_phonons": False,
        "spectral.order": 1}), warm=30)
    ref = [np.zeros_like(s.u), np.zeros_like(s.f)]
    s.nonlinear_terms(s.u, s.f, ref)
    n_u, n_f = NumpyStep(s).nonlinear(s.u, s.f)
    err = max(np.abs(n_u - ref[0]).max() / np.abs(ref[0]).max(),
              np.abs(n_f - ref[1]).max() / np.abs(ref[1]).max())
    assert err < 1e-10, f"numpy step disagrees with the solver: {err:.2e}"


def transform_calls(s):
    """(plans executed per evaluation, real 2-D transforms per evaluation)."""
    if isinstance(s.transforms, tuple):  # this package: slopes and stresses
        G, S = s.transforms
        return [G.inverse, S.forward, S.inverse, G.forward], s.transforms_per_evaluation
    T, P = s.transforms, getattr(s, "slave_transforms", None)  # before issue 14
    calls, count = [T.inverse, T.forward], 2 * T.real.shape[0]
    if P is not None:
        calls += [P.forward, P.inverse]
        count += 2 * P.real.shape[0]
    return calls, count


def fft_only(s):
    calls, _ = transform_calls(s)
    evaluations = s.order

    def run():
        for _ in range(evaluations):
            for c in calls:
                c()
    return run


def timed(fn, threads, inner):
    """(wall, CPU) seconds per call. The process's CPU time does not count the time the
    process waits for a core, so on a loaded machine it is the better one-thread measure
    (with OMP_WAIT_POLICY=PASSIVE idle threads burn none); wall time is what threads buy."""
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(inner):
        fn()
    return (time.perf_counter() - t0) / inner, (time.process_time() - c0) / inner


def interleaved(jobs, repeats, chunk=0.02, budget=30.0, max_rounds=200):
    """jobs: {key: (fn, threads)} -> {key: (best wall, best CPU) seconds per call}.

    Each timing runs a job for about `chunk` seconds (calls per timing from one pilot
    call); a round times every job once, so drifts in the machine's load hit all alike;
    at least `repeats` rounds, more (up to max_rounds) while they fit in `budget`
    seconds. The minimum over rounds is kept: on a shared machine it is the estimate
    closest to an unloaded run."""
    pilot = {k: timed(fn, threads, 1)[0] for k, (fn, threads) in jobs.items()}
    inner = {k: max(1, int(chunk / t)) for k, t in pilot.items()}
    round_time = sum(inner[k] * pilot[k] for k in jobs)
    rounds = max(repeats, min(max_rounds, int(budget / round_time)))
    wall = {k: np.inf for k in jobs}
    cpu = {k: np.inf for k in jobs}
    for _ in range(rounds):
        for k, (fn, threads) in jobs.items():
            w, c = timed(fn, threads, inner[k])
            wall[k], cpu[k] = min(wall[k], w), min(cpu[k], c)
    return {k: (wall[k], cpu[k]) for k in jobs}


def size_table(n, packages, threads_list, planner, repeats):
    solvers, jobs = {}, {}
    for pkg in packages:
        for t in threads_list:
            for order in (2, 1):
                s = make(pkg, scene_of(n, t, planner, {"spectral.order": order}))
                solvers[pkg, t, order] = s
                jobs[pkg, t, order, "step"] = (s.step, t)
                jobs[pkg, t, order, "fft"] = (fft_only(s), t)
            jobs[pkg, t, "noise"] = (s._draw_noise, t)  # the same draw at either order
    ref = solvers[packages[-1], threads_list[0], 1]
    numpy_step = NumpyStep(ref)
    jobs["numpy"] = (numpy_step.step, 1)
    best = interleaved(jobs, repeats)
    rows = []
    for (pkg, t, order), s in solvers.items():
        step, fft = best[pkg, t, order, "step"], best[pkg, t, order, "fft"]
        rows.append((n, pkg, t, order, transform_calls(s)[1], step, fft, best[pkg, t, "noise"],
                     best["numpy"]))
    return rows


def print_rows(rows):
    """Wall-time table for every thread count, then the CPU-time table for one thread."""
    one = {(n, pkg, order): step[0] for n, pkg, t, order, _, step, *_ in rows if t == 1}
    print(f"{'N':>4} {'code':<13} {'thr':>3} {'ord':>3} {'FFTs/eval':>9} {'step ms':>9} "
          f"{'FFT ms':>8} {'step/FFT':>8} {'noise ms':>8} {'numpy ms':>9} {'step/numpy':>10} "
          f"{'1->2 thr':>8} | {'CPU: step':>9} {'FFT':>7} {'step/FFT':>8} {'noise':>7} "
          f"{'step/numpy':>10}")
    for n, pkg, t, order, count, step, fft, noise, numpy_t in rows:
        base = one.get((n, pkg, order))  # the one-thread row, if --threads has 1
        speedup = f"{base / step[0]:8.2f}" if t > 1 and base else f"{'':>8}"
        cpu = (f"{step[1] * 1e3:9.3f} {fft[1] * 1e3:7.3f} {step[1] / fft[1]:8.2f} "
               f"{noise[1] * 1e3:7.3f} {step[1] / numpy_t[1]:10.2f}" if t == 1 else "")
        print(f"{n:>4} {pkg:<13} {t:>3} {order:>3} {count:>9} {step[0] * 1e3:9.3f} "
              f"{fft[0] * 1e3:8.3f} {step[0] / fft[0]:8.2f} {noise[0] * 1e3:8.3f} "
              f"{numpy_t[0] * 1e3:9.3f} {step[0] / numpy_t[0]:10.2f} {speedup} | {cpu}",
              flush=True)


def variants_table(package, threads, planner, repeats):
    n = 128
    variants = {
        "plain even (2x, order 2)": {},
        "K_odd and A_odd": {"model.K_odd": 2.0, "model.A_odd": 1.0},
        "barostat": {"barostat": {"tau": 10.0}},
        "dealias 3/2": {"spectral.dealias": "3/2"},
        "dealias none": {"spectral.dealias": "none"},
        "order 1": {"spectral.order": 1},
        "phonons not slaved": {"spectral.slaved_phonons": False},
        "harmonic only": {"spectral.nonlinear": False},
        "codim 2": {"model.codim": 2},
    }
    solvers = {k: make(package, scene_of(n, threads, planner, v))
               for k, v in variants.items()}
    times = interleaved({k: (s.step, threads) for k, s in solvers.items()}, repeats)
    ref = times["plain even (2x, order 2)"][1]
    print(f"\nN = {n}, {package}, {threads} thread(s): CPU cost relative to the plain "
          "even run")
    print(f"{'variant':<26} {'step ms':>9} {'relative':>9}")
    for k, (_, t) in times.items():
        print(f"{k:<26} {t * 1e3:9.3f} {t / ref:9.2f}")


def pass_jobs(s):
    """{name: (fn, calls per order-2 step)}: the solver's transforms and passes, each
    timed alone (its arithmetic, not its cache state inside the step). The rest of the
    step (Python glue, cache misses between passes) is the step minus the sum of these;
    the step runs the noise draw fused into the linear stage's sweep."""
    G, S = s.transforms
    P, m, noise = s._passes, s.scene.model, s.scene.noise
    scale = 1.0 / G.sites
    a_u, a_f = s.scheme.stage
    sch, lin = s.scheme, s.scheme.linear
    given = dataclasses.replace(s._noise, mode=K.NOISE_GIVEN)  # z as it is: no draw
    jobs = {
        "slopes inverse (FFT)": (G.inverse, 2),
        "s forward (FFT)": (S.forward, 2),
        "stress inverse (FFT)": (S.inverse, 2),
        "fluxes forward (FFT)": (G.forward, 2),
        "fill_slopes": (lambda: P.fill_slopes(s.f, s.kx_d, s.ky_d, G.spec), 2),
        "membrane_strain": (lambda: P.membrane_strain(G.padded, S.padded, s.grid.mx), 2),
        "stress_spectrum": (lambda: P.stress_spectrum(
            S.spec, s.u, s.kx_d, s.ky_d, s.kx_parts, s.ky_pad, m.lam, m.mu, m.K_odd,
            m.A_odd, s.odd, s.eps0, scale, s.slaved, noise.D, s.scheme.nl[0]), 2),
        "flexural_flux": (lambda: P.flexural_flux(S.padded[:S.n_inverse], G.padded,
                                                  s.grid.mx), 2),
        "flexural_rhs": (lambda: P.flexural_rhs(G.spec, s.kx_d, s.ky_d, noise.D_f, scale,
                                                s.scheme.nl[1]), 2),
        "noise draw (alone)": (s._draw_noise, 1),
        "linear stage, no draw": (lambda: sch.linear_stage(s.u, s.f, sch.nl, given, a_u,
                                                          a_f), 1),
        "corrector": (lambda: sch.passes.correct(a_u, a_f, lin.u.phi2, lin.f.phi2, sch.nl[0],
                                                 sch.nl[1], sch.nl2[0], sch.nl2[1],
                                                 sch.dt), 1),
        "order-2 step": (s.step, 1),
    }
    return jobs


def passes_table(n, threads, planner, repeats):
    s = make("spectral", scene_of(n, threads, planner))
    jobs = pass_jobs(s)
    sch, (a_u, a_f) = s.scheme, s.scheme.stage
    fused = "linear stage, draw fused"  # as the step runs it: the parts above in one sweep
    jobs[fused] = (lambda: sch.linear_stage(s.u, s.f, sch.nl, s._noise, a_u, a_f), 1)
    best = interleaved({k: (fn, threads) for k, (fn, _) in jobs.items()}, repeats)
    col = 1 if threads == 1 else 0  # one thread: CPU time; more: wall time
    step = best["order-2 step"][col]
    print(f"\nN = {n}, {threads} thread(s), order-2 step, per pass "
          f"({'CPU' if col else 'wall'} time, ms)")
    print(f"{'pass':<24} {'per call':>9} {'calls':>5} {'per step':>9} {'of step':>8}")
    total = 0.0
    for k, (_, calls) in jobs.items():
        t = best[k][col]
        if k not in ("order-2 step", fused):
            total += calls * t
        print(f"{k:<24} {t * 1e3:9.3f} {calls:>5} {calls * t * 1e3:9.3f} "
              f"{calls * t / step:8.2f}")
    print(f"{'sum of the parts':<24} {'':>9} {'':>5} {total * 1e3:9.3f} "
          f"{total / step:8.2f}")
    ffts = sum(calls * best[k][col] for k, (_, calls) in jobs.items() if "(FFT)" in k)
    print(f"the passes alone cost {(total - ffts) / ffts:.2f} of the transforms: a step "
          f"that were nothing but its parts, each at the speed it has alone (warm "
          f"caches, no glue), would take {total / ffts:.2f}x its transforms")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 128, 256, 512])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--planner", default="estimate", choices=["estimate", "measure"])
    ap.add_argument("--baseline", help="directory holding a package spectral_base")
    ap.add_argument("--variants", action="store_true")
    ap.add_argument("--passes", action="store_true")
    args = ap.parse_args()
    importlib.import_module("spectral.fft")  # its OpenMP wait policy then holds for both
    packages = ["spectral"]
    if args.baseline:
        sys.path.insert(0, args.baseline)
        packages.insert(0, "spectral_base")
    for pkg in packages:
        check_numpy_step(pkg)
    print(f"threads (FFTW and numba): {args.threads}; cpu count {os.cpu_count()}; "
          f"numba max threads {numba.config.NUMBA_NUM_THREADS}; planner {args.planner}; "
          f"OMP_WAIT_POLICY {os.environ.get('OMP_WAIT_POLICY')}, "
          f"GOMP_SPINCOUNT {os.environ.get('GOMP_SPINCOUNT')}; "
          f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}")
    for n in args.sizes:
        print_rows(size_table(n, packages, args.threads, args.planner, args.repeats))
    print(f"load average at the end {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}")
    if args.variants:
        for pkg in packages:
            variants_table(pkg, args.threads[0], args.planner, args.repeats)
    if args.passes:
        for n in args.sizes:
            for t in args.threads:
                passes_table(n, t, args.planner, args.repeats)


if __name__ == "__main__":
    main()
