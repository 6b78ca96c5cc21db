"""Both solvers reproduce short recorded trajectories to rounding.

`tests/data/scheme_trajectories.npz` holds short trajectories of every time-stepping
branch (spectral ETD1/ETD2 in spectral/timestep.py, mesh BAOAB-limit/Euler in
mesh/timestep.py): after 1 and after 20 steps (CHUNKS), every state array and every
number of the solver's checkpoint `state()` (not the FFTW wisdom, which is not a
result) for each case of CASES: spectral order 1 and 2, the linear equations, with and
without [acceleration] (bare and measured) and [barostat]; mesh BAOAB-limit and Euler,
with and without [acceleration] and [barostat], the paper force and kT = 0. They were
recorded on an x86-64 Intel Xeon (the numba, numpy and FFTW of pyproject; `--write`
below) by the stepping code before the schemes were separated from the physics.

Tolerance, from rounding. Another CPU rounds differently (FFTW picks other codelets for
other vector units, numpy dispatches other SIMD loops, numba compiles for another
target), so a float quantity q of chunk i, after n_i steps, matches when

    max |q - q_rec| <= n_i * ULPS_PER_STEP * A_i * eps * S,

S its scale (the largest |q_rec| over the recorded chunks), eps = 2.2e-16.
* ULPS_PER_STEP = 25 bounds what one step's roundings change, in ulps of the scale: an
  output of the order-2 step passes through 4 transform batches (predictor and
  corrector, inverse and forward) of log2(12 * 8) < 7 butterfly levels that round by at
  most half an ulp each (14 ulps), and about 20 pointwise operations (10 ulps); the
  mesh step's force sums are shorter.
* A_i >= 1 is the case's own amplification, measured in the test (`amplification`):
  the largest change of chunk i's quantities, in ulps of their scale, per ulp of the
  scale added to the state before chunk i (`nudge`). It is about 1 for bounded
  trajectories; 8-15 where the barostat's virial pressure (a difference) or measured
  acceleration factors pass a rounding on; 80-250 in the mesh's measured-acceleration
  window after one step (the spectrum of displacements about 1/500 of the positions it
  is computed from); 10 and 1700 in the two spectral measured-acceleration cases, whose
  recorded fields grow by up to 1e35 (factors a up to 4600, far past the stability of
  the explicit nonlinear terms; the runaway check is off in these 20 steps).
Integers and flags (step counts, window counts) match exactly, NaN where NaN.

Measured against the Xeon's record on an AMD EPYC (AVX-512), with FFTW's estimate and
measure plans, each with and without FFTW_UNALIGNED (no SIMD codelets), and again with
numba compiling for a generic x86-64 (NUMBA_CPU_NAME=generic) and numpy's SIMD loops
limited to its baseline (NPY_DISABLE_CPU_FEATURES="AVX512_ICL X86_V4 X86_V3"): every
quantity is within 3.1 % of its tolerance (bounded spectral cases at most 7 ulps of the
scale, the measured-acceleration ones 926 ulps at A = 1700; the mesh bitwise with
native numba, at most 41 ulps for the generic target). A real change is far outside:
one part in 1e12 on dt, kappa or mu (`test_a_change_of_one_part_in_1e12_is_outside_
rounding`), another seed by 1e13 times the tolerance.

A change that is meant to change roundings (kernels fused, terms regrouped) still passes;
one that changes the numbers rewrites the record with `python -m
tests.test_recorded_trajectories --write` and says so in its commit. The schemes' own
exact tests are tests/test_timestep_schemes.py; exact equality within one process
(resume, 1 vs 2 threads, the same seed twice) is tested where it is a property.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from spectral import fft

from .scenes import MESH as BASE_MESH
from .scenes import variant

REFERENCE = Path(__file__).parent / "data" / "scheme_trajectories.npz"
CHUNKS = (1, 19)  # steps between records (the mesh advances a chunk in one call)
EPS = np.finfo(np.float64).eps
ULPS_PER_STEP = 25  # what one step's roundings can change, in ulps of the scale (above)
NUDGE_ULPS = 1024  # the nudge that measures a case's amplification (nudge)
MAX_AMPLIFICATION = 1e6  # beyond it a record could not tell a rounding from a change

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


def nudge(solver):
    """Add NUDGE_ULPS ulps of its scale (+ or -, seeded) to every nonzero component of
    the solver's state: NUDGE_ULPS roundings' worth, to measure how far a case carries a
    rounding (large enough that the roundings of the nudged run do not blur it)."""
    fields = (solver.pos,) if hasattr(solver, "pos") else (solver.u, solver.f)
    signs = np.random.default_rng(0)
    for field in fields:
        x = field.view(np.float64)
        x += (NUDGE_ULPS * EPS * np.abs(x).max() * signs.choice((-1.0, 1.0), x.shape)
              * (x != 0))


def nudged_before(chunk):
    """A `record` hook that nudges the state before chunk `chunk` only."""
    def hook(solver, i):
        if i == chunk:
            nudge(solver)
    return hook


def record(solver, advance, before_chunk=None):
    """{name: array} of the solver's state after each chunk of CHUNKS (advance(n) steps
    it n times); before_chunk(solver, i) before chunk i, if given."""
    out = {}
    for i, chunk in enumerate(CHUNKS):
        if before_chunk is not None:
            before_chunk(solver, i)
        advance(chunk)
        arrays, attrs = solver.state()
        for key, value in arrays.items():
            if key != "fftw_wisdom":
                out[f"{i}/{key}"] = np.array(value)
        for key, value in attrs.items():
            if isinstance(value, (int, float, bool, np.number)):
                out[f"{i}/{key}"] = np.array(value)
        if solver.scene.run.method == "mesh":  # the barostat's last virial pressure
            # (pressure_buf: its name in the code that wrote the record)
            out[f"{i}/pressure_buf"] = solver.work.pressure.copy()
    return out


def trajectory(scene, before_chunk=None):
    """The recorded quantities of `scene`'s run (record)."""
    if scene.run.method == "mesh":
        from mesh.solver import MeshSolver
        solver = MeshSolver(scene)
        return record(solver, solver.advance, before_chunk)
    from spectral.solver import SpectralSolver
    solver = SpectralSolver(scene)

    def advance(n):
        for _ in range(n):
            solver.step()
    return record(solver, advance, before_chunk)


