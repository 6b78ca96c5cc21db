"""What the real-space passes would cost if their data stayed in cache: the strain and the
fluxes (`spectral.kernels.nonlinear_passes`) on the whole padded grid against the same
pass on a block of rows that stays in L1 or L2 (the table gives each block's size),
scaled to the whole grid.

    python benchmarks/pass_blocks.py [--sizes 64 128 256] [--blocks 4 8 16 32]

This bounds what fusing these passes into row blocks of the transforms could save
(docs/validation/spectral_step.md, session 8). d_c = 1, one thread, CPU time per whole
padded grid (2N x 2N, FFTW's in-place row padding), interleaved rounds, minimum kept.
The stress is the identity, so the fluxes equal the slopes and no denormals build up
over repeated calls.
"""
from __future__ import annotations

import argparse
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from spectral_step import interleaved  # noqa: E402  (spectral.fft first: see there)
from spectral.kernels import nonlinear_passes  # noqa: E402


def buffers(rows, mx):
    """Slopes (2, rows, padded row), strain out (3, ...), identity stress (3, ...)."""
    width = 2 * (mx // 2 + 1)
    slopes = np.random.default_rng(0).random((2, rows, width))
    strain = np.zeros((3, rows, width))
    stress = np.zeros((3, rows, width))
    stress[0] = stress[2] = 1.0
    return slopes, strain, stress


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 128, 256])
    ap.add_argument("--blocks", type=int, nargs="+", default=[4, 8, 16, 32])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    P = nonlinear_passes(1, False)
    print(f"{'N':>4} {'rows':>6} {'block KiB':>9} {'strain ms':>10} {'fluxes ms':>10}  "
          "(per whole padded grid, one thread)")
    for n in args.sizes:
        my = mx = 2 * n
        jobs = {}
        for rows in [my] + args.blocks:
            g, s, t = buffers(rows, mx)
            jobs[("strain", rows)] = (lambda g=g, s=s, mx=mx: P.membrane_strain(g, s, mx), 1)
            jobs[("flux", rows)] = (lambda g=g, t=t, mx=mx: P.flexural_flux(t, g, mx), 1)
        best = interleaved(jobs, args.repeats)
        for rows in [my] + args.blocks:
            kib = 5 * rows * 2 * (mx // 2 + 1) * 8 / 1024
            label, scale = ("all" if rows == my else str(rows)), my / rows
            print(f"{n:>4} {label:>6} {kib:9.0f} "
                  f"{best[('strain', rows)][1] * scale * 1e3:10.3f} "
                  f"{best[('flux', rows)][1] * scale * 1e3:10.3f}")


if __name__ == "__main__":
    main()
