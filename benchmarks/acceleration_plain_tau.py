"""The plain tau_ff at q_min on large sheets, measured (issue 13): a plain chain started
from an equilibrated configuration, with a measured lower bound where it is too short.

    python benchmarks/acceleration_plain_tau.py --n 72 --cpu-minutes 20 --out RUN.npz
    python benchmarks/acceleration_plain_tau.py --n 72 --out RUN.npz --resume   # go on
    python benchmarks/acceleration_plain_tau.py --method spectral --n 32 --every 10 --out RUN.npz
    python benchmarks/acceleration_plain_tau.py --analyse RUN.npz [RUN2.npz ...]

Spectral (`--method spectral`): the scene, plain dt and accelerated start of
benchmarks/acceleration.py (kT/kappa = 1: measured factors, 8000 steps at 7.8e-5, then the
plain step at 2.6e-3, barostat tau 2), both q_min modes (q, 0) and (0, q) recorded; rho is
their mean; no --resume.

The sheet, dt and sampling are those of benchmarks/acceleration_mesh.py (plain dt = 0.5
of the linear limit, kT/kappa = 1, zero-pressure barostat tau = 1). The plain chain would
need ~1e5 to 1e6 steps to forget its start, so it starts from the end of an accelerated run
of the same scene (that benchmark's accelerated row: measured factors, 40000 steps), whose
modes at q_min are equilibrated in a few hundred steps (its tau_ff); positions and box
scale are copied, the plain dynamics then runs for `--cpu-minutes` of CPU time, recording
|f_q|^2 at q_min = (2 pi / n, 0) (the only mode of that |q| on the n x n lattice; its
conjugate is the same number) every `--every` steps. The chain is checkpointed to --out
every `--checkpoint` CPU seconds (positions, noise, box, step: resume is bitwise).

Analysis (`summary`): tau_ff in steps by emcee.autocorr.integrated_time (with the chain
length in units of it: emcee asks for >= 50), and a measured lower bound: with rho(t) the
normalised autocorrelation function of the chain (emcee.autocorr.function_1d), T_e the
first lag where rho < 1/e (or the longest lag shown, T_max = length / 3, if it never is),
tau_int >= 1 + 2 sum_{t <= T_e} rho(t) for any relaxation with rho >= 0, which is the
case for a mode relaxing monotonically; rho estimated from a chain only a few tau long is
biased low (the chain's own mean is subtracted), so the bound is conservative.
"""
from __future__ import annotations

import argparse
import logging
import os
import time
import warnings

import numpy as np
from emcee.autocorr import function_1d, integrated_time

import acceleration as spectral_bench
from acceleration_mesh import dt_of, scene
from mesh.solver import MeshSolver

logging.getLogger("emcee").setLevel(logging.ERROR)  # the short-chain warning: summary says it
KT = 1.0
ACCELERATED_EQUILIBRATE = 40_000  # benchmarks/acceleration_mesh.py FULL, accelerated rows


def equilibrated_plain_solver(n, seed):
    """A plain MeshSolver at the benchmark's plain dt, in the state an accelerated run of
    ACCELERATED_EQUILIBRATE steps ends in."""
    fast = MeshSolver(scene(n, KT, dt_of(n, KT, True), True, seed, ACCELERATED_EQUILIBRATE))
    fast.advance(ACCELERATED_EQUILIBRATE)
    plain = MeshSolver(scene(n, KT, dt_of(n, KT, False), False, seed + 1, 0))
    plain.pos[...] = fast.pos
    plain.box_scale = fast.box_scale
    return plain


def equilibrated_plain_spectral(n):
    """A plain SpectralSolver (benchmarks/acceleration.py, kT/kappa = 1) in the state its
    accelerated run of 8000 equilibration steps ends in, and a function giving the two
    |f_q|^2 at q_min."""
    dt_plain, dt_fast, reference, _, _ = spectral_bench.CASES.get((n, KT), spectral_bench.CASES[(32, KT)])
    fast = spectral_bench.build(n, KT, dt_fast, reference, 8000)
    for _ in range(8000):
        fast.step()
    plain = spectral_bench.build(n, KT, dt_plain, None, 0)
    plain.u[...], plain.f[...] = fast.u, fast.f
    plain.eps0, plain._pressure = fast.eps0, fast._pressure
    return plain, lambda s: (abs(s.f[0, 0, 1]) ** 2, abs(s.f[0, 1, 0]) ** 2)


def run_spectral(args):
    """The spectral chain: one Python call per step (about 0.4-10 ms each)."""
    t0 = time.process_time()
    solver, modes = equilibrated_plain_spectral(args.n)
    print(f"equilibrated (accelerated, 8000 steps) in {time.process_time() - t0:.0f} CPU s",
          flush=True)
    ff, cpu, last = [], 0.0, 0.0
    while cpu < 60.0 * args.cpu_minutes:
        t = time.process_time()
        for _ in range(args.every):
            solver.step()
        cpu += time.process_time() - t
        ff.append(modes(solver))
        if cpu - last > args.checkpoint:
            if solver.check():
                raise SystemExit(f"spectral: {solver.check()}")
            np.savez(args.out, ff=np.array(ff), every=args.every, cpu=cpu, n=args.n,
                     dt=solver.scene.run.dt)
            last = cpu
    np.savez(args.out, ff=np.array(ff), every=args.every, cpu=cpu, n=args.n,
             dt=solver.scene.run.dt)
    print(summary(args.out))


