"""CPU seconds per independent sample of the mesh, plain against Fourier-accelerated
dynamics (issue 13).

    nice python benchmarks/acceleration_mesh.py [--quick] [--json OUT.json]
    nice python benchmarks/acceleration_mesh.py --bias [--n 16] [--time 400] [--json OUT.json]

For every case (mesh n x n, kT/kappa, plain or accelerated) a run after equilibration
records |f_q|^2 and |u_q|^2 = |u_x(q)|^2 + |u_y(q)|^2 at q_min = (2 pi / n, 0); tau_ff and
tau_uu are their integrated autocorrelation times in steps (emcee.autocorr.
integrated_time), and the CPU seconds per independent sample are cpu_s_per_step * tau.
`mesh_cases(quick=False)` returns the rows (benchmarks/acceleration.py imports it).

Scene: lam = mu = 20, C2 = 1, kappa = 1, zero-pressure barostat (tau = 1), one thread
(numba and FFTW). dt: DT_FRACTION (measured reference: DT_FRACTION_MEASURED) of each dynamics' exact linear limit
(mesh.precondition.accelerated_dt_limit), below the measured accuracy limit of
docs/validation/acceleration_mesh.md. The box (barostat) is not accelerated: an
accelerated run must equilibrate for several barostat times tau in physical time
(40000 steps = 50 tau here) before its spectra are those of the zero-pressure sheet.
Accelerated rows use reference "measured" (max_factor = MAX_FACTOR_MEASURED) at
kT/kappa = 1 and "bare" at 1e-3.
A plain run long enough for tau_ff at n = 36 and 72 (~1e7 steps) is out of reach here: those rows measure tau_uu, cpu_s_per_step and the
statics on a shorter run, and take tau_ff from plain runs on smaller sheets scaled by the
bare relaxation law tau ~ 1 / (dt kappa q_min^4) ~ n^4 (`tau_ff_source` says which);
benchmarks/acceleration_plain_tau.py measures them from an equilibrated start.

`--bias`: the dt bias of the accelerated anharmonic statics (as docs/spectral.md for the
plain step): kappa/kT = 1, the benchmark's accelerated scene (measured reference,
max_factor MAX_FACTOR_MEASURED) at BIAS_FRACTIONS of the exact linear limit, each run
equilibrated for BIAS_EQUILIBRATE_TIME and sampled for `--time` time units: C_ff(q_min)
and the mean bending energy per vertex, with standard errors from their integrated
autocorrelation times.
"""
from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np
from emcee.autocorr import integrated_time

from mesh.energy import bending_energy
from mesh.precondition import (MEASURED_WINDOWS, accelerated_dt_limit, factors_of_scene,
                               lattice_symbols)
from mesh.solver import MeshSolver
from oddmem.scene import Scene

DT_FRACTION = 0.5
# measured reference at kT/kappa = 1: the renormalised sheet's instantaneous stiffness
# fluctuates above its mean; 0.5 of the bare bound blew up at 36x36 after ~10000 steps
# (a_f(q_min) ~ 3800), 0.23 ran (docs/validation/acceleration_mesh.md, 5)
DT_FRACTION_MEASURED = 0.2
# and a cap: uncapped measured factors blew up at 72x72 even at 0.2 (a_f(q_min) of order
# 1e4); max_factor = 3000 ran
MAX_FACTOR_MEASURED = 3000.0
SCENE = Scene.from_toml("""
[model]
lam = 20.0
mu = 20.0
kappa = 1.0
[noise]
kT = 1.0
[domain]
n = [16, 16]
[run]
method = "mesh"
dt = 1e-4
steps = 1
seed = 7
equilibrate = 0
sample_every = 10
[mesh]
C2 = 1.0
[barostat]
target = 0.0
tau = 1.0
""")


def reference_of(kT_over_kappa):
    """"measured" where the sheet is anharmonic (bare factors are unstable there at any
    useful dt: docs/validation/acceleration_mesh.md), "bare" in the harmonic regime."""
    return "measured" if kT_over_kappa > 0.01 else "bare"