def scale(values, key):
    """The largest |value| of quantity `key` ("i/name") over the recorded chunks."""
    name = key.split("/", 1)[1]
    return max(np.nanmax(np.abs(values[f"{i}/{name}"]), initial=0.0)
               for i in range(len(CHUNKS)))


def ulps_of_scale(got, want, key):
    """max |got - want| of quantity `key` in ulps of its scale in `want`; inf where
    NaNs sit elsewhere or a zero-scale quantity is not zero."""
    a, b = got[key], want[key]
    if not np.array_equal(np.isnan(a), np.isnan(b)):
        return np.inf
    diff = np.nanmax(np.abs(a - b), initial=0.0)
    unit = EPS * scale(want, key)
    return diff / unit if unit > 0 else (0.0 if diff == 0 else np.inf)


def amplification(run, plain):
    """[A_i >= 1 per chunk i]: the largest change of chunk i's quantities, in ulps of
    their scale, per ulp of the scale that `nudge` adds before chunk i (run(hook) ->
    the case's record with that `record` hook, plain = run(None))."""
    gains = []
    for i in range(len(CHUNKS)):
        nudged = run(nudged_before(i))
        gains.append(max([1.0] + [ulps_of_scale(nudged, plain, k) / NUDGE_ULPS
                                  for k, v in plain.items()
                                  if k.startswith(f"{i}/") and v.dtype.kind in "fc"]))
    return gains


def outside_rounding(got, want, gains):
    """[(key, difference, tolerance)] of the recorded quantities that `got` misses:
    floats of chunk i by more than (steps up to its end) * ULPS_PER_STEP * gains[i]
    ulps of their scale, integers and flags at all."""
    misses = []
    for key, value in want.items():
        chunk = int(key.split("/", 1)[0])
        if value.dtype.kind not in "fc":
            if not np.array_equal(got[key], value):
                misses.append((key, f"{got[key]} != {value}", "exact"))
            continue
        tolerance = sum(CHUNKS[:chunk + 1]) * ULPS_PER_STEP * gains[chunk]
        ulps = ulps_of_scale(got, want, key)
        if not ulps <= tolerance:
            misses.append((key, f"{ulps:.3g} ulps", f"{tolerance:.3g} ulps"))
    return misses


