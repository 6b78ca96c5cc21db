"""Stability at the extremes: every case either runs and passes its physics
check, or stops with exit 2 (invalid scene, nothing written) / exit 3 (detected blow-up,
message, last good checkpoint finite); never NaN in a file, never a hang (timeouts).

Physics check of a running case: the in-plane (q, 0) spectra at the 3 smallest q
against the harmonic result with the run's own moduli and noise (spectral: continuum
Lyapunov covariance; mesh: the same times its exact lattice correction 1 + delta(q) from
mesh.probe, compare.lattice.LatticeSymbols), |z| <= 4.5 each (at most 9 z-scores:
Sidak 99 % threshold 3.7); this also checks lam + 8 C2 and L != D.
512 x 512 runs 4 steps on one thread.
"""
import math

import h5py
import numpy as np
import pytest

from compare import measure
from compare.lattice import LatticeSymbols
from compare.theory import inplane_qcut
from oddmem.cli import main
from oddmem.limits import accuracy_note

from .scenes import BASE, file_text

# every case derives from EXTREME: lam = mu = 2, kappa = 1, kT = 1e-3 on 8 x 8
EXTREME = BASE.replace({"model.lam": 2.0, "model.mu": 2.0, "noise.kT": 1e-3,
                        "run.steps": 2000, "run.equilibrate": 200, "run.sample_every": 5,
                        "run.block_samples": 20, "run.seed": 1, "run.check_every": 50})
KEYS = {"lam": "model.lam", "mu": "model.mu", "kappa": "model.kappa",
        "K_odd": "model.K_odd", "A_odd": "model.A_odd", "kT": "noise.kT", "dt": "run.dt",
        "steps": "run.steps", "equilibrate": "run.equilibrate",
        "every": "run.sample_every", "block": "run.block_samples"}


def case_changes(method, n=8, changes=None, **kw):
    """EXTREME's changes for one case: the method, an n x n grid, KEYS' keywords and any
    further {"section.key": value} changes."""
    return {"run.method": method, "domain.n": [n, n],
            **{KEYS[k]: v for k, v in kw.items()}, **(changes or {})}


def run_case(tmp_path, method, capsys, **kw):
    """Write the scene, `oddmem run` it in-process; (exit code, stderr, out path). A
    case that is no valid Scene is written unchecked, for the command line to refuse."""
    scene = tmp_path / f"{method}.toml"
    scene.write_text(file_text(EXTREME, case_changes(method, **kw)))
    out = tmp_path / f"{method}.h5"
    rc = main(["run", str(scene), "--out", str(out), "--quiet", "--force"])
    return rc, capsys.readouterr().err, out


def assert_file_finite(out):
    """No NaN/inf in any spectra dataset of a run file."""
    with h5py.File(out, "r") as f:
        for name in ("ff", "uu", "blocks/ff", "blocks/uu"):
            assert np.all(np.isfinite(f["spectra"][name][...])), name


def harmonic_max_z(out, n_q=3):
    """max |z| of C_u1u1, C_u2u2 (and C_u1u2 with odd moduli) at the n_q smallest q."""
    run = measure.load(out)
    m = run.moduli
    sp = measure.axis_spectrum(run)
    h = inplane_qcut(sp.q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, run.area)
    if run.method == "mesh":  # the lattice's exact harmonic result (compare.agreement)
        lat = LatticeSymbols(run.scene, m)
        d = np.stack([lat.frame(q, 0.0) for q in sp.q], -1)
        scale_lt = np.sqrt(np.abs(h["u1u1"] * h["u2u2"]))
        h = {"u1u1": h["u1u1"] * (1 + d[1]), "u1u2": h["u1u2"] + d[2] * scale_lt,
             "u2u2": h["u2u2"] * (1 + d[3])}
    names = ["u1u1", "u2u2"] + (["u1u2"] if (m.K_odd or m.A_odd) else [])
    z = [np.abs((sp.mean[k] - h[k]) / sp.se[k])[:n_q] for k in names]
    return float(np.max(z))


