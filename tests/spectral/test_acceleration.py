"""Fourier acceleration in the spectral solver ([acceleration]; docs/spectral.md).

Exact checks: the factors (a >= 1, a = 1 at the fastest mode and at q = 0, the cap), the
accelerated step against its closed form (drift, nonlinear term and noise all carry a),
harmonic statics with odd moduli against an independent Lyapunov solve
(scipy.linalg.solve_continuous_lyapunov), bitwise resume for both references, the run
file's /acceleration datasets and exit 2 for bad values. Statistical: even moduli,
anharmonic, accelerated statics equal plain ones.

Statistical tests are seeded. Per observable, the chi-square of its per-q z-scores and
their largest |z| (tests/stat_family.py); the sub-tests of a test are Bonferroni-combined
so that each test function has a false-alarm rate of at most the suite's ALPHA = 1e-4
(for a fresh seed).
"""
import h5py
import numpy as np
import pytest
from scipy import linalg, stats

from oddmem.acceleration import BAROSTAT_EQUILIBRATION_TIMES, run_notes
from oddmem.cli import main
from oddmem.driver import Interrupted, run
from oddmem.scene import parse_scene
from spectral.propagators import acceleration_factors, flexural_rate, inplane_rate
from spectral.solver import SpectralSolver

from ..reference import written_out_dynamical_matrix, written_out_elastic_tensor
from ..scenes import LINEAR
from ..stat_family import ALPHA, assert_family, block_means, chi2_p_value, max_z_p_value

SCENE = LINEAR.replace({"run.dt": 0.05, "acceleration": {"reference": "bare"}})


def make(K=0.0, A=0.0, kT=1.0, dt=0.05, nl=False, seed=3, n=16, accel=None, order=2):
    """A solver of SCENE with these values; `accel`: [acceleration] keys besides the bare
    reference."""
    return SpectralSolver(SCENE.replace({
        "model.K_odd": K, "model.A_odd": A, "noise.kT": kT, "run.dt": dt, "run.seed": seed,
        "domain.n": [n, n], "spectral.nonlinear": nl, "spectral.order": order,
        **{f"acceleration.{key}": value for key, value in (accel or {}).items()}}))


