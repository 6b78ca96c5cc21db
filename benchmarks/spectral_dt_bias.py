"""Time-step bias of anharmonic equal-time statistics of the spectral solver.

    python benchmarks/spectral_dt_bias.py [TIME]   (default 400 time units per run)

16 x 16, kappa/kT = 5, lam = mu = 10, barostat: for order 2 and 1 and dt from 0.0025 to
0.1, prints the time-averaged mean |grad f|^2 and C_ff at three q along (q, 0), two
seeds each (+- is half their difference). Table in docs/validation/spectral.md.
"""
import sys
import time

import numpy as np

from oddmem.scene import Scene
from spectral.solver import SpectralSolver
T = float(sys.argv[1]) if len(sys.argv) > 1 else 400.0
BASE = Scene.from_toml("""
[model]
lam = 10.0
mu = 10.0
kappa = 1.0
[noise]
kT = 0.2
[domain]
n = [16, 16]
[run]
dt = 0.01
steps = 1
seed = 1
[barostat]
tau = 2.0
""")
for order in (2, 1):
    for dt in (0.0025, 0.005, 0.01, 0.03, 0.1):
        t0 = time.time()
        vals = []
        for seed in (1, 2):
            s = SpectralSolver(BASE.replace({"run.dt": dt, "run.seed": seed,
                                             "spectral.order": order}))
            n_eq, n = int(50 / dt), int(T / dt)
            for _ in range(n_eq):
                s.step()
            acc = s.new_accumulator()
            m, slope = 0, []
            every = max(1, int(0.25 / dt))
            for i in range(n):
                s.step()
                if i % every == 0:
                    s.accumulate(acc)
                    m += 1
                    slope.append(s.mean_square_slope())
            ff, _ = s.full_spectra(acc, m)
            vals.append((np.mean(slope), ff[0, 1], ff[0, 4], ff[0, 8]))
        v = np.array(vals)
        print(f"order {order} dt {dt:7.4f}  <|grad f|^2> {v[:,0].mean():.5f} +- {abs(v[0,0]-v[1,0])/2:.5f}   C_ff(q1) {v[:,1].mean():.4e}  C_ff(q4) {v[:,2].mean():.4e} +- {abs(v[0,2]-v[1,2])/2:.1e}  C_ff(q8) {v[:,3].mean():.4e} +- {abs(v[0,3]-v[1,3])/2:.1e}  ({time.time()-t0:.0f}s)", flush=True)
