"""One membrane, two methods: the spectral solver and the triangular mesh on the same
harmonic odd membrane, and `oddmem.compare`'s verdict on the pair.

lam = mu = 2, kappa = 1, A_odd = 1 at kT = 1e-3 in the mesh's 16 x 16 box (16 x 16
sqrt(3)/2) at zero pressure: thermal length ~170, ten times the box, so both methods
must give the same harmonic spectra. `compare` tests every matched point of C_ff,
C_u1u1, C_u1u2, C_u2u2 at 99 % confidence, leaving out the q where the mesh's known
lattice shift exceeds its tolerance (compare/agreement.py states the rule).

    python examples/compare_methods.py            # 2 000 time units a run
    python examples/compare_methods.py --quick    # 300 time units (CI)

Writes OUT/spectral.h5, OUT/mesh.h5 and OUT/verdict.json (`oddmem compare --json` of
the pair); OUT defaults to ./compare_methods_output. Same as
`oddmem compare OUT/spectral.h5 OUT/mesh.h5`.
"""
import argparse
import math
import os

import oddmem
from oddmem.jsonsafe import dumps

BLOCKS = 40  # blocks per run: the standard errors come from the block means


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="300 time units a run")
    p.add_argument("--out", default="compare_methods_output", help="output folder")
    return p.parse_args()


def harmonic_pair(time):
    """(spectral, mesh) scenes of one membrane, each `time` units long in BLOCKS blocks
    of one sample per time unit; each method at a time step it integrates accurately."""
    samples = int(time) // BLOCKS * BLOCKS
    spectral = oddmem.Scene.default().replace({
        "model.lam": 2.0, "model.mu": 2.0, "model.kappa": 1.0, "model.A_odd": 1.0,
        "noise.kT": 1e-3, "domain.n": [16, 16], "domain.spacing": None,
        "domain.length": [16.0, 16 * math.sqrt(3) / 2], "run.block_samples": samples // BLOCKS,
        "run.dt": 0.2, "run.sample_every": 5, "run.steps": samples * 5,
        "run.equilibrate": 500, "run.initial": "harmonic", "run.seed": 3})
    # the mesh's explicit step is bounded by its lattice's linear stability (dt < 0.048)
    mesh = spectral.replace({"run.method": "mesh", "run.dt": 0.02, "run.sample_every": 50,
                             "run.steps": samples * 50, "run.equilibrate": 5000,
                             "run.initial": "flat"})
    return spectral, mesh


def main():
    args = parse_args()
    os.makedirs(args.out, exist_ok=True)
    runs = [oddmem.run(scene, f"{args.out}/{scene.run.method}.h5", overwrite=True,
                       progress=False)
            for scene in harmonic_pair(300.0 if args.quick else 2000.0)]
    verdict = oddmem.compare(*runs)
    print(f"{len(runs[0].blocks['ff'])} blocks of {runs[0].n_samples // BLOCKS} samples a run")
    print(f"{verdict['n_tests']} matched tests, max |z| = {verdict['max_abs_z']:.2f} "
          f"(threshold {verdict['z_threshold']:.2f} at 99 % confidence)")
    print("verdict:", "AGREE" if verdict["agree"] else "DISAGREE")
    with open(f"{args.out}/verdict.json", "w") as fh:
        fh.write(dumps(verdict))


if __name__ == "__main__":
    main()