def save(path, solver, ff, every, cpu):
    tmp = path + ".tmp.npz"
    np.savez(tmp, ff=np.asarray(ff), every=every, cpu=cpu, n=solver.lat.nx,
             dt=solver.dt, positions=solver.pos, noise=solver.noise,
             box_scale=solver.box_scale, step=solver.step_count, key=np.uint64(solver.key))
    os.replace(tmp, path)


def resume(path, seed):
    d = np.load(path)
    s = MeshSolver(scene(int(d["n"]), KT, float(d["dt"]), False, seed + 1, 0))
    s.pos[...], s.noise[...] = d["positions"], d["noise"]
    s.box_scale, s.step_count = float(d["box_scale"]), int(d["step"])
    assert s.key == np.uint64(d["key"])
    return s, list(d["ff"]), int(d["every"]), float(d["cpu"])


def run(args):
    if args.resume:
        solver, ff, every, cpu = resume(args.out, args.seed)
    else:
        t0 = time.process_time()
        solver, ff, every, cpu = equilibrated_plain_solver(args.n, args.seed), [], args.every, 0.0
        print(f"equilibrated (accelerated, {ACCELERATED_EQUILIBRATE} steps) in "
              f"{time.process_time() - t0:.0f} CPU s", flush=True)
    budget, last = cpu + 60.0 * args.cpu_minutes, cpu
    while cpu < budget:
        t = time.process_time()
        solver.advance(every)
        cpu += time.process_time() - t
        f, _ = solver.displacements()
        ff.append(abs(solver.dft(f)[0, 1]) ** 2)
        if cpu - last > args.checkpoint:
            save(args.out, solver, ff, every, cpu)
            last = cpu
            msg = solver.check()  # non-finite, degenerate or a persistent fold
            if msg:
                raise SystemExit(f"step {solver.step_count}: {msg}")
    save(args.out, solver, ff, every, cpu)
    print(summary(args.out))


def summary(path, burn=0.1):
    """One line: chain length, CPU s per step, tau_ff (emcee) and its lower bound, after
    dropping the first `burn` of the chain (the start is the accelerated run's end, whose
    statics may differ a little)."""
    d = np.load(path)
    ff, every = np.asarray(d["ff"]), int(d["every"])
    ff = ff.reshape(len(ff), -1)[int(burn * len(ff)):]  # (samples, q_min modes)
    steps = len(ff) * every
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tau = float(np.mean(integrated_time(ff, quiet=True))) * every
    rho = np.mean([function_1d(x) for x in ff.T], axis=0)[: len(ff) // 3]
    below = np.flatnonzero(rho < np.exp(-1))
    t_e = int(below[0]) if below.size else len(rho) - 1
    bound = (1 + 2 * rho[1:t_e + 1].sum()) * every
    se = ff.std() * np.sqrt(tau / (steps * ff.shape[1]))
    return (f"{os.path.basename(path)}: n = {int(d['n'])}, dt = {float(d['dt']):.4g}, "
            f"{steps} steps after the first {100 * burn:.0f} %, {1e6 * float(d['cpu']) / (len(d['ff']) * every):.0f} CPU us/step; C_ff(q_min) = "
            f"{ff.mean():.4g} +- {se:.2g}; tau_ff (emcee) = {tau:.3g} steps "
            f"(chain = {steps / tau:.1f} tau); rho < 1/e first at lag "
            f"{'%d' % (t_e * every) if below.size else 'never (<= %d)' % (t_e * every)} steps"
            f" (rho there {rho[t_e]:.2f}); lower bound tau_ff >= {bound:.3g} steps")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--method", choices=("mesh", "spectral"), default="mesh")
    ap.add_argument("--n", type=int, default=36)
    ap.add_argument("--cpu-minutes", type=float, default=10.0)
    ap.add_argument("--every", type=int, default=20, help="steps between samples")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--checkpoint", type=float, default=60.0, help="CPU s between saves")
    ap.add_argument("--out", help="the chain (.npz)")
    ap.add_argument("--resume", action="store_true", help="go on from --out")
    ap.add_argument("--analyse", nargs="+", metavar="RUN.npz", help="only summarise")
    ap.add_argument("--burn", type=float, default=0.1,
                    help="fraction of the chain dropped at its start (default 0.1)")
    args = ap.parse_args()
    if args.analyse:
        for path in args.analyse:
            print(summary(path, args.burn))
        return
    run_spectral(args) if args.method == "spectral" else run(args)


if __name__ == "__main__":
    main()