def expect_runs_and_harmonic(rc, err, out):
    assert rc == 0, err
    assert_file_finite(out)
    assert harmonic_max_z(out) <= 4.5


def expect_invalid(rc, err, out, key):
    assert rc == 2 and key in err and not out.exists(), err


def expect_blow_up(rc, err, out):
    assert rc == 3, err
    assert "numerical failure" in err
    assert_file_finite(out)


BOTH = ["spectral", "mesh"]
pytestmark = pytest.mark.timeout(300)


# --- temperature ------------------------------------------------------------------------
@pytest.mark.parametrize("method", BOTH)
def test_kappa_over_kT_1e6(tmp_path, capsys, method):
    expect_runs_and_harmonic(*run_case(tmp_path, method, capsys, kT=1e-6))


def test_kappa_over_kT_1_spectral_runs_and_stiffens(tmp_path, capsys):
    """kappa/kT = 1, lam = mu = 20 (the default scene's physics, l_th ~ 1.8): runs at
    half its measured dt limit; kappa^R at the smallest q exceeds the bare kappa."""
    rc, err, out = run_case(tmp_path, "spectral", capsys, kT=1.0, lam=20.0, mu=20.0,
                            n=16, dt=0.0065, steps=6000, equilibrate=1500, every=10,
                            changes={"barostat": {"tau": 2.0}})
    assert rc == 0, err
    assert_file_finite(out)
    run = measure.load(out)
    sp = measure.axis_spectrum(run)
    kap = measure.effective_kappa(sp.q, sp.mean["ff"], run.moduli, run.area)
    # kappa^R ~ 1 / C_ff: its relative error is that of C_ff; Stouffer's z of the 4
    # smallest q above the bare kappa = 1 (measured: z = 2.2, 3.7, 5.7, 6.1 -> 8.9)
    z = (kap[:4] - 1.0) / (kap[:4] * sp.se["ff"][:4] / sp.mean["ff"][:4])
    assert np.sum(z) / 2 > 4.26, z  # one-sided p = 1e-5


def test_kappa_over_kT_1_mesh_stops_cleanly(tmp_path, capsys):
    """At kT/kappa = 1 the dihedral sheet folds: warning before the run, exit 3 with a
    message naming the face or vertex, the file's spectra finite (measured: seed 1 stops
    at step 1300, seed 2 at step 800; it never survives 20000 steps)."""
    rc, err, out = run_case(tmp_path, "mesh", capsys, kT=1.0, lam=5.0, mu=5.0, n=16,
                            dt=0.01, steps=20000, equilibrate=0,
                            changes={"barostat": {"tau": 10.0}})
    assert "warning" in err
    expect_blow_up(rc, err, out)
    assert "face" in err or "vertex" in err, err


# --- odd moduli at the stability boundary ------------------------------------------------
# K_odd only: with lam + 2 mu < 0 < lam + 3 mu the sheet is stable only for
# K_odd^2 > -mu (lam + 2 mu) (lam = -2.5, mu = 1: K_c = 0.7071).
K_C = math.sqrt(0.5)
# A_odd at K_odd = 1 (A_odd alone never destabilizes: it drops out of the determinant):
# J = mu (lam + 2 mu) + K^2 + A K > 0, lam = mu = 2: A_c = -13.
A_C = -13.0


