"""Run the points of several sweeps one at a time in a chosen order, then write each
sweep's index (docs/validation/paper_spectral_runs.md).

`oddmem sweep` runs a sweep's points in id order. When CPU time is short, the paper's
data sets have a priority that crosses sweep files (Fig. 3 at kappa/kT = 1 and 10, then
Fig. 2 at kappa/kT = 1, then the larger kappa/kT). This script runs the named points of
the named sweeps in that order, each exactly as `oddmem sweep` would (`run_point`:
locked, resumed from its checkpoint if unfinished, skipped if done), and then runs
`oddmem sweep --workers 0` on every sweep, which finds the points done and writes the
index. SIGINT/SIGTERM checkpoints the running point and stops; rerun the same command
to continue.

    python benchmarks/sweeps_in_order.py RUNS/fig3_spectral.toml:0,1 \
        RUNS/fig2_spectral.toml:1,2,0 RUNS/fig3_spectral.toml:2 ...

A sweep named without ids means all its points in id order. One thread per point.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

from oddmem.sweep import load_sweep, run_point


def parse_items(items):
    """['path:0,2', 'path'] -> [(path, [0, 2]), (path, None)]."""
    out = []
    for item in items:
        path, _, ids = item.partition(":")
        out.append((path, [int(i) for i in ids.split(",")] if ids else None))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("items", nargs="+", help="SWEEP.toml[:id,id,...] in run order")
    args = ap.parse_args(argv)
    sweeps = {}
    for path, ids in parse_items(args.items):
        sweep = sweeps.setdefault(path, load_sweep(path, workers=1))
        for point in (sweep.points if ids is None else [sweep.points[i] for i in ids]):
            t0, c0 = time.time(), time.process_time()
            row = run_point(point)
            print(f"{os.path.basename(point.path)} {row['status']} steps={row['steps']} "
                  f"wall={time.time() - t0:.0f}s cpu={time.process_time() - c0:.0f}s "
                  f"{row['message']}", flush=True)
            if row["status"] == "interrupted":  # a signal: stop here, resume by rerunning
                return int(row["exit_code"] or 130)
    from oddmem.cli import main as oddmem_main
    code = 0
    for path in sweeps:
        code = max(code, oddmem_main(["sweep", path, "--workers", "0"]) or 0)
    return code


if __name__ == "__main__":
    sys.exit(main())