def scene(n, kT, dt, accelerated, seed=7, equilibrate=0):
    acc = None
    if accelerated:
        acc = {"reference": reference_of(kT)}
        if reference_of(kT) == "measured":
            acc["max_factor"] = MAX_FACTOR_MEASURED
    return SCENE.replace({"domain.n": [n, n], "noise.kT": kT, "run.dt": dt, "run.seed": seed,
                          "run.equilibrate": equilibrate, "acceleration": acc})


def dt_of(n, kT, accelerated):
    """DT_FRACTION of the exact linear limit of the dynamics (accelerated: with the bare
    factors, which bound the measured ones)."""
    sc = scene(n, kT, 1e-4, accelerated, equilibrate=1000)
    H = lattice_symbols(sc)
    one = np.ones(H.shape[:2])
    a_u, a_f = factors_of_scene(sc, H) if accelerated else (one, one)
    fraction = DT_FRACTION_MEASURED if accelerated and reference_of(kT) == "measured" else (
        DT_FRACTION)
    return fraction * accelerated_dt_limit(H, a_u, a_f, 1.0, 1.0)


def bare_tau_steps(n, dt):
    """1 / (dt D_f kappa q_min^4): the bare flexural relaxation time at q_min, in steps."""
    return 1.0 / (dt * (2 * np.pi / n) ** 4)


def series(solver, equilibrate, samples, every):
    """(|f_qmin|^2, |u_qmin|^2) after `equilibrate` steps, one sample every `every`
    steps; and the CPU seconds per step of the sampling stretch."""
    solver.advance(equilibrate)
    ff, uu = np.empty(samples), np.empty(samples)
    cpu = 0.0
    for k in range(samples):
        t = time.process_time()
        solver.advance(every)
        cpu += time.process_time() - t
        f, u = solver.displacements()
        ff[k] = abs(solver.dft(f)[0, 1]) ** 2
        uu[k] = abs(solver.dft(u[:, 0])[0, 1]) ** 2 + abs(solver.dft(u[:, 1])[0, 1]) ** 2
    return ff, uu, cpu / (samples * every)


def tau_steps(x, every):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return float(integrated_time(x, quiet=True)[0]) * every