def test_K_odd_inside_boundary_runs_spectral(tmp_path, capsys):
    """The odd-stabilized auxetic sheet has lam + mu < 0, where the FvK coupling is
    unstable (Y <= 0; scene validation refuses it with the flexural coupling on): the
    linear equations, which decouple u from f, run and match the harmonic result.
    Near the boundary the slowest in-plane mode relaxes at Re lambda = 0.25 q_min^2 =
    0.15 (|u|^2 correlation time 3.2): 600 time units in blocks of 10 after 40 of
    equilibration, so that the block errors hold. (6000 steps in blocks of 1 time unit
    gave max |z| > 4.5 for 2 of 8 seeds with a numpy noise stream and 3 of 8 with the
    counter-based noise: the block errors were too small; now 1.1-2.9 for seeds 1-8.)"""
    expect_runs_and_harmonic(*run_case(tmp_path, "spectral", capsys, lam=-2.5, mu=1.0,
                                       K_odd=1.1 * K_C, dt=0.01, steps=60000,
                                       equilibrate=4000, block=200,
                                       changes={"spectral.nonlinear": False}))



def test_K_odd_inside_boundary_mesh_is_refused(tmp_path, capsys):
    """The auxetic sheet that K_odd = 1.1 K_c stabilizes in the continuum has the 2-D bulk
    modulus lam + mu = -1.5 < 0, where the FvK coupling and the barostat's box are
    unstable: refused at validation (exit 2, naming [model] lam/mu, nothing written).
    (Measured before that rule: the lattice's odd response falls off at large q and the
    mesh blew up, exit 3 at step ~300, dt = 0.01.)"""
    rc, err, out = run_case(tmp_path, "mesh", capsys, lam=-2.5, mu=1.0, K_odd=1.1 * K_C,
                            dt=0.01, steps=6000)
    expect_invalid(rc, err, out, key="[model] lam/mu")
    assert "bulk modulus lam + 8 C2 + mu = -1.5" in err, err


@pytest.mark.parametrize("method", BOTH)
def test_K_odd_outside_boundary_is_refused(tmp_path, capsys, method):
    expect_invalid(*run_case(tmp_path, method, capsys, lam=-2.5, mu=1.0, K_odd=0.9 * K_C),
                   key="determinant")


@pytest.mark.parametrize("method", BOTH)
def test_A_odd_inside_boundary_runs(tmp_path, capsys, method):
    # near the boundary the soft in-plane mode relaxes ~10x slower (det M -> 0.1 det):
    # 400 time units, so that the block errors see many of its relaxation times (with
    # 40 the mesh's seed-1 run gave max|z| = 6.1, with 400 it gives 1.8; seed 2: 2.2)
    expect_runs_and_harmonic(*run_case(tmp_path, method, capsys, K_odd=1.0,
                                       A_odd=0.9 * A_C, dt=0.005, steps=80000))


@pytest.mark.parametrize("method", BOTH)
def test_A_odd_outside_boundary_is_refused(tmp_path, capsys, method):
    expect_invalid(*run_case(tmp_path, method, capsys, K_odd=1.0, A_odd=1.1 * A_C),
                   key="determinant")


# --- dt at 0.5x and 2x the measured limits ----------------------------------------------
SPECTRAL_LIMIT = dict(kT=1.0, lam=20.0, mu=20.0, n=32, changes={"barostat": {"tau": 2.0}})


def test_spectral_half_dt_limit_runs(tmp_path, capsys):
    rc, err, out = run_case(tmp_path, "spectral", capsys, dt=0.0065, steps=3000,
                            equilibrate=0, every=10, block=10, **SPECTRAL_LIMIT)
    assert rc == 0 and "warning" not in err, err
    assert_file_finite(out)


def test_spectral_twice_dt_limit_warns_and_stops(tmp_path, capsys):
    rc, err, out = run_case(tmp_path, "spectral", capsys, dt=0.026, steps=3000,
                            equilibrate=0, every=10, block=10, **SPECTRAL_LIMIT)
    assert "warning: [run] dt = 0.026 exceeds" in err
    expect_blow_up(rc, err, out)


@pytest.mark.parametrize("kT,dt,nonlinear,expect", [
    (0.2, 0.01, True, "D_f kappa q_max^4 dt = 3.9 > 1"),  # measured: -7 % on |grad f|^2
    (0.2, 0.002, True, None),            # s = 0.78
    (1e-3, 0.01, True, None),            # l_th = 79 > box 16: harmonic box
    (0.2, 0.01, False, None)])           # linear equations: exact at any dt
