"""Summary of one run file: block pressures, C_ff at q_min per block, the fit (--json)."""
import json
import os
import subprocess
import sys

import numpy as np
from oddmem.store.reader import read_run

def summary(path):
    r = read_run(path)
    q = r.q
    qmin = np.min(q[q > 0])
    sel = np.isclose(q, qmin)
    bff = r.blocks["ff"][:, sel].mean(axis=1)
    out = {"file": os.path.basename(path), "n_blocks": int(bff.size),
           "block_time": float(r.sample_interval_time * r.scene.run.block_samples),
           "block_pressures": [round(float(p), 5) for p in r.block_pressures],
           "mean_P": float(r.block_pressures.mean()),
           "P_err": float(r.block_pressures.std(ddof=1) / np.sqrt(r.block_pressures.size)),
           "qmin": float(qmin), "cff_qmin_blocks": [round(float(c), 5) for c in bff],
           "cff_qmin_mean": float(bff.mean()),
           "cff_qmin_err": float(bff.std(ddof=1) / np.sqrt(bff.size)),
           "eps0_end": r.checkpoint_attrs.get("eps0"),
           "cpu_s": r.provenance.get("cpu_seconds", r.provenance.get("cpu_s"))}
    fits = {}
    for t in ("auto", "free"):
        p = subprocess.run([sys.executable, "-m", "oddmem.cli", "fit", "--json", "--tension", t,
                            os.path.basename(path)], capture_output=True, text=True,
                           cwd=os.path.dirname(os.path.abspath(path)))  # no machine path in the JSON
        try:
            fits[t] = json.loads(p.stdout)
        except Exception:
            fits[t] = {"error": p.stderr[-500:]}
    out["fit"] = fits
    return out

if __name__ == "__main__":
    s = summary(sys.argv[1])
    json.dump(s, open(sys.argv[2], "w"), indent=1)
    print(json.dumps({k: v for k, v in s.items() if k != "fit"}, indent=None)[:3000])