# --- the factors -------------------------------------------------------------------------
@pytest.mark.parametrize("K,A", [(0.0, 0.0), (0.7, 0.0), (0.0, 0.6)])
def test_factors_equalise_the_rates_and_respect_the_cap(K, A):
    s = make(K=K, A=A)
    for a, rate in ((s.a_f, flexural_rate(s.grid, s.scene)),
                    (s.a_u, inplane_rate(s.grid, s.scene))):
        live = rate > 0
        live[0, 0] = False
        assert a[0, 0] == 1.0 and np.all(a >= 1.0)
        fastest = np.unravel_index(np.argmax(np.where(live, rate, -1)), rate.shape)
        assert a[fastest] == 1.0
        # every accelerated mode relaxes at the fastest rate
        assert np.allclose((a * rate)[live], rate[live].max(), rtol=1e-12)
        capped = acceleration_factors(rate, max_factor=7.5)
        assert capped.max() == 7.5 and np.all(capped >= 1.0)
        assert np.array_equal(capped, np.minimum(a, 7.5))
    # a flexural mode at q_min is slower than the fastest by (q_max / q_min)^4
    g = s.grid
    assert s.a_f[0, 1] == pytest.approx((g.kx[-1] ** 2 + g.ky[g.ny // 2] ** 2) ** 2
                                        / g.kx[1] ** 4)


def test_max_factor_one_is_the_plain_dynamics_bitwise():
    plain = SpectralSolver(make(kT=1.0, nl=True, seed=4, dt=0.01).scene
                           .replace({"acceleration": None}))
    assert plain.accel is None
    one = make(kT=1.0, nl=True, seed=4, dt=0.01, accel={"max_factor": 1.0})
    for _ in range(20):
        plain.step()
        one.step()
    assert np.array_equal(plain.f, one.f) and np.array_equal(plain.u, one.u)


def test_accelerated_step_is_the_plain_step_at_a_dt_with_a_times_the_nonlinear_term():
    """Order 1, kT = 0: f' = exp(-a r dt) f + a dt phi1(a r dt) N_f(f), per mode."""
    dt = 0.004
    s = make(kT=0.0, nl=True, dt=dt, order=1, n=16)
    rng = np.random.default_rng(0)
    q2 = s.grid.q2()
    amp = 0.3 / (1 + q2) ** 2
    s.f[0] = amp * (rng.normal(size=q2.shape) + 1j * rng.normal(size=q2.shape))
    s.u[:] = 0.1 * amp * (rng.normal(size=(2,) + q2.shape) + 1j * rng.normal(size=(2,) + q2.shape))
    s.f[0, 0, 0] = s.u[:, 0, 0] = 0
    f0, u0 = s.f.copy(), s.u.copy()
    nl = [np.zeros_like(s.u), np.zeros_like(s.f)]
    s.nonlinear_terms(f=f0, u=u0, out=nl)   # the plain (a = 1) nonlinear terms
    s.step()
    z = s.a_f * flexural_rate(s.grid, s.scene) * dt
    zs = np.where(z > 0, z, 1.0)
    phi1 = np.where(z > 0, -np.expm1(-zs) / zs, 1.0)
    expected = np.exp(-z) * f0[0] + s.a_f * dt * phi1 * nl[1][0]
    assert np.abs(s.f[0] - expected).max() < 1e-12 * np.abs(expected).max()
    assert np.abs(nl[1][0]).max() > 1e-3 * np.abs(f0).max()  # the nonlinear term matters


# --- exact harmonic statics with odd moduli ----------------------------------------------
def independent_covariances(s, K, A, kT):
    """Lyapunov covariance D M S + S M^T D = 2 L kT / area I per q by scipy (Q_xy = 0 on
    Nyquist lines) and kT / (area kappa q^4), full fftfreq layout; C and M(q) written out
    in tests/reference.py (paper Eq. 1), not oddmem.linear's."""
    g = s.grid
    qx, qy = np.meshgrid(g.qx_full, g.qy_full)
    nyq = (np.arange(g.nx) == g.nx // 2)[None, :] | (np.arange(g.ny) == g.ny // 2)[:, None]
    C = written_out_elastic_tensor(2.0, 1.0, K, A)
    S = np.zeros(qx.shape + (2, 2))
    for iy in range(g.ny):
        for ix in range(g.nx):
            if iy == ix == 0:
                continue
            xy = 0.0 if nyq[iy, ix] else qx[iy, ix] * qy[iy, ix]
            Q = np.array([[qx[iy, ix] ** 2, xy], [xy, qy[iy, ix] ** 2]])
            M = written_out_dynamical_matrix(Q, C)
            S[iy, ix] = linalg.solve_continuous_lyapunov(M, 2 * kT / g.area * np.eye(2))
    q2 = qx ** 2 + qy ** 2
    q2[0, 0] = 1.0
    return kT / (g.area * q2 ** 2), S


def unique_modes(g):
    """One of each +-q pair (and the self-conjugate ones), q != 0."""
    qx, qy = np.meshgrid(g.qx_full, g.qy_full)
    nyq_x = (np.arange(g.nx) == g.nx // 2)[None, :]
    nyq_y = (np.arange(g.ny) == g.ny // 2)[:, None]
    keep = (qx > 0) | ((qx == 0) & (qy > 0)) | (nyq_x & (qy >= 0))
    return keep | ((qx == 0) & nyq_y)


def z_scores(mean, se, ref, dof):
    """Student t (dof) per q mapped to a standard normal z."""
    return stats.norm.ppf(stats.t.cdf((mean - ref) / se, dof))


def observable_p_values(z, name):
    """The chi-square and the max |z| sub-tests of one observable's z-scores."""
    return {**chi2_p_value(z, name), **max_z_p_value(z, name)}


def block_z(blocks, theory):
    nb = blocks.shape[0]
    mean, se = blocks.mean(0), blocks.std(0, ddof=1) / np.sqrt(nb)
    exact = se == 0          # e.g. Im of a self-conjugate mode: exactly zero
    assert np.all(mean[exact] == theory[exact])
    return z_scores(mean[~exact], se[~exact], theory[~exact], nb - 1)


@pytest.mark.parametrize("K,A,accel,dt", [(0.7, 0.0, {}, 0.05),
                                          (0.0, 0.6, {"max_factor": 30.0}, 0.05),
                                          (0.7, 0.5, {"inplane": False}, 1.0)],
                         ids=["K_odd", "A_odd_capped", "both_flexural_only"])
def test_harmonic_statics_with_odd_moduli_stay_exact(K, A, accel, dt):
    # dt = 0.05: the accelerated in-plane modes have a r_u dt = 1 (slow direction) to 4,
    # so E is far from 0 and 1 and the per-mode scaling of E, phi and noise is exercised;
    # with inplane = false the plain in-plane modes need dt = 1 to decorrelate per block
    s = make(K=K, A=A, kT=1.0, dt=dt, seed=17, accel=accel)
    ff_b, uu_b = block_means(s, n_blocks=24, per_block=60, burn=40)
    th_ff, th_uu = independent_covariances(s, K, A, 1.0)
    keep = unique_modes(s.grid)
    observables = {"C_ff": (ff_b[:, keep], th_ff[keep])}
    for name, (i, j, part) in {"C_u1u1": (0, 0, "real"), "C_u2u2": (1, 1, "real"),
                               "Re C_u1u2": (0, 1, "real"), "Im C_u1u2": (0, 1, "imag")}.items():
        observables[name] = (getattr(uu_b[:, keep, i, j], part),
                             th_uu[keep][:, i, j] if part == "real" else 0 * th_uu[keep][:, i, j])
    ps = {}
    for name, (b, t) in observables.items():
        ps.update(observable_p_values(block_z(b, t), name))
    assert_family(ps, ALPHA)
    if "max_factor" in accel:
        # capped at 30, the slowest flexural mode relaxes at 0.71 (|f|^2 correlation time
        # 14 samples) and does not decorrelate within a block of 60: its block-mean
        # std / mean is 0.60 in expectation (exact OU autocorrelation), and the bound 0.5
        # below failed for 71 % of seeds (the mode simulated 2e4 times; the counter-based
        # noise stream draws 0.52). Its factor is the cap instead:
        assert s.a_f[0, 1] == accel["max_factor"]
    else:
        # accelerated to the fastest rate, the slowest flexural mode decorrelates within
        # one block (expected std / mean of the block means 1/sqrt(60) = 0.13)
        assert np.std(ff_b[:, 0, 1]) / np.mean(ff_b[:, 0, 1]) < 0.5


# --- even moduli, anharmonic: the statics do not change ----------------------------------
ANHARMONIC = """
[model]
lam = 5.0
mu = 5.0
kappa = 1.0
[noise]
kT = 1.0
[domain]
n = [{n}, {n}]
[run]
dt = {dt}
steps = {steps}
equilibrate = {eq}
sample_every = {every}
block_samples = {block}
seed = {seed}
check_every = 1000
{barostat}
{accel}
"""


def run_file(tmp_path, name, barostat="[barostat]\ntau = 2.0", **kw):
    text = ANHARMONIC.format(barostat=barostat, **kw)
    scene = tmp_path / f"{name}.toml"
    scene.write_text(text)
    out = tmp_path / f"{name}.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    return out


def spectra_blocks(path):
    with h5py.File(path) as f:
        return f["spectra/blocks/ff"][...], f["spectra/blocks/uu"][...]


def compare_blocks(a, b, keep):
    """Two-sample per-q z-scores (Welch, block means as independent samples)."""
    ma, mb = a.mean(0)[keep], b.mean(0)[keep]
    va, vb = a.var(0, ddof=1)[keep] / len(a), b.var(0, ddof=1)[keep] / len(b)
    se = np.sqrt(va + vb)
    dof = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    return z_scores(ma - mb, se, 0.0, dof)


def anharmonic_runs(tmp_path, n, runs_dt_steps, seeds, barostat=""):
    """Plain and accelerated zero-pressure runs at kappa/kT = 1 (strongly anharmonic: l_th
    is about 2 grid spacings), 20 blocks per run, each many relaxation times of q_min.
    runs_dt_steps: {label: (dt, steps)}, label "plain" or a reference.
    Returns {label: (ff blocks, uu blocks)} over the seeds."""
    runs = {}
    for label, (dt, steps) in runs_dt_steps.items():
        accel = "" if label == "plain" else f'[acceleration]\nreference = "{label}"'
        blocks = []
        for seed in seeds:
            out = run_file(tmp_path, f"{label}{seed}", n=n, dt=dt, steps=steps,
                           eq=steps // 10, every=10, block=steps // 200, seed=seed,
                           accel=accel, barostat=barostat)
            blocks.append(spectra_blocks(out))
        runs[label] = tuple(np.concatenate([b[k] for b in blocks]) for k in (0, 1))
    return runs


def assert_same_statics(plain, fast, n):
    """Per-q two-sample z-scores of C_ff, C_u1u1, C_u2u2 over the half plane below half
    the band edge (the Nyquist lines are harmonic by construction), one chi-square each."""
    qx, qy = np.meshgrid(np.fft.fftfreq(n), np.fft.fftfreq(n))
    keep = (np.abs(qx) < 0.25) & (np.abs(qy) < 0.25) & ((qx > 0) | ((qx == 0) & (qy > 0)))
    ps = {**observable_p_values(compare_blocks(plain[0], fast[0], keep), "C_ff"),
          **observable_p_values(compare_blocks(plain[1][..., 0, 0].real,
                                               fast[1][..., 0, 0].real, keep), "C_u1u1"),
          **observable_p_values(compare_blocks(plain[1][..., 1, 1].real,
                                               fast[1][..., 1, 1].real, keep), "C_u2u2")}
    assert_family(ps, ALPHA)
    return ps


# Fixed box (no barostat): the canonical ensemble, stationary for any positive mobility.
# With the Berendsen barostat the statics depend on the mobility (the box strain eps0 is
# not accelerated and couples to tr s): docs/validation/acceleration.md.
# dt: the bare factors (a_f(q_min) = 1024 at 8^2) make the explicit nonlinear term stiff
# at small q (blow-up near dt = 1e-3); the measured ones less so.
EVEN_RUNS = {"plain": (0.001, 60000), "bare": (1e-4, 24000), "measured": (2.5e-4, 24000)}


def test_even_anharmonic_statics_equal_plain_short(tmp_path):
    runs = anharmonic_runs(tmp_path, 8, EVEN_RUNS, seeds=(1,))
    for ref in ("bare", "measured"):
        assert_same_statics(runs["plain"], runs[ref], 8)
    # the coupling matters: C_ff(q_min) is far below its harmonic value
    area, q = 64.0, 2 * np.pi / 8
    assert runs["plain"][0][:, 0, 1].mean() < 0.5 / (area * q ** 4)


@pytest.mark.slow
@pytest.mark.timeout(3600)  # 10x the short test's steps
def test_even_anharmonic_statics_equal_plain_long(tmp_path):
    runs = anharmonic_runs(tmp_path, 16, {k: (dt, 10 * steps) for k, (dt, steps)
                                          in EVEN_RUNS.items()}, seeds=(1, 2))
    for ref in ("bare", "measured"):
        assert_same_statics(runs["plain"], runs[ref], 16)


# --- run file, resume, bad input ---------------------------------------------------------
RESUMABLE = ANHARMONIC.replace("check_every = 1000", "check_every = 50").replace(
    "{barostat}", "[barostat]\ntau = 2.0")


@pytest.mark.parametrize("reference", ["bare", "measured"])
def test_resume_is_bitwise_and_the_factors_are_recorded(tmp_path, reference):
    accel = f'[acceleration]\nreference = "{reference}"\nmax_factor = 1e4'
    text = RESUMABLE.format(n=8, dt=0.0005, steps=400, eq=200, every=5, block=5, seed=3,
                            accel=accel)
    path = tmp_path / "scene.toml"
    path.write_text(text)
    one, two = tmp_path / "one.h5", tmp_path / "two.h5"
    assert main(["run", str(path), "--out", str(one), "--quiet"]) == 0
    # interrupt during the equilibration (before "measured" freezes its factors) ...
    solver = SpectralSolver(parse_scene(text))
    with pytest.raises(Interrupted):
        run(solver, parse_scene(text), str(two), progress=False,
            should_stop=lambda: solver.steps_done >= 150)
    # ... and once more after it, then finish
    solver = SpectralSolver(parse_scene(text))
    with pytest.raises(Interrupted):
        run(solver, parse_scene(text), str(two), resume=True, progress=False,
            should_stop=lambda: solver.steps_done >= 350)
    assert main(["run", str(path), "--out", str(two), "--quiet", "--resume"]) == 0
    with h5py.File(one) as a, h5py.File(two) as b:
        for name in ("spectra/ff", "spectra/uu", "spectra/blocks/ff", "checkpoint/u",
                     "checkpoint/f", "acceleration/a_f", "acceleration/a_u"):
            assert np.array_equal(a[name][...], b[name][...]), name
        a_f, a_u = a["acceleration/a_f"][...], a["acceleration/a_u"][...]
        assert a_f.shape == a_u.shape == (8, 8) and a_f.dtype == np.float64
        assert a_f[0, 0] == 1.0 and a_f.min() == 1.0 and 1.0 < a_f.max() <= 1e4
        assert a_f[0, 1] == a_f[0, -1]  # +-q carry the same factor
    if reference == "bare":
        s = SpectralSolver(parse_scene(text))
        assert np.array_equal(a_f, s.grid.full_from_half(s.a_f, conjugate=False))
    else:  # measured: the renormalised q_min is stiffer, so its factor is below the bare one
        s = SpectralSolver(parse_scene(text))
        bare = acceleration_factors(flexural_rate(s.grid, s.scene), 1e4)
        assert 1.0 < a_f[0, 1] < bare[0, 1]


def test_no_acceleration_datasets_without_the_table(tmp_path):
    out = run_file(tmp_path, "plain", n=8, dt=0.002, steps=20, eq=0, every=10, block=1,
                   seed=1, accel="")
    with h5py.File(out) as f:
        assert "acceleration" not in f


GOOD = RESUMABLE.format(n=8, dt=0.0002, steps=20, eq=80, every=10, block=1, seed=1,
                        accel="[acceleration]\n")
BAD = [("max_factor = 0.5", "[acceleration] max_factor", "must be >= 1"),
       ("max_factor = inf", "[acceleration] max_factor", "finite"),
       ("max_factor = nan", "[acceleration] max_factor", "finite"),
       ('max_factor = "big"', "[acceleration] max_factor", "number"),
       ('reference = "rg"', "[acceleration] reference", "must be one of"),
       ("flexural = 1", "[acceleration] flexural", "true or false"),
       ("speed = 2.0", "[acceleration] speed", "unknown key"),
]


@pytest.mark.parametrize("extra,key,why", BAD)
def test_bad_acceleration_values_exit_2_and_write_nothing(tmp_path, capsys, extra, key, why):
    scene = tmp_path / "scene.toml"
    scene.write_text(GOOD + extra + "\n")
    out = tmp_path / "out.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert key in err and why in err and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == [scene]


def test_an_empty_table_means_measured_factors_from_the_equilibration(tmp_path, capsys):
    scene = parse_scene(GOOD)
    assert scene.acceleration.reference == "measured"
    assert scene.acceleration.max_factor is None
    assert scene.acceleration.inplane and scene.acceleration.flexural
    path = tmp_path / "scene.toml"
    path.write_text(GOOD.replace("equilibrate = 80", "equilibrate = 0"))
    assert main(["run", str(path), "--out", str(tmp_path / "o.h5"), "--quiet"]) == 2
    assert "[acceleration] reference" in capsys.readouterr().err


def test_measured_reference_needs_an_equilibration(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(GOOD.replace("equilibrate = 80", "equilibrate = 70")
                     + 'reference = "measured"\n')
    assert main(["run", str(scene), "--out", str(tmp_path / "o.h5"), "--quiet"]) == 2
    assert "[acceleration] reference" in capsys.readouterr().err


def test_run_warns_when_an_odd_scene_asks_for_acceleration(tmp_path, capsys):
    scene = tmp_path / "odd.toml"
    scene.write_text(GOOD.replace("kappa = 1.0", "kappa = 1.0\nA_odd = 2.0"))
    assert main(["run", str(scene), "--out", str(tmp_path / "o.h5"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "odd moduli with [acceleration]" in err and "%" in err
    even = tmp_path / "even.toml"
    even.write_text(GOOD)
    assert main(["run", str(even), "--out", str(tmp_path / "e.h5"), "--quiet"]) == 0
    assert "odd moduli" not in capsys.readouterr().err


def test_run_warns_when_the_barostat_is_slow_against_the_equilibration(tmp_path, capsys):
    """The box strain is not accelerated: an equilibration shorter than
    BAROSTAT_EQUILIBRATION_TIMES barostat times leaves the production under the decaying
    tension of the start (GOOD: 80 steps of 2e-4 = 0.016 time units against tau = 2)."""
    scene = tmp_path / "slow.toml"
    scene.write_text(GOOD)
    assert main(["run", str(scene), "--out", str(tmp_path / "s.h5"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "warning: [barostat] tau = 2 is not short against the equilibration" in err
    assert "0.008 tau" in err and "equilibrate >= 100000 steps" in err
    t_eq = 80 * 0.0002
    n = BAROSTAT_EQUILIBRATION_TIMES
    for tau, warns in [(0.99 * t_eq / n, False), (1.01 * t_eq / n, True)]:
        lines = run_notes(parse_scene(GOOD.replace("tau = 2.0", f"tau = {tau!r}")))
        assert any("[barostat] tau" in line for line in lines) == warns, tau
    no_box = GOOD.replace("[barostat]\ntau = 2.0", "")
    assert no_box != GOOD
    assert not any("[barostat]" in line
                   for line in run_notes(parse_scene(no_box)))


def test_run_notes_a_dt_above_the_accuracy_measured_for_exponents():
    """At kappa/kT >= 0.1 an accelerated dt above MEASURED_ACCURATE_DT (2e-5, where eta at
    32^2 stopped moving by more than 0.02 per halving) gets the note with the measured
    biases; 2e-5 itself does not; above the stability limit the warning replaces it."""
    def notes(dt):
        return run_notes(parse_scene(GOOD.replace("dt = 0.0002", f"dt = {dt!r}")))
    assert "dt = 0.0002" in GOOD
    assert any("check your dt = 4e-05" in line and "-18 %" in line for line in notes(4e-5))
    assert not any("check your dt" in line for line in notes(2e-5))
    assert not any("check your dt" in line for line in notes(2e-4))
    assert any("exceeds the stability limit" in line for line in notes(2e-4))