def case(n, kT_over_kappa, accelerated, steps, every, equilibrate, seed=7):
    dt = dt_of(n, kT_over_kappa, accelerated)
    s = MeshSolver(scene(n, kT_over_kappa, dt, accelerated, seed, equilibrate))
    ff, uu, cpu = series(s, equilibrate, steps // every, every)
    return {"method": "mesh", "n": n, "kT_over_kappa": kT_over_kappa, "dt": dt,
            "accelerated": accelerated,
            "reference": reference_of(kT_over_kappa) if accelerated else None,
            "max_factor": s.scene.acceleration.max_factor if accelerated else None,
            "steps": steps, "cpu_s_per_step": cpu, "tau_ff": tau_steps(ff, every),
            "tau_uu": tau_steps(uu, every), "tau_ff_source": "measured",
            "C_ff_qmin": float(ff.mean()), "C_ff_qmin_err": float(
                ff.std() * np.sqrt(tau_steps(ff, every) / every / len(ff)))}


# (n, kT/kappa): plain (steps, every, equilibrate), accelerated (steps, every, equilibrate)
FULL = {(36, 1.0): ((40_000, 20, 20_000), (40_000, 1, 40_000)),
        (72, 1.0): ((20_000, 20, 10_000), (40_000, 1, 40_000)),
        (36, 1e-3): ((40_000, 20, 20_000), (20_000, 1, 2_000)),
        (72, 1e-3): ((20_000, 20, 10_000), (10_000, 1, 2_000))}
# plain sheets small enough to measure tau_ff directly (>= 50 tau), for the n^4 law,
# and the accelerated runs on the same sheets (statics side by side)
SMALL = {12: ((600_000, 50, 30_000), (40_000, 1, 40_000)),
         16: ((1_600_000, 100, 80_000), (40_000, 1, 40_000))}
QUICK = {(12, 1.0): ((60_000, 20, 5_000), (4_000, 1, 4_000))}


def mesh_cases(quick=False):
    """Rows for benchmarks/acceleration.py: see the module docstring."""
    rows = []
    if quick:
        for (n, kT), (plain, acc) in QUICK.items():
            rows.append(case(n, kT, False, *plain))
            rows.append(case(n, kT, True, *acc))
        return rows
    small = {}
    for kT in sorted({k for _, k in FULL}):
        for n, (plain, acc) in SMALL.items():
            row = case(n, kT, False, *plain)
            small[(n, kT)] = row
            rows += [row, case(n, kT, True, *acc)]
    for (n, kT), (plain, acc) in FULL.items():
        p, a = case(n, kT, False, *plain), case(n, kT, True, *acc)
        extrapolate_tau_ff(p, a, small)
        rows += [p, a]
    return rows


def extrapolate_tau_ff(plain, accelerated, small):
    """plain["tau_ff"] from the largest directly measured plain sheet n0: by the bare law
    tau ~ 1 / (dt q_min^4) ("n^4"), and (tau_ff_spectrum_law) by the rate of the measured
    spectrum, tau ~ area C_ff(q_min) / (kT D_f dt) (the accelerated run's C_ff at n; it
    grows slower than n^4 where kappa^R(q) > kappa)."""
    n, kT = plain["n"], plain["kT_over_kappa"]
    n0 = max(m for m, k in small if k == kT)
    ref = small[(n0, kT)]
    plain["tau_ff"] = ref["tau_ff"] * bare_tau_steps(n, plain["dt"]) / bare_tau_steps(
        n0, ref["dt"])
    plain["tau_ff_source"] = f"n^4 law from the measured n = {n0}"
    plain["tau_ff_spectrum_law"] = ref["tau_ff"] * (
        accelerated["C_ff_qmin"] * n ** 2 / plain["dt"]) / (ref["C_ff_qmin"] * n0 ** 2
                                                              / ref["dt"])


BIAS_FRACTIONS = (0.1, 0.2, 0.4, 0.8)  # of the linear limit; "measured" ran at 0.9 (16x16)
BIAS_EQUILIBRATE_TIME = 20.0  # 20 barostat times (the box is not accelerated)
BIAS_EVERY = 10


def mean_and_error(x, every):
    """Mean of a series and its standard error from its integrated autocorrelation time."""
    tau = tau_steps(x, every) / every
    return float(x.mean()), float(x.std() * np.sqrt(tau / len(x))), tau * every


def bias_case(n, fraction, time_units, seed=7, series_dir=None, accelerated=True):
    """One dt of the bias table; "blow-up at step N" if a check fails. With series_dir,
    the sampled series go to series_dir/bias_n{n}_f{fraction}_s{seed}.npz. accelerated =
    False: the plain step at `fraction` of its own linear limit (the reference)."""
    dt = fraction * dt_of(n, 1.0, accelerated) / (
        DT_FRACTION_MEASURED if accelerated else DT_FRACTION)
    # a multiple of MEASURED_WINDOWS x sample_every: otherwise the measured reference's
    # last window is the remainder, holds no sample, and freezes a = 1 (plain dynamics;
    # found here, reported in docs/validation/acceleration_mesh.md 6)
    grid = MEASURED_WINDOWS * SCENE.run.sample_every
    equilibrate = grid * -(-max(40_000, int(BIAS_EQUILIBRATE_TIME / dt)) // grid)
    s = MeshSolver(scene(n, 1.0, dt, accelerated, seed, equilibrate))
    row = {"n": n, "fraction": fraction, "dt": dt, "equilibrate": equilibrate,
           "accelerated": accelerated,
           "sampled_steps": int(time_units / dt), "blow_up": None}
    samples = row["sampled_steps"] // BIAS_EVERY
    ff, bend = np.empty(samples), np.empty(samples)
    for k in range(-equilibrate // BIAS_EVERY, samples):
        s.advance(BIAS_EVERY)
        if k % 100 == 0 and s.check():
            row["blow_up"] = f"{s.check()} (step {s.step_count})"
            return row
        if k >= 0:
            f, _ = s.displacements()
            ff[k] = abs(s.dft(f)[0, 1]) ** 2
            bend[k] = bending_energy(s.pos, s.lat, s.box0 * s.box_scale, s.khat) / s.n
    row["C_ff_qmin"], row["C_ff_qmin_err"], row["tau_ff"] = mean_and_error(ff, BIAS_EVERY)
    row["bending"], row["bending_err"], row["tau_bending"] = mean_and_error(bend, BIAS_EVERY)
    row["a_f_qmin"] = float(s.precond.a_f[0, 1]) if accelerated else 1.0  # frozen, q_min
    row["folds"] = s.folds.state()
    row["seed"] = seed
    if series_dir:
        np.savez(f"{series_dir}/bias_n{n}_f{fraction:g}_s{seed}.npz", ff=ff, bending=bend,
                 every=BIAS_EVERY, dt=dt)
    return row


def bias_table(rows):
    lines = ["| n | dynamics, dt / its linear limit | dt | C_ff(q_min) | tau_ff (steps) | bending energy "
             "per vertex / kT | tau (steps) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        dyn = f"{'accelerated' if r['accelerated'] else 'plain'}, {r['fraction']:g}"
        if r["blow_up"]:
            lines.append(f"| {r['n']} | {dyn} | {r['dt']:.3g} | {r['blow_up']} "
                         "| | | |")
            continue
        lines.append(f"| {r['n']} | {dyn} | {r['dt']:.3g} | {r['C_ff_qmin']:.4g}"
                     f" +- {r['C_ff_qmin_err']:.2g} | {r['tau_ff']:.3g} | {r['bending']:.5g} +-"
                     f" {r['bending_err']:.2g} | {r['tau_bending']:.3g} |")
    return "\n".join(lines)


def table(rows):
    lines = ["| n | kT/kappa | dynamics | dt | CPU us/step | tau_ff (steps) | tau_uu (steps) "
             "| CPU s / indep. C_ff(q_min) | CPU s / indep. C_uu(q_min) | C_ff(q_min) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        dyn = "accelerated" if r["accelerated"] else "plain"
        src = "" if r["tau_ff_source"] == "measured" else (
            f" (n^4; {r['tau_ff_spectrum_law']:.3g} by the spectrum law)")
        lines.append(
            f"| {r['n']} | {r['kT_over_kappa']:g} | {dyn} | {r['dt']:.3g} | "
            f"{1e6 * r['cpu_s_per_step']:.0f} | {r['tau_ff']:.3g}{src} | {r['tau_uu']:.3g} | "
            f"{r['cpu_s_per_step'] * r['tau_ff']:.3g} | {r['cpu_s_per_step'] * r['tau_uu']:.3g}"
            f" | {r['C_ff_qmin']:.4g} +- {r['C_ff_qmin_err']:.2g} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json")
    ap.add_argument("--bias", action="store_true", help="the dt-bias table instead")
    ap.add_argument("--n", type=int, default=16, help="--bias: the sheet")
    ap.add_argument("--time", type=float, default=400.0, help="--bias: sampled time units")
    ap.add_argument("--fractions", type=float, nargs="*", default=list(BIAS_FRACTIONS),
                    help="--bias: dt as fractions of the linear limit")
    ap.add_argument("--plain-fractions", type=float, nargs="*", default=[],
                    help="--bias: plain reference rows at these fractions of its limit")
    ap.add_argument("--seed", type=int, default=7, help="--bias: the runs' seed")
    ap.add_argument("--series-dir", help="--bias: also save each run's sampled series here")
    args = ap.parse_args()
    if args.bias:
        rows = []
        runs = [(f, False) for f in args.plain_fractions] + [(f, True) for f in args.fractions]
        for fraction, accelerated in runs:
            rows.append(bias_case(args.n, fraction, args.time, args.seed, args.series_dir,
                                  accelerated))
            print(bias_table(rows[-1:]).splitlines()[-1], flush=True)
        print(bias_table(rows))
    else:
        rows = mesh_cases(quick=args.quick)
        print(table(rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
