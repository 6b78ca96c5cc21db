"""Run the points of several sweeps one at a time in a chosen order, then write each
sweep's index (docs/validation/paper_spectral_runs.md).

`oddmem sweep` runs a sweep's points in id order. When CPU time is short, the paper's
data sets have a priority that crosses sweep files (Fig. 3 at kappa/kT = 1 and 10, then
Fig. 2 at kappa/kT = 1, then the larger kappa/kT). This script runs the named points of
the named sweeps in that order, each exactly as `oddmem sweep` would (`run_point`:
locked, resumed from its checkpoint if unfinished, skipped if done), and then writes
every sweep's index as `oddmem sweep` does (`write_index`). SIGINT/SIGTERM checkpoints the running point and stops; rerun the same command
to continue. `--index-only` writes the indexes of the named sweeps from their files as
they are (unfinished points with steps done are `interrupted`, untouched ones `pending`)
without running anything.

    python benchmarks/sweeps_in_order.py RUNS/fig3_spectral.toml:0,1 \
        RUNS/fig2_spectral.toml:1,2,0 RUNS/fig3_spectral.toml:2 ...

A sweep named without ids means all its points in id order. One thread per point.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

from oddmem.store import run_status
from oddmem.sweep import existing_rows, index_row, load_sweep, run_point, write_index


def parse_items(items):
    """['path:0,2', 'path'] -> [(path, [0, 2]), (path, None)]."""
    out = []
    for item in items:
        path, _, ids = item.partition(":")
        out.append((path, [int(i) for i in ids.split(",")] if ids else None))
    return out


def write_indexes(sweeps):
    """Each sweep's index from its files: done/failed as `oddmem sweep` reports them,
    unfinished files with steps as `interrupted`."""
    for sweep in sweeps.values():
        rows, todo = existing_rows(sweep)
        for point in todo:
            status = run_status(point.path)
            if status.get("steps_done"):
                rows[point.id] = index_row(point, "interrupted", 130,
                                           steps=status["steps_done"],
                                           wall=status.get("wall_seconds", 0.0),
                                           message="unfinished: rerun to resume")
        os.makedirs(sweep.out_dir, exist_ok=True)
        write_index(sweep, rows)
        print(f"index: {sweep.index_base}.csv/.json", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("items", nargs="+", help="SWEEP.toml[:id,id,...] in run order")
    ap.add_argument("--index-only", action="store_true",
                    help="write the indexes from the files, run nothing")
    args = ap.parse_args(argv)
    items = parse_items(args.items)
    sweeps = {path: load_sweep(path, workers=1) for path, _ in items}
    if args.index_only:
        write_indexes(sweeps)
        return 0
    for path, ids in items:
        sweep = sweeps[path]
        for point in (sweep.points if ids is None else [sweep.points[i] for i in ids]):
            t0, c0 = time.time(), time.process_time()
            row = run_point(point)
            print(f"{os.path.basename(point.path)} {row['status']} steps={row['steps']} "
                  f"wall={time.time() - t0:.0f}s cpu={time.process_time() - c0:.0f}s "
                  f"{row['message']}", flush=True)
            if row["status"] == "interrupted":  # a signal: stop here, resume by rerunning
                write_indexes(sweeps)
                return int(row["exit_code"] or 130)
    write_indexes(sweeps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
