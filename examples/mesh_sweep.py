"""A small mesh production sweep: one odd membrane at three temperatures, as a sweep file
run by `oddmem sweep`, resumable, with its index.

The triangular mesh of the paper (lam = mu = 2, kappa = 1, A_odd = 1) at kT = 1e-3,
2e-3, 4e-3: all far in the harmonic regime (thermal length >= 95 lattice spacings), so
C_ff(q) / kT is the same at every temperature, and kT / (A kappa q^4 C_ff) at the
smallest q, the effective bending rigidity kappa^R, stays at the bare kappa up to the
lattice's own discretization shift (a few % at the smallest q of a small lattice).

    python examples/mesh_sweep.py             # 16 x 16 lattice, 10 000 time units a point
    python examples/mesh_sweep.py --quick     # 8 x 8 lattice, 600 time units (CI)
    python examples/mesh_sweep.py --workers 2 # the same points on a local Dask cluster

It writes OUT/base.toml and OUT/kT_sweep.toml and runs `oddmem sweep kT_sweep.toml
--workers N` (default 0: serially in this process); the run files and the index
(kT_sweep-index.csv / .json) land in OUT/kT_sweep/. Rerun the same command after an
interruption and only the unfinished points run (each resumes from its checkpoint).
OUT defaults to ./mesh_sweep_output (./mesh_sweep_quick with --quick).
"""
import argparse
import json
import math
import os
import sys


import oddmem
from oddmem.cli import main as oddmem_command

TEMPERATURES = [1e-3, 2e-3, 4e-3]


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="8 x 8 lattice, 600 time units")
    p.add_argument("--workers", type=int, default=0,
                   help="0: serial, in this process (default); N: a local Dask cluster")
    p.add_argument("--out", help="output folder")
    return p.parse_args()


def base_scene(n, time):
    """The mesh membrane on an n x n lattice (box n x n sqrt(3)/2, lattice constant 1),
    sampled in blocks of 3 relaxation times of its slowest bending mode,
    1 / (D_f kappa q_min^4), so that the block means are independent."""
    dt, every = 0.02, 25  # dt well inside the lattice's linear limit (0.048 here)
    scene = oddmem.Scene.default().replace({
        "run.method": "mesh", "model.lam": 2.0, "model.mu": 2.0, "model.kappa": 1.0,
        "model.A_odd": 1.0, "domain.n": [n, n], "domain.spacing": None,
        "domain.length": [float(n), n * math.sqrt(3) / 2], "run.dt": dt,
        "run.sample_every": every, "run.initial": "flat", "run.equilibrate": int(50 / dt)})
    q_min = 2 * math.pi / n
    block_time = 3 / (scene.noise.D_f * scene.model.kappa * q_min ** 4)
    per_block = math.ceil(block_time / (dt * every))
    blocks = max(round(time / (per_block * dt * every)), 2)
    return scene.replace({"run.block_samples": per_block,
                          "run.steps": blocks * per_block * every})


def sweep_text(temperatures):
    """The sweep file: the base scene next to it, one point per temperature."""
    grid = ", ".join(repr(kT) for kT in temperatures)
    return ('[sweep]\nbase = "base.toml"\nthreads = 1\n\n'
            f'[grid]\n"noise.kT" = [{grid}]\n')


def kappa_at_smallest_q(result):
    """kappa^R(q_min) = kappa C_ff^harmonic / C_ff along (q_min, 0), with its standard
    error from the block means."""
    harmonic = oddmem.theory(result.scene)["harmonic"]["ff"][0]
    per_block = result.blocks["ff"][:, 0, 1]
    mean, err = per_block.mean(), per_block.std(ddof=1) / math.sqrt(len(per_block))
    kappa = result.scene.model.kappa * harmonic / mean
    return kappa, kappa * err / mean


def print_index(folder, name):
    """The sweep's index (FOLDER/NAME-index.json), with kappa^R of each finished point."""
    with open(f"{folder}/{name}-index.json") as fh:
        index = json.load(fh)
    print(f"{'id':>3s} {'kT':>8s} {'status':>8s} {'steps':>8s} {'wall s':>7s}   kappa^R(q_min)")
    for row in index["points"]:
        line = (f"{row['id']:3d} {row['params']['noise.kT']:8.1e} {row['status']:>8s} "
                f"{row['steps']:8d} {row['wall_s']:7.1f}")
        if row["status"] == "done":
            result = oddmem.open_run(f"{folder}/{row['file']}")
            kappa, err = kappa_at_smallest_q(result)
            line += f"   {kappa:.3f} +- {err:.3f} (bare {result.scene.model.kappa:g})"
        print(line)
    print(f"index: {folder}/{name}-index.csv")


def main():
    args = parse_args()
    n, time = (8, 600.0) if args.quick else (16, 10000.0)
    out = args.out or ("mesh_sweep_quick" if args.quick else "mesh_sweep_output")
    os.makedirs(out, exist_ok=True)
    with open(f"{out}/base.toml", "w") as fh:
        fh.write(base_scene(n, time).to_toml())
    with open(f"{out}/kT_sweep.toml", "w") as fh:
        fh.write(sweep_text(TEMPERATURES))
    # exit 0: all points done; 1: some not done (the index says which); 2: invalid
    # input, e.g. files of another size in OUT; 130/143: interrupted, rerun to resume
    code = oddmem_command(["sweep", f"{out}/kT_sweep.toml", "--workers", str(args.workers)])
    if code in (0, 1):
        print_index(f"{out}/kT_sweep", "kT_sweep")
    sys.exit(code)


if __name__ == "__main__":
    main()