def test_spectral_accuracy_note(kT, dt, nonlinear, expect):
    """The pre-run note on the anharmonic time-step bias (docs/spectral.md)."""
    note = accuracy_note(EXTREME.replace(case_changes(
        "spectral", n=16, kT=kT, dt=dt, lam=10.0, mu=10.0,
        changes={"spectral.nonlinear": nonlinear})))
    assert (note is None) if expect is None else (expect in note and "warning" not in note)


def test_mesh_half_dt_limit_runs(tmp_path, capsys):
    """lam = mu = 1, kappa = 1: measured linear limit 0.0481 (bending)."""
    expect_runs_and_harmonic(*run_case(tmp_path, "mesh", capsys, lam=1.0, mu=1.0,
                                       dt=0.024, steps=4000))


def test_mesh_twice_dt_limit_is_refused(tmp_path, capsys):
    rc, err, out = run_case(tmp_path, "mesh", capsys, lam=1.0, mu=1.0, dt=0.096)
    assert "warning" in err
    expect_invalid(rc, err, out, key="[run] dt")


# --- grids -------------------------------------------------------------------------------
@pytest.mark.parametrize("method", BOTH)
def test_grid_8x8(tmp_path, capsys, method):
    expect_runs_and_harmonic(*run_case(tmp_path, method, capsys, n=8))


@pytest.mark.slow  # measured 170-210 s per method for 4 steps on the loaded 2-core box
@pytest.mark.timeout(900)  # the module's 300 s leaves no margin on a slower machine
@pytest.mark.parametrize("method", BOTH)
def test_grid_512x512_few_steps(tmp_path, capsys, method):
    changes = {"spectral.planner": "estimate"} if method == "spectral" else {}
    rc, err, out = run_case(tmp_path, method, capsys, n=512, steps=4, equilibrate=0,
                            every=1, block=2, changes=changes)
    assert rc == 0, err
    assert_file_finite(out)
    assert measure.load(out).data.n_samples == 4


@pytest.mark.parametrize("method", BOTH)
def test_odd_grid_size_is_refused(tmp_path, capsys, method):
    expect_invalid(*run_case(tmp_path, method, capsys, n=7), key="[domain] n")


# --- area potential and broken FD --------------------------------------------------------
def test_mesh_large_C2_maps_to_lam_plus_8C2(tmp_path, capsys):
    """C2 = 20, lam = mu = 1: continuum lam = 161; the linear dt limit drops to 0.0027."""
    # 120 time units (~75 relaxation times of the slowest mode; with 12, seed 1 gave
    # max|z| = 7.7 from underestimated errors while seeds 2-4 gave 1.6-2.4)
    expect_runs_and_harmonic(*run_case(tmp_path, "mesh", capsys, lam=1.0, mu=1.0,
                                       dt=0.002, steps=60000, every=10,
                                       changes={"mesh.C2": 20.0}))


def test_mesh_large_C2_too_large_dt_refused(tmp_path, capsys):
    rc, err, out = run_case(tmp_path, "mesh", capsys, lam=1.0, mu=1.0, dt=0.01,
                            changes={"mesh.C2": 20.0})
    expect_invalid(rc, err, out, key="[run] dt")


def test_mesh_C2_zero_runs(tmp_path, capsys):
    expect_runs_and_harmonic(*run_case(tmp_path, "mesh", capsys,
                                       changes={"mesh.C2": 0.0}))


@pytest.mark.parametrize("method", BOTH)
def test_L_not_equal_D(tmp_path, capsys, method):
    """L = 3 D, L_f = D_f / 2: the in-plane spectra scale by L / D (harmonic)."""
    expect_runs_and_harmonic(*run_case(tmp_path, method, capsys,
                                       changes={"noise.L": 3.0, "noise.L_f": 0.5}))
