"""CPU seconds per independent sample of |f_q|^2 and |u_q|^2 at q_min, plain against
Fourier-accelerated dynamics ([acceleration], issue 13; docs/validation/acceleration.md).

    cost per independent sample = tau_int (steps) x CPU seconds per step,

tau_int the integrated autocorrelation time of |f_q|^2 (and |u_q|^2) at the smallest
nonzero q, averaged over the two q_min modes (q_x, 0) and (0, q_y), from
emcee.autocorr.integrated_time on a time series recorded every step. Where the plain
dynamics are too slow to measure tau_int within the run (tau_int > steps / 50), the row
gives the OU value 1 / (r dt), r = kT / (area C_ff(q_min)) with the C_ff measured by the
accelerated run of the same scene (marked "ou"); for a harmonic mode it is exact.

    python benchmarks/acceleration.py [--quick] [--n 32 64] [--methods spectral] [--bias]

One thread for FFTW and numba (set NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1). The mesh rows
come from benchmarks/acceleration_mesh.py's mesh_cases(quick) when that file exists.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import pathlib
import time

import numpy as np
from emcee.autocorr import integrated_time

from oddmem.scene import Scene
from spectral.solver import SpectralSolver

SCENE = Scene.from_toml("""
[model]
lam = 20.0
mu = 20.0
kappa = 1.0
[noise]
kT = 1.0
[domain]
n = [64, 64]
[run]
dt = 0.01
steps = 1
equilibrate = 0
sample_every = 10
seed = 7
[barostat]
tau = 2.0
""")
# The barostat's box strain is not accelerated: accelerated runs, which span few time
# units, use tau = 0.1 so that the box equilibrates within their equilibration.
BAROSTAT_TAU = {"plain": 2.0, "accelerated": 0.1}


def build(n, kT, dt, reference, equilibrate):
    accel = None if reference is None else {"reference": reference}
    tau = BAROSTAT_TAU["plain" if reference is None else "accelerated"]
    return SpectralSolver(SCENE.replace({
        "domain.n": [n, n], "noise.kT": kT, "run.dt": dt, "run.equilibrate": equilibrate,
        "barostat.tau": tau, "acceleration": accel}))


def spectral_case(n, kT, dt, reference, steps, equilibrate):
    """One row: equilibrate, then record |f|^2, |u|^2 at q_min every step."""
    s = build(n, kT, dt, reference, equilibrate)
    for _ in range(equilibrate):
        s.step()
    ff = np.empty((steps, 2))
    uu = np.empty((steps, 2))
    cpu0 = time.process_time()
    for i in range(steps):
        s.step()
        ff[i] = np.abs(s.f[0, 0, 1]) ** 2, np.abs(s.f[0, 1, 0]) ** 2
        uu[i] = (np.abs(s.u[:, 0, 1]) ** 2).sum(), (np.abs(s.u[:, 1, 0]) ** 2).sum()
    cpu = (time.process_time() - cpu0) / steps
    if s.check():
        raise RuntimeError(f"n={n} dt={dt} {reference}: {s.check()}")
    tau_ff = float(np.mean(integrated_time(ff, quiet=True)))
    tau_uu = float(np.mean(integrated_time(uu, quiet=True)))
    return {"method": "spectral", "n": n, "kT_over_kappa": kT, "dt": dt,
            "accelerated": reference is not None, "reference": reference or "-",
            "steps": steps, "cpu_s_per_step": cpu, "tau_ff": tau_ff, "tau_uu": tau_uu,
            "c_ff_qmin": float(ff.mean()),
            # the two q_min modes are independent: 2 x steps / tau_ff samples
            "c_ff_qmin_err": float(ff.std() * np.sqrt(tau_ff / (2 * steps))),
            "area": s.area, "tau_source": "measured"}


def ou_tau(row, c_ff, kT, area):
    """tau_int in steps of an OU mode with the measured C_ff: 1 / (r dt), r = kT/(area C)."""
    return 1.0 / (kT / (area * c_ff) * row["dt"])


CASES = {  # (n, kT/kappa) -> (plain dt, accelerated dt, reference, steps plain, steps accel)
    (32, 1.0): (0.0026, 7.8e-5, "measured", 20000, 20000),
    (64, 1.0): (0.0026, 7.8e-5, "measured", 4000, 10000),
    (128, 1.0): (0.0026, 7.8e-5, "measured", 2000, 10000),
    (32, 1e-3): (0.1, 2.5e-3, "bare", 20000, 20000),
    (64, 1e-3): (0.1, 6.25e-4, "bare", 4000, 10000),
    # 6.25e-4 blew up at 128^2 (as 2.5e-3 did at 64^2): the bare factors grow like n^4
    (128, 1e-3): (0.1, 1.56e-4, "bare", 2000, 10000),
}


def spectral_rows(sizes, quick=False, temperatures=(1.0, 1e-3)):
    rows = []
    for (n, kT), (dt_p, dt_a, ref, steps_p, steps_a) in CASES.items():
        if n not in sizes or kT not in temperatures:
            continue
        scale = 0.2 if quick else 1.0
        eq_a = max(8 * 10, int(8000 * scale))
        fast = spectral_case(n, kT, dt_a, ref, int(steps_a * scale), eq_a)
        plain = spectral_case(n, kT, dt_p, None, int(steps_p * scale), int(1000 * scale))
        if plain["tau_ff"] > plain["steps"] / 50:
            plain["tau_ff"] = ou_tau(plain, fast["c_ff_qmin"], kT, fast["area"])
            plain["tau_source"] = "ou"
        rows += [plain, fast]
        print_table([plain, fast], header=False)  # as they come: a row is minutes at 128^2
    return rows


def mesh_rows(quick):
    path = pathlib.Path(__file__).with_name("acceleration_mesh.py")
    if not path.exists():
        return []
    spec = importlib.util.spec_from_file_location("acceleration_mesh", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return list(module.mesh_cases(quick=quick))


def print_table(rows, header=True):
    if header:
        print("| method | n | kT/kappa | dt | accel | reference | steps | CPU ms/step | tau_ff "
          "(steps) | tau_uu (steps) | CPU s per sample (ff) | (uu) |")
        print("|---|---:|---:|---:|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        src = " (ou)" if r.get("tau_source") == "ou" else ""
        print(f"| {r['method']} | {r['n']} | {r['kT_over_kappa']:g} | {r['dt']:g} | "
              f"{'yes' if r['accelerated'] else 'no'} | {r['reference']} | {r['steps']} | "
              f"{1e3 * r['cpu_s_per_step']:.3f} | {r['tau_ff']:.3g}{src} | {r['tau_uu']:.3g} | "
              f"{r['tau_ff'] * r['cpu_s_per_step']:.3g} | "
              f"{r['tau_uu'] * r['cpu_s_per_step']:.3g} |", flush=True)


def bias_rows(n=32, dts=(1.56e-4, 3.13e-4, 7.8e-5), steps=20000, reference="measured",
              equilibrate=10000):
    """dt bias of the accelerated anharmonic statics: mean |grad f|^2 and C_ff(q_min)
    (as docs/spectral.md's table for the plain step)."""
    print(f"| dt | mean abs(grad f)^2 | C_ff(q_min) | ({n}^2, kappa/kT = 1, {reference}) |")
    print("|---:|---:|---:|---|")
    for dt in dts:
        s = build(n, 1.0, dt, reference, equilibrate)
        for _ in range(equilibrate):
            s.step()
        slope, c = 0.0, 0.0
        for _ in range(steps):
            s.step()
            slope += s.mean_square_slope()
            c += 0.5 * (abs(s.f[0, 0, 1]) ** 2 + abs(s.f[0, 1, 0]) ** 2)
        print(f"| {dt:g} | {slope / steps:.4g} | {c / steps:.4g} | |", flush=True)


def stable(n, kT, dt, reference, steps, equilibrate=4000):
    """True if equilibrate + steps steps pass the solver's blow-up check (every 50)."""
    s = build(n, kT, dt, reference, equilibrate)
    for i in range(equilibrate + steps):
        s.step()
        if i % 50 == 0 and s.check():
            return False
    return s.check() is None


def dt_limit_rows(sizes, kT=1.0, steps=4000,
                  dts=(0.02, 0.01, 5e-3, 2.5e-3, 1.25e-3, 6.25e-4, 3.13e-4, 1.56e-4, 7.8e-5,
                       3.9e-5)):
    """Largest stable dt on a factor-2 grid (descending until the first stable one),
    plain / bare / measured, zero pressure, 4000 equilibration + `steps` steps."""
    print("| n | kT/kappa | dynamics | largest stable dt (grid x2) |")
    print("|---:|---:|---|---:|")
    for n in sorted(sizes):
        for reference in (None, "bare", "measured"):
            found = next((dt for dt in dts if stable(n, kT, dt, reference, steps)), None)
            print(f"| {n} | {kT:g} | {reference or 'plain'} | {found} |", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--n", type=int, nargs="*", default=[32, 64, 128])
    ap.add_argument("--kT", type=float, nargs="*", default=[1.0, 1e-3],
                    help="kT/kappa values (kappa = 1)")
    ap.add_argument("--methods", nargs="+", choices=("spectral", "mesh"),
                    default=["spectral", "mesh"], help="which rows (default both)")
    ap.add_argument("--json", help="also write the rows to this JSON file")
    ap.add_argument("--bias", action="store_true", help="the dt-bias table instead")
    ap.add_argument("--dt-limit", action="store_true", help="the stability table instead")
    args = ap.parse_args()
    if args.dt_limit:
        dt_limit_rows(set(args.n))
        return
    if args.bias:
        bias_rows(n=args.n[0])
        return
    rows = spectral_rows(set(args.n), args.quick, set(args.kT)) if "spectral" in args.methods else []
    rows += mesh_rows(args.quick) if "mesh" in args.methods else []
    print_table(rows)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
