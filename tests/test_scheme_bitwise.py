"""The time-stepping schemes (spectral ETD1/ETD2 in spectral/timestep.py, mesh
BAOAB-limit/Euler in mesh/timestep.py) step bitwise as the code did before they were
separated from the physics (issue 12).

`tests/data/scheme_trajectories.npz` holds short trajectories recorded by the stepping
code as it was before the refactor (commit 6f5c99e, `python -m tests.test_scheme_bitwise
--write` run there): after every chunk of steps, every state array and every number of
the solver's checkpoint `state()` (not the FFTW wisdom, which is not a result) for each
case of CASES: spectral order 1 and 2, the linear equations, with and without
[acceleration] (bare and measured) and [barostat]; mesh BAOAB-limit and Euler, with and
without [acceleration] and [barostat], the paper force and kT = 0.

The comparison is exact (np.array_equal): the refactor must not change one rounding.
The reference was recorded on this project's machine kind (x86-64, the numba and FFTW of
pyproject); a CPU with other vector units could round FFTW's codelets differently, and
then every spectral case would differ by ~1e-16 relative: the failure message gives the
largest relative difference to tell that from a real change. A later change that is
meant to change roundings (kernels fused, terms regrouped) rewrites the reference with
`--write` and says so in its commit; the schemes' own exact tests are
tests/test_timestep_schemes.py.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from .scenes import MESH as BASE_MESH
from .scenes import variant

REFERENCE = Path(__file__).parent / "data" / "scheme_trajectories.npz"
CHUNKS = (1, 19)  # steps between records (the mesh advances a chunk in one call)

# odd moduli, kT > 0, small grids: every branch of the schemes in 20 steps
SPECTRAL = variant("spectral", {
    "model.lam": 2.0, "model.K_odd": 0.3, "model.A_odd": 0.2, "noise.kT": 0.5,
    "domain.n": [12, 8], "run.dt": 0.01, "run.steps": 20, "run.equilibrate": 16,
    "run.sample_every": 2, "run.block_samples": 10, "run.seed": 7, "run.check_every": 100})
MESH = BASE_MESH.replace({
    "model.K_odd": 0.4, "model.A_odd": 0.3, "noise.kT": 0.1, "run.steps": 20,
    "run.equilibrate": 16, "run.seed": 11, "mesh.C2": 0.3})

BARO = {"barostat": {"tau": 0.5}}
BARE = {"acceleration": {"reference": "bare", "max_factor": 6.0}}
MEASURED = {"acceleration": {"reference": "measured"}}


def _cases():
    spectral = {
        "order1": {"spectral.order": 1},
        "order2": {},
        "linear": {"spectral.nonlinear": False},
        "order1_baro": {"spectral.order": 1, **BARO},
        "order2_baro": BARO,
        "order1_bare": {"spectral.order": 1, **BARE},
        "order2_bare_baro": {**BARE, **BARO},
        "order2_measured": MEASURED,
        "order1_measured_baro": {"spectral.order": 1, **MEASURED, **BARO},
        "linear_bare": {"spectral.nonlinear": False, **BARE},
    }
    euler = {"mesh.integrator": "euler"}
    mesh = {
        "baoab": {},
        "euler": euler,
        "baoab_baro": BARO,
        "euler_baro": {**euler, **BARO},
        "baoab_paper_kT0": {"mesh.force": "paper", "noise.kT": 0.0},
        "baoab_bare": BARE,
        "euler_bare_baro": {**euler, **BARE, **BARO},
        "baoab_measured_baro": {**MEASURED, **BARO},
        "euler_measured": {**euler, **MEASURED},
        "baoab_bare_kT0": {**BARE, "noise.kT": 0.0},
    }
    out = {f"spectral_{k}": SPECTRAL.replace(v) for k, v in spectral.items()}
    out.update({f"mesh_{k}": MESH.replace(v) for k, v in mesh.items()})
    return out


CASES = _cases()


def trajectory(scene):
    """{name: array} of the solver's state after each chunk of CHUNKS."""
    if scene.run.method == "mesh":
        from mesh.solver import MeshSolver
        solver = MeshSolver(scene)
        steps = solver.advance
    else:
        from spectral.solver import SpectralSolver
        solver = SpectralSolver(scene)

        def steps(n):
            for _ in range(n):
                solver.step()
    out = {}
    for i, chunk in enumerate(CHUNKS):
        steps(chunk)
        arrays, attrs = solver.state()
        for key, value in arrays.items():
            if key != "fftw_wisdom":
                out[f"{i}/{key}"] = np.array(value)
        for key, value in attrs.items():
            if isinstance(value, (int, float, bool, np.number)):
                out[f"{i}/{key}"] = np.array(value)
        if scene.run.method == "mesh":  # the barostat's last virial pressure
            # (pressure_buf: its name in the pre-refactor code that wrote the reference)
            work = getattr(solver, "work", None)
            buf = solver.pressure_buf if work is None else work.pressure
            out[f"{i}/pressure_buf"] = buf.copy()
    return out


def _load():
    with np.load(REFERENCE) as z:
        ref = {}
        for name in z.files:
            case, key = name.split(":", 1)
            ref.setdefault(case, {})[key] = z[name]
    return ref


@pytest.fixture(scope="module")
def reference():
    return _load()


def test_reference_covers_every_case(reference):
    assert set(reference) == set(CASES)


@pytest.mark.parametrize("case", sorted(CASES))
def test_trajectory_is_bitwise_the_pre_refactor_one(case, reference):
    got, want = trajectory(CASES[case]), reference[case]
    assert set(got) == set(want)
    for key, value in want.items():
        if not np.array_equal(got[key], value, equal_nan=True):
            diff = np.abs(got[key] - value).max() / max(np.abs(value).max(), 1e-300)
            pytest.fail(f"{case} {key}: differs (largest relative difference {diff:.3g}); "
                        "a change meant to change roundings (a fused kernel) regenerates "
                        "the reference: python -m tests.test_scheme_bitwise --write")
    # the trajectory moved: a solver that did nothing would not match a non-trivial one
    first = [k for k in want if k.startswith("0/")]
    assert any(not np.array_equal(want[k], want["1/" + k[2:]]) for k in first)


def write_reference():
    arrays = {f"{case}:{key}": value for case, scene in CASES.items()
              for key, value in trajectory(scene).items()}
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)
    print(f"{REFERENCE}: {len(arrays)} arrays, {REFERENCE.stat().st_size} bytes")


if __name__ == "__main__" and "--write" in sys.argv:
    write_reference()
