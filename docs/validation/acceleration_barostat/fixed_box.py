"""(b) A fixed box at the mean strain of the slaved (tau = 0.002) box.

The scene of tau0002.toml is equilibrated as in its run (8000 steps: the measured
factors), then run 20000 steps more with tau = 0.002 while eps0 is averaged; then the
barostat is switched off (eps0 frozen at that mean) and 300000 production steps are
sampled every 20 steps into 20 blocks: block means of C_ff at the two q_min modes, of the
pressure and of eps0. Output: JSON."""
import json
import sys
import time

import numpy as np

from oddmem.scene import parse_scene
from oddmem.store.reader import read_run
from spectral.solver import SpectralSolver

scene = parse_scene(open(sys.argv[1]).read())
s = SpectralSolver(scene)
t0 = time.process_time()
for _ in range(scene.run.equilibrate):
    s.step()
eps = []
for _ in range(20000):
    s.step()
    eps.append(s.eps0)
eps_mean = float(np.mean(eps))
s.barostat = None  # fixed box: _barostat only records P
s.eps0 = eps_mean
blocks_ff, blocks_p, all_ff = [], [], []
for _ in range(20):
    acc = s.new_accumulator()
    n = 0
    for i in range(15000):
        s.step()
        if (i + 1) % 20 == 0:
            s.accumulate(acc)
            n += 1
    ff, uu = s.full_spectra(acc, n)
    blocks_ff.append(ff)
    blocks_p.append(float(acc["pressure"][0] / n))
ff = np.array(blocks_ff)
r = read_run(sys.argv[2])  # the tau0002 run file, for q and its C_ff(q) per |q| bin
q = r.q
sel = np.isclose(q, q[q > 0].min())
cq = ff[:, sel].mean(axis=1)
ref = r.blocks["ff"]
out = {"eps0_fixed": eps_mean, "eps0_std_slaved": float(np.std(eps)),
       "block_pressures": blocks_p, "mean_P": float(np.mean(blocks_p)),
       "cff_qmin_blocks": cq.tolist(), "cff_qmin_mean": float(cq.mean()),
       "cff_qmin_err": float(cq.std(ddof=1) / np.sqrt(cq.size)),
       "cpu_s": time.process_time() - t0}
# C_ff along the four smallest |q| shells: fixed box / slaved box
shells = np.unique(np.round(q[q > 0], 6))[:6]
rows = []
for qs in shells:
    m = np.isclose(q, qs)
    a, b = ff[:, m].mean(axis=1), ref[:, m].mean(axis=1)
    rows.append({"q": float(qs), "fixed": float(a.mean()), "fixed_err": float(a.std(ddof=1) / np.sqrt(a.size)),
                 "slaved": float(b.mean()), "slaved_err": float(b.std(ddof=1) / np.sqrt(b.size))})
out["shells"] = rows
json.dump(out, open(sys.argv[3], "w"), indent=1)
print(json.dumps(out, indent=1))
