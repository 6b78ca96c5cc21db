"""Shared helpers of the mesh tests: scene text builder."""
import pytest

from oddmem.scene import parse_scene


def mesh_scene(n=(8, 8), lam=2.0, mu=1.5, kappa=1.0, K_odd=0.0, A_odd=0.0, kT=0.0, dt=0.01,
               steps=100, C2=0.0, force="conservative", integrator="baoab", barostat=None,
               equilibrate=0, sample_every=1, block_samples=10, seed=1, threads=1,
               D=1.0, D_f=1.0, extra_run="", check_every=100):
    baro = "" if barostat is None else (f"[barostat]\ntarget = {barostat[0]}\n"
                                        f"tau = {barostat[1]}\n")
    text = f"""
[model]
lam = {lam}
mu = {mu}
kappa = {kappa}
K_odd = {K_odd}
A_odd = {A_odd}
[noise]
kT = {kT}
D = {D}
D_f = {D_f}
[domain]
n = [{n[0]}, {n[1]}]
[run]
method = "mesh"
dt = {dt}
steps = {steps}
equilibrate = {equilibrate}
sample_every = {sample_every}
block_samples = {block_samples}
seed = {seed}
threads = {threads}
check_every = {check_every}
{extra_run}
[mesh]
C2 = {C2}
force = "{force}"
integrator = "{integrator}"
{baro}"""
    return text


@pytest.fixture
def scene_of():
    return lambda **kw: parse_scene(mesh_scene(**kw))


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