def assert_matches_to_rounding(case, want, run):
    """Fails, naming every quantity outside rounding with its difference and tolerance
    in ulps of its scale, unless run(None) (the case's record; run(hook): with that
    `record` hook) matches `want` to rounding; the amplifications come from nudged
    runs."""
    got = run(None)
    assert set(got) == set(want), (case, sorted(set(got) ^ set(want)))
    gains = amplification(run, got)
    assert max(gains) < MAX_AMPLIFICATION, f"{case}: a rounding grows {max(gains):.3g}-fold"
    misses = outside_rounding(got, want, gains)
    if misses:
        pytest.fail(
            f"{case}: outside rounding (steps x {ULPS_PER_STEP} ulps of the scale x the "
            f"case's amplification per chunk, {', '.join(f'{g:.3g}' for g in gains)}): "
            + "; ".join(f"{k} differs by {d} (tolerance {t})" for k, d, t in misses)
            + ". A change meant to change the numbers rewrites the record: "
            "python -m tests.test_recorded_trajectories --write")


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
def test_trajectory_matches_the_recorded_one_to_rounding(case, reference):
    want = reference[case]
    assert_matches_to_rounding(case, want, lambda hook: trajectory(CASES[case], hook))
    # the trajectory moved: a solver that did nothing would not match a non-trivial one
    first = [k for k in want if k.startswith("0/")]
    assert any(not np.array_equal(want[k], want["1/" + k[2:]]) for k in first)


# one modulus or dt changed by one part in `relative`: every case the change reaches is
# outside rounding (measured: a 1e-12 change of dt fails every spectral case by 8-45x
# its tolerance, of kappa or mu by 2-14x; the mesh's positions, whose scale is the box,
# take 1e-11 on dt: 11x for BAOAB, 1800x with measured factors)
REAL_CHANGES = [("spectral_order2", "run.dt", 1e-12),
                ("spectral_order2_bare_baro", "model.kappa", 1e-12),
                ("spectral_order2_measured", "run.dt", 1e-12),
                ("mesh_baoab", "run.dt", 1e-11),
                ("mesh_euler_measured", "run.dt", 1e-11)]


@pytest.mark.parametrize("case,key,relative", REAL_CHANGES)
def test_a_change_of_one_part_in_1e12_is_outside_rounding(case, key, relative, reference):
    scene = CASES[case]
    section, name = key.split(".")
    changed = scene.replace({key: getattr(getattr(scene, section), name) * (1 + relative)})
    gains = amplification(lambda hook: trajectory(scene, hook), trajectory(scene))
    misses = outside_rounding(trajectory(changed), reference[case], gains)
    assert misses, f"{case}: {key} x (1 + {relative:g}) is within rounding"


@pytest.fixture
def fftw_without_simd(monkeypatch):
    """FFTW plans with FFTW_UNALIGNED: no SIMD codelets (FFTW's manual), the codelets of
    another machine's vector unit as far as FFTW can be told."""
    plans = fft._batch_plans

    def unaligned(src, dst, n, direction, flags, threads, axes=(-2, -1)):
        return plans(src, dst, n, direction, tuple(flags) + ("FFTW_UNALIGNED",), threads,
                     axes)
    monkeypatch.setattr(fft, "_batch_plans", unaligned)


@pytest.mark.parametrize("case", sorted(c for c in CASES if c.startswith("spectral")))
def test_fftw_without_simd_matches_the_recorded_trajectory_to_rounding(
        case, reference, fftw_without_simd):
    """The tolerance covers other codelets: FFTW without SIMD (on the AMD EPYC where
    this was measured, every case that transforms, 8 of 10, changes bits; all stay
    within 1 % of their tolerance)."""
    assert_matches_to_rounding(case, reference[case],
                               lambda hook: trajectory(CASES[case], hook))


def write_reference():
    arrays = {f"{case}:{key}": value for case, scene in CASES.items()
              for key, value in trajectory(scene).items()}
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)
    print(f"{REFERENCE}: {len(arrays)} arrays, {REFERENCE.stat().st_size} bytes")


if __name__ == "__main__" and "--write" in sys.argv:
    write_reference()
