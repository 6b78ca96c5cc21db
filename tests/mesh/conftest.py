"""Shared helpers of the mesh tests: scenes (tests/scenes.py's MESH and mesh_variant,
built on Scene.replace), block-mean spectra, distinct modes."""
import pytest

from ..scenes import mesh_variant


def mesh_scene(**keywords):
    """The text of a scene file: mesh_variant(**keywords).to_toml() (no template)."""
    return mesh_variant(**keywords).to_toml()


@pytest.fixture
def scene_of():
    """mesh_variant as a fixture: scene_of(n=(12, 12), kT=0.1, ...)."""
    return mesh_variant


def sample_spectra(solver, equilibrate, n_blocks, block_steps, sample_every):
    """Block means of ff and uu from a MeshSolver run: (ff, uu, ff_err, uu_err) with
    standard errors of the mean from the spread of the block means."""
    import numpy as np
    solver.advance(equilibrate)
    blocks_ff, blocks_uu = [], []
    for _ in range(n_blocks):
        acc = solver.new_accumulator()
        n = 0
        for _ in range(block_steps // sample_every):
            solver.advance(sample_every)
            solver.accumulate(acc)
            n += 1
        ff, uu = solver.full_spectra(acc, n)
        blocks_ff.append(ff)
        blocks_uu.append(uu)
    bff, buu = np.array(blocks_ff), np.array(blocks_uu)
    err = lambda b: b.std(axis=0, ddof=1) / np.sqrt(len(b))
    return bff.mean(0), buu.mean(0), err(bff), err(buu.real)


def half_plane(qx, qy, q_max):
    """Indices (iy, ix) of distinct modes (one of q, -q) with 0 < |q| < q_max."""
    out = []
    for iy, b in enumerate(qy):
        for ix, a in enumerate(qx):
            if 0 < a * a + b * b < q_max ** 2 and (b > 0 or (b == 0 and a > 0)):
                out.append((iy, ix))
    return out
