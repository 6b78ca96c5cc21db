"""BAOAB-limit vs Euler-Maruyama, the barostat (with the plain, the Fourier-accelerated and
the exponential in-plane step), determinism, the counter-based normals."""
import numpy as np
import pytest
from scipy import stats

from mesh.energy import bending_energy, total_energy
from mesh.probe import lattice_wavevectors
from mesh.stability import linear_dt_limit
from mesh.solver import MeshSolver

from ..reference import triangular_flexural_symbol
from ..scenes import mesh_variant
from ..stat_family import assert_family, chi2_p_value, mean_p_value, t_to_z


def mean_bending_energy(scene_of, integrator, dt, steps, seed):
    """Block values of <E_bend> / ((N - 1) kT / 2) - 1 (equipartition: exactly 0)."""
    kT = 1e-4
    s = MeshSolver(scene_of(n=(8, 8), lam=1.0, mu=1.0, kT=kT, dt=dt, integrator=integrator,
                            seed=seed, threads=1))
    s.advance(2000)
    blocks = []
    for _ in range(20):
        e = []
        for _ in range(steps // 20 // 10):
            s.advance(10)
            e.append(bending_energy(s.pos, s.lat, s.box0, s.khat))
        blocks.append(np.mean(e) / ((s.n - 1) * kT / 2) - 1)
    return np.array(blocks)


def mean_and_error(blocks):
    return blocks.mean(), blocks.std(ddof=1) / np.sqrt(blocks.size)


def euler_prediction(scene_of, dt):
    """Exact Euler-Maruyama stationary error of <E_bend> for the harmonic sheet: mode q
    (rate lam_q = D_f S(q)) has variance kT / (S (1 - dt lam_q / 2)), so the relative
    error is the mode mean of 1 / (1 - dt lam_q / 2) - 1 = dt <lam>/2 + O(dt^2)."""
    lam = np.array([triangular_flexural_symbol(*q, 1.0) for q in lattice_wavevectors(8)])
    return np.mean(1 / (1 - dt * lam / 2) - 1)


def test_baoab_limit_exact_euler_first_order(scene_of):
    """Harmonic regime: BAOAB-limit samples the exact Gaussian at any stable dt (its
    configurational error is O(dt^2), here zero); Euler-Maruyama's error is first order
    and equals its exact discrete-time value at each dt; and the *measured* Euler errors
    scale between the largest and smallest dt with the exact discrete-time exponent
    (1.17 here; 0 for a dt-independent bias, 2 for a second-order one). One family
    (chi-square of the 6 z-scores, and the slope) at alpha = 1e-4."""
    dt_max = linear_dt_limit(MeshSolver(scene_of(n=(12, 12), lam=1.0, mu=1.0)))
    dts = dt_max * np.array([0.4, 0.2, 0.1])
    z, euler, preds = [], [], []
    for dt in dts:
        e, de = mean_and_error(mean_bending_energy(scene_of, "euler", dt, 60000, 3))
        b, db = mean_and_error(mean_bending_energy(scene_of, "baoab", dt, 60000, 4))
        pred = euler_prediction(scene_of, dt)
        print(f"dt = {dt:.4f}: Euler {e:+.4f} +- {de:.4f} (exact {pred:+.4f}), "
              f"BAOAB {b:+.4f} +- {db:.4f} (exact 0)")
        z += [t_to_z((e - pred) / de, 19), t_to_z(b / db, 19)]
        euler.append((e, de))
        preds.append(pred)
    family = chi2_p_value(z, "Euler - exact, BAOAB - 0")
    (e_hi, de_hi), (e_lo, de_lo) = euler[0], euler[-1]
    slope = np.log(e_hi / e_lo) / np.log(dts[0] / dts[-1])
    slope_err = np.hypot(de_hi / e_hi, de_lo / e_lo) / np.log(dts[0] / dts[-1])
    exact_slope = np.log(preds[0] / preds[-1]) / np.log(dts[0] / dts[-1])
    family[f"measured Euler order {slope:.3f} +- {slope_err:.3f} (exact {exact_slope:.3f})"
           ] = 2 * stats.norm.sf(abs(slope - exact_slope) / slope_err)
    assert_family(family)
    assert 1.0 < exact_slope < 1.3  # first order, with its O(dt^2) correction at 0.4 dt_max


def test_barostat_reaches_target_at_zero_temperature(scene_of):
    for target in (0.0, -0.02, 0.03):
        s = MeshSolver(scene_of(n=(8, 8), lam=1.0, mu=1.0, C2=0.2, K_odd=0.3, dt=0.02,
                                barostat=(target, 2.0)))
        s.pos[:, :2] *= 0.99  # start compressed
        s.box_scale = 0.99
        s.advance(3000)
        assert abs(s.pressure() - target) < 1e-6, (target, s.pressure())


# the in-plane steps, each rescaling x, y by the barostat's factor in its own update
# kernel (mesh.timestep): scene changes and dt (about 0.4 of each step's linear limit on
# the 12 x 12 sheet of the finite-temperature test: 0.048 plain, 0.030 accelerated; the
# exponential step's in-plane part is exact, its flexural part the plain one)
STEPS = {"plain": ({}, 0.02),
         "accelerated": ({"acceleration": {"reference": "bare"}}, 0.0125),
         "exponential": ({"mesh.inplane": "exponential"}, 0.02)}


@pytest.mark.parametrize("step", sorted(STEPS))
def test_barostat_scales_a_homogeneous_flat_sheet_with_its_box(scene_of, step):
    """kT = 0, a flat sheet compressed by 1 % (odd K_odd = 0.3, C2 = 0.2): on a
    homogeneously strained lattice every vertex is a centre of symmetry, so the forces
    vanish and a step only rescales x, y by the Berendsen factor s'/s = 1 + dt (P -
    P_target) / (2 tau B), B = lam + 8 C2 + mu the linear sheet's bulk modulus (supplement
    S-2 "Barostat", DESIGN 3.4), with P computed here from the energy. Over 3 tau (s from
    0.99 to 0.9995) every step's factor is that one to 1e-9 and the vertices stay at s
    times the reference lattice to 1e-13 of the box: an update that ignores s' leaves
    them 0.036 behind (checked for the accelerated and the exponential update; the box
    area of test_barostat_box_area_is_that_of_the_plain_step does not see it)."""
    changes, dt = STEPS[step]
    s = MeshSolver(scene_of(n=(8, 8), lam=1.0, mu=1.0, C2=0.2, K_odd=0.3, dt=dt,
                            barostat=(0.0, 2.0), changes=changes))
    ref = s.lat.ref[:, :2].copy()
    s.pos[:, :2] *= 0.99
    s.box_scale = 0.99
    rate = dt / (2 * 2.0 * (1.0 + 8 * 0.2 + 1.0))
    for _ in range(int(6.0 / dt)):
        before, pressure = s.box_scale, independent_pressure(s)
        s.advance(1)
        assert s.box_scale / before - 1 == pytest.approx(rate * pressure, rel=1e-9)
    assert s.box_scale > 0.9993
    assert np.abs(s.pos[:, :2] - s.box_scale * ref).max() < 1e-13 * s.box0.max()
    assert np.all(s.pos[:, 2] == 0.0)


def independent_pressure(s, h=1e-6):
    """P of the stored state computed here, not by the solver: the ideal term N kT / A
    (each vertex's two in-plane coordinates scale with the box; z does not) plus
    -dE/dA for an in-plane rescaling of positions and box, by central differences of the
    reference energy (mesh.energy: stretching, C2 and dihedral springs)."""
    pos, scale = s.pos.copy(), s.box_scale
    area = s.area * scale ** 2

    def energy(x):
        p = pos.copy()
        p[:, :2] *= x
        s.box_scale = scale * x
        return total_energy(s, p)
    dE = (energy(1 + h) - energy(1 - h)) / (2 * h)
    s.box_scale = scale
    return s.n * s.kT / area - dE / (2 * area)   # dA/dx = 2 A at x = 1


@pytest.mark.parametrize("target", [0.0, 0.04])
def test_barostat_mean_pressure_at_finite_temperature(scene_of, target):
    """The mean of the pressure computed from the stored states (independent of the
    kernel's virial) equals the target at kT = 0.05, where the ideal term N kT / A = 0.058
    is 6x the target and ~100 standard errors: a missing or doubled ideal term fails.
    Each state's solver pressure() equals the independent value. One family at
    alpha = 1e-4."""
    s = MeshSolver(scene_of(n=(12, 12), lam=1.0, mu=1.0, kT=0.05, dt=0.02, C2=0.2,
                            barostat=(target, 1.0), threads=1, seed=8))
    s.advance(5000)
    blocks = []
    for _ in range(20):
        p = []
        for _ in range(40):
            s.advance(25)
            p.append(independent_pressure(s))
            assert s.pressure() == pytest.approx(p[-1], rel=1e-6, abs=1e-8)
        blocks.append(np.mean(p))
    assert_family(mean_p_value(blocks, target, "<P>"))
    print(f"<P> = {np.mean(blocks):.5f} (ideal term N kT / A = {s.n * 0.05 / s.area:.4f}),"
          f" s = {s.box_scale:.5f}")
    if target == 0.0:
        assert s.box_scale < 1.0  # thermal contraction of the projected area


# zero pressure at kT = 0.05 on 12 x 12: thermal contraction s^2 - 1 = -2.2 %
AREA_SHEET = dict(n=(12, 12), lam=1.0, mu=1.0, kT=0.05, C2=0.2, barostat=(0.0, 1.0),
                  threads=1)


def area_blocks(step, seed, block_time, n_blocks=40):
    """Block means of s^2 (the box area over the reference area) of a STEPS[step] run of
    AREA_SHEET after 100 time units, sampled every 0.1."""
    changes, dt = STEPS[step]
    s = MeshSolver(mesh_variant(**AREA_SHEET, dt=dt, seed=seed, changes=changes))
    s.advance(round(100 / dt))
    every = round(0.1 / dt)
    blocks = []
    for _ in range(n_blocks):
        area = []
        for _ in range(round(block_time / 0.1)):
            s.advance(every)
            area.append(s.box_scale ** 2)
        blocks.append(np.mean(area))
    return np.array(blocks)


@pytest.fixture(scope="module")
def plain_area():
    return area_blocks("plain", seed=31, block_time=100.0)


@pytest.mark.parametrize("step, block_time", [("accelerated", 20.0), ("exponential", 100.0)])
def test_barostat_box_area_is_that_of_the_plain_step(step, block_time, plain_area):
    """The statics do not depend on the mobility: under the barostat the mean box area of
    the Fourier-accelerated and of the exponential in-plane step equals the plain step's
    (independent seeds; two-sample z with block errors). Blocks are 100 time units for
    the plain and exponential steps (13 relaxation times of the slowest flexural mode;
    the block error is converged from 50 on: 1.06e-4, 1.09e-4 at 100), 20 for the
    accelerated one (converged from 10: 4.1e-5, 4.3e-5), 40 blocks each; the difference
    is known to +- 1.2e-4, 0.005 % of the area, 0.5 % of the contraction. One family at
    alpha = 1e-4 per step."""
    fast = area_blocks(step, seed=32, block_time=block_time)
    err = np.hypot(*(b.std(ddof=1) / np.sqrt(b.size) for b in (fast, plain_area)))
    z = (fast.mean() - plain_area.mean()) / err
    print(f"{step}: <s^2> = {fast.mean():.5f}, plain {plain_area.mean():.5f} +- {err:.1e}")
    assert_family({f"{step} - plain <s^2> = {fast.mean():.5f} - {plain_area.mean():.5f} "
                   f"(z = {z:.2f})": 2 * stats.norm.sf(abs(z))})
    assert plain_area.mean() < 0.99  # the contraction is there


@pytest.mark.parametrize("threads", [1, 2])
def test_same_seed_same_trajectory_any_thread_count(scene_of, threads):
    kw = dict(n=(10, 8), lam=1.0, mu=1.0, K_odd=0.4, A_odd=0.2, C2=0.2, kT=0.05, dt=0.01,
              barostat=(0.0, 1.0), seed=42)
    a = MeshSolver(scene_of(threads=1, **kw))
    assert not a.parallel
    a.advance(300)
    b = MeshSolver(scene_of(threads=threads, **kw))
    b.parallel = threads > 1  # force the parallel kernels on this small sheet
    b.advance(300)
    assert np.array_equal(a.pos, b.pos) and a.box_scale == b.box_scale
    c = MeshSolver(scene_of(threads=threads, **dict(kw, seed=43)))
    c.advance(300)
    assert not np.array_equal(a.pos, c.pos)
    d = MeshSolver(scene_of(threads=threads, changes={"run.stream": 1}, **kw))
    d.advance(300)
    assert not np.array_equal(a.pos, d.pos)  # [run] stream: an independent stream


def test_counter_based_normals_are_standard_normal():
    """3e6 draws: mean, variance, kurtosis within 4 standard errors; KS test; no
    correlation between consecutive steps; the ziggurat's fast path takes the share of
    the draws its tables say (equal-area layers: the mean of X[i+1] / X[i], 97.2 %)."""
    from scipy import stats

    from mesh import kernels as K
    from oddmem.counter_noise import ZIG_RATIO
    a, b = np.zeros((1_000_000, 3)), np.zeros((1_000_000, 3))
    scratch = np.zeros((10_000, 300))
    K.fill_normals(a, np.uint64(987654321), 3, 100, scratch)
    K.fill_normals(b, np.uint64(987654321), 4, 100, scratch)
    x = a.ravel()
    n = x.size
    assert abs(x.mean()) < 4 / np.sqrt(n)
    assert abs(x.var() - 1) < 4 * np.sqrt(2 / n)
    assert abs(stats.kurtosis(x)) < 4 * np.sqrt(24 / n)
    assert stats.kstest(x, "norm").pvalue > 1e-3
    assert abs(np.corrcoef(x, b.ravel())[0, 1]) < 4 / np.sqrt(n)
    p_miss = 1 - ZIG_RATIO.mean()  # scratch row j: the miss flags of the last fill's row j
    assert abs(p_miss - 0.0276) < 5e-4
    assert abs(scratch.mean() - p_miss) < 4 * np.sqrt(p_miss * (1 - p_miss) / n)
