"""Wall time of one run-file commit (`RunWriter.flush`) of a large file: a 128^2 grid with
100 blocks (~125 MB), one new block per commit, best and median of 5 commits.

    PYTHONPATH=TREE python benchmarks/commit_cost.py /tmp/commit_cost.h5

Run it for two trees (e.g. before/after a change to oddmem/store/) alternately, in one
session, and compare the ratio (docs/validation/run_files.md).
"""
import os
import sys
import time

import numpy as np

from oddmem import store
from oddmem.scene import Scene

N, BLOCKS, COMMITS = 128, 100, 5


def main(out):
    # the default scene on the N x N grid (a text edit of "n = [32, 32]" had silently
    # stopped matching when the default grid became 24 x 24)
    scene = Scene.default().replace({"domain.n": [N, N]})
    for p in (out, out + ".prev"):
        if os.path.exists(p):
            os.remove(p)
    q = np.fft.fftfreq(N) * 2 * np.pi
    writer = store.RunWriter.create(out, scene, q, q, N * N, 1.0, 1)
    rng = np.random.default_rng(0)
    ff, uu = rng.random((N, N)), rng.random((N, N, 2, 2)) + 0j
    state = {"u": rng.random((2, N, N // 2 + 1)) + 0j, "f": rng.random((1, N, N // 2 + 1)) + 0j}
    checkpoint = {"arrays": state, "attrs": {"step": 0, "n_samples": 0, "rng": "x" * 300}}
    writer.flush(ff, uu, 0, [(ff, uu)] * BLOCKS, checkpoint, 0.0)
    times = []
    for i in range(COMMITS):
        t = time.perf_counter()
        writer.flush(ff, uu, i, [(ff, uu)], dict(checkpoint, attrs=dict(
            checkpoint["attrs"], step=i + 1)), 0.0)
        times.append(time.perf_counter() - t)
    times.sort()
    print(f"{os.path.getsize(out) / 1e6:.1f} MB, commit best {times[0] * 1e3:.0f} ms, "
          f"median {times[len(times) // 2] * 1e3:.0f} ms")


if __name__ == "__main__":
    main(sys.argv[1])
