"""The mesh step before and after issue 12's refactor, side by side in one process.

    git show 6f5c99e:mesh/kernels.py > /tmp/kernels_old.py
    NUMBA_NUM_THREADS=1 python benchmarks/mesh_step_before_after.py /tmp/kernels_old.py

"before": the pre-refactor kernels (one `advance` with 31 positional arguments), loaded
from the given file; "after": mesh.timestep.advance with the typed bundles (Material,
Workspace, Barostat, Integrator). Both run benchmarks/mesh_step.py's full force set on
solvers built from the same scene, so their trajectories are bitwise equal (checked at
the end). Two paths: many steps per call (`rate` of mesh_step.py: the kernels) and
one step per call (the driver calls `step()` = `advance(1)` once per step: the kernels
plus numba's dispatch). Timings interleave before/after; the table gives the best of the
repeats and the median (with the quartiles) of the ratios of the paired repeats, which a
shared machine's load disturbs least; 1 thread.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from mesh_step import solver


def load(path):
    """The module at path, imported by its name (numba's cache finds it by name)."""
    path = Path(path).resolve()
    sys.path.insert(0, str(path.parent))
    return importlib.import_module(path.stem)


def old_view(s):
    """The pre-refactor MeshSolver's attribute names over s's arrays."""
    m, w, b, g = s.material, s.work, s.baro, s.integrator
    return SimpleNamespace(
        gbar=m.gbar, S=m.S, C2=m.C2, weight_ref=m.weight_ref, paper=m.paper, khat=m.khat,
        drift=g.drift, amp=g.amp, noise_mode=g.noise_mode, baro_on=b.on, baro_rate=b.rate,
        baro_target=b.target, kT=s.kT, n=s.n, area=s.area, NRM=w.NRM, FF=w.FF, VIR=w.VIR,
        SC=w.SC, pressure_buf=w.pressure, uniforms=w.uniforms)


def before(KO, s, o):
    """The pre-refactor MeshSolver.advance body (the same attribute reads)."""
    def advance(n_steps):
        lat = s.lat
        s.box_scale, s.step_count = KO.advance(
            n_steps, s.parallel, s.pos, s.P, lat.nx, s.box0, s.box_scale, o.gbar, o.S,
            o.C2, o.weight_ref, o.paper, o.khat, o.drift, o.amp, o.noise_mode, s.noise,
            s.key, s.step_count, o.baro_on, o.baro_rate, o.baro_target, o.n * o.kT,
            o.area, o.NRM, o.FF, o.VIR, o.SC, o.pressure_buf, o.uniforms)
    return advance


def best_time(advance, steps_per_call, calls):
    t = time.perf_counter()
    for _ in range(calls):
        advance(steps_per_call)
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old_kernels")
    ap.add_argument("--sizes", type=int, nargs="+", default=[36, 100])
    ap.add_argument("--repeats", type=int, default=15)
    a = ap.parse_args()
    KO = load(a.old_kernels)
    print("| vertices | steps per call | before us/step | after us/step | after/before (best) "
          "| after/before (median of pairs, quartiles) |")
    print("|---|---|---|---|---|---|")
    for n in a.sizes:
        s_old, s_new = solver(n, 1), solver(n, 1)
        old = before(KO, s_old, old_view(s_old))
        old(2)
        s_new.advance(2)
        total = 0
        for per_call in (max(1, 20000 // n), 1):
            calls = max(1, (2000 if per_call == 1 else 2) * 36 ** 2 // n ** 2)
            pairs = np.array([(best_time(old, per_call, calls),
                               best_time(s_new.advance, per_call, calls))
                              for _ in range(a.repeats)])
            total += a.repeats * per_call * calls
            us = pairs.min(axis=0) / (per_call * calls) * 1e6
            q1, median, q3 = np.percentile(pairs[:, 1] / pairs[:, 0], [25, 50, 75])
            print(f"| {n}x{n} | {per_call} | {us[0]:.1f} | {us[1]:.1f} | {us[1] / us[0]:.3f} "
                  f"| {median:.3f} ({q1:.3f}-{q3:.3f}) |", flush=True)
        assert np.array_equal(s_old.pos, s_new.pos) and s_old.step_count == s_new.step_count


if __name__ == "__main__":
    main()
