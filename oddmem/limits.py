"""Measured time-step stability limits of both methods, for the pre-run warning
(`oddmem run` prints one line to stderr when a scene's dt exceeds them; docs/validation/dt_warning.md).

spectral: the linear terms are integrated exactly (no linear limit; harmonic statistics
    exact at any dt). The explicit flexural flux d_i(sigma_ij d_j f) limits dt through
    the stress fluctuations, which grow with x = kT Y / kappa (Y = 4 mu (lam + mu) /
    (lam + 2 mu), the 2-D Young modulus). Measured (benchmarks/spectral_dt_limit.py,
    n = 32, h = 1, D_f = 1, barostat, order 2, no blow-up within 20 time units):

        x = kT Y / kappa      13.3    53.3    213
        dt_max                0.117   0.013   0.0045

    plus kappa/kT = 10 and 100 at lam = mu = 20 (x = 5.3, 0.53): > 0.19, and K_odd = 10 at
    lam = mu = 20: 0.012 (odd moduli barely move it). `spectral_dt_limit` interpolates
    log dt_max linearly in log x through these points, extrapolates below with the first
    slope and above with slope -1.5 (the odd rows beyond x = 213 fall with -1.3 to -1.6;
    -1 was not conservative there), and scales as
    h^2 / D_f (the unstable modes sit at q_max = pi / h and the flux carries D_f).
    No limit without noise (kT = 0) or with `[spectral] nonlinear = false`.

    Odd moduli enter through `flux_modulus` in place of Y: the larger of Y_odd =
    4 (mu^2 + K^2)(lam + mu) / (mu (lam + 2 mu) + K^2 + A K)
    (oddmem.linear.bending_young_modulus; with Y the rule let K_odd A_odd < 0 sheets near
    their stability boundary run at 20x their limit) and the unrelaxed stress modulus
    Y + sqrt(mu^2 + K^2) - mu (large K_odd of either sign, A_odd of the same sign: the
    in-plane modes rotate instead of relaxing; measured from K_odd = 100 to 1e4, limits
    0.05 to 2.5e-4, beyond x = 213 with slope -1.5; docs/validation/dt_warning.md).

mesh: the exact linear limit of the lattice about the flat sheet
    dt < min(1 / (12 sqrt3 D_f kappa), sqrt3 / (4 D (lam + 8 C2 + 2 mu)))
    (docs/mesh.md; the solver itself refuses a dt above the probe's exact value with
    exit 2). Finite temperature lowers it to 0.7-0.99x (docs/mesh.md). Hot, soft or
    odd-held sheets degenerate or fold at any dt: the predictor is the harmonic in-plane
    strain `mesh_strain_number` (docs/validation/dt_warning.md).

The pre-run warning `dt_warning` says what the calibration matrix
(benchmarks/dt_warning_matrix.py, docs/validation/dt_warning.md) saw at such a scene:
"expect exit 3", "may blow up (exit 3)" with the measured fractions, or nothing.

Accuracy (a note, not a warning): well below its blow-up limit the spectral step still
biases *anharmonic* equal-time statistics once s = D_f kappa q_max^4 dt > 1
(q_max^2 = (pi/h_x)^2 + (pi/h_y)^2; docs/spectral.md, benchmarks/spectral_dt_bias.py:
mean |grad f|^2 -2 % at s = 2, -7 % at 4, -11 % at 12, -18 % at 39; C_ff at intermediate
q about a third of that). `accuracy_note` says so when the box is anharmonic (larger
than l_th).
"""
from __future__ import annotations

import math
import os
import resource

import numpy as np

from .linear import bending_young_modulus, thermal_length_classical, young_modulus

SPECTRAL_X = np.array([13.33, 53.33, 213.3])        # kT Y / kappa
SPECTRAL_DT = np.array([0.117, 0.013, 0.0045])      # measured dt_max at h = D_f = 1
SPECTRAL_HIGH_SLOPE = -1.5     # d log dt / d log x beyond x = 213 (odd rows measured -1.3..-1.6)


def flux_modulus(lam, mu, K_odd=0.0, A_odd=0.0):
    """The modulus of the stress the explicit flexural flux d_i(sigma_ij d_j f) carries,
    for x = kT Y / kappa of `spectral_dt_limit`: the larger of

    * Y_odd (`bending_young_modulus`): the stress of slaved in-plane modes, in force
      balance (Y without odd moduli; large near the stability boundary K_odd A_odd < 0);
    * Y + sqrt(mu^2 + K_odd^2) - mu: the stress the in-plane modes leave unrelaxed. In
      the (L, T) frame D M(q) = D q^2 [[lam + 2 mu, -K], [K + A, mu]] has the eigenvalues
      D q^2 (a +- i b), a = (lam + 3 mu)/2, b^2 = K (K + A) - (lam + mu)^2 / 4: for K_odd
      and A_odd of the same sign b / a grows with K_odd, and the modes excited by the
      explicit membrane strain s = grad f grad f / 2 turn many times per step while they
      decay at D q^2 a only, so the flux sees C : s itself, not its relaxed remainder.
      C : s couples two slopes at angle theta as q_i q_j C_ijkl p_k p_l = q^2 p^2 (lam
      + mu + mu cos 2 theta + K sin 2 theta) (A_odd drops out: its stress is
      antisymmetric), whose largest value lam + mu + sqrt(mu^2 + K^2) exceeds the even
      lam + 2 mu by sqrt(mu^2 + K^2) - mu; that excess is added to the calibrated Y.
    """
    Y_odd = bending_young_modulus(lam, mu, K_odd, A_odd)
    unrelaxed = young_modulus(lam, mu) + math.hypot(mu, K_odd) - mu
    return max(Y_odd, unrelaxed)


def spectral_dt_limit(scene):
    """Estimated largest stable dt of the spectral solver (None: no limit)."""
    m, n = scene.model, scene.noise
    if n.kT <= 0 or not scene.spectral.nonlinear:
        return None
    Y = flux_modulus(m.lam, m.mu, m.K_odd, m.A_odd)
    if not Y > 0:
        return None
    lx, ldt = np.log(SPECTRAL_X), np.log(SPECTRAL_DT)
    x = math.log(n.kT * Y / m.kappa)
    if x <= lx[0]:
        slope = (ldt[1] - ldt[0]) / (lx[1] - lx[0])
        log_dt = ldt[0] + slope * (x - lx[0])
    elif x >= lx[-1]:
        log_dt = ldt[-1] + SPECTRAL_HIGH_SLOPE * (x - lx[-1])
    else:
        log_dt = float(np.interp(x, lx, ldt))
    return math.exp(log_dt) * min(scene.grid_spacing) ** 2 / n.D_f


def mesh_linear_dt_limit(scene):
    """Closed-form linear limit of the lattice (bending and in-plane branches; the
    bending branch alone with [mesh] inplane = "exponential", whose in-plane linear part
    is exact: mesh.exponential)."""
    m, n = scene.model, scene.noise
    bending = 1.0 / (12.0 * math.sqrt(3.0) * n.D_f * m.kappa)
    if scene.mesh.inplane == "exponential":
        return bending
    longitudinal = scene.lam_continuum + 2.0 * m.mu
    if not longitudinal > 0:   # odd-stabilized auxetic sheet: formula not applicable
        return bending
    return min(bending, math.sqrt(3.0) / (4.0 * n.D * longitudinal))


def dt_limit(scene):
    """Estimated dt stability limit of the scene's method (None: none known)."""
    if scene.run.method == "spectral":
        return spectral_dt_limit(scene)
    return mesh_linear_dt_limit(scene)


def spectral_bias_number(scene):
    """s = D_f kappa q_max^4 dt of a spectral scene (see the module docstring)."""
    hx, hy = scene.grid_spacing
    q_max2 = (math.pi / hx) ** 2 + (math.pi / hy) ** 2
    return scene.noise.D_f * scene.model.kappa * q_max2 ** 2 * scene.run.dt


def accuracy_note(scene):
    """One-line note if a spectral dt biases the anharmonic statistics of the scene's box,
    else None."""
    m, n = scene.model, scene.noise
    if scene.run.method != "spectral" or n.kT <= 0 or not scene.spectral.nonlinear:
        return None
    if not young_modulus(m.lam, m.mu) > 0:
        return None
    l_th = thermal_length_classical(m.kappa, n.kT, m.lam, m.mu)
    s = spectral_bias_number(scene)
    if max(scene.box_lengths) <= l_th or s <= 1.0:
        return None
    return (f"note: D_f kappa q_max^4 dt = {s:.2g} > 1 in a box larger than l_th = "
            f"{l_th:.3g}: the explicit step biases anharmonic equal-time statistics "
            "(measured: mean |grad f|^2 -2 % at 2, -7 % at 4, -18 % at 39; C_ff about a "
            f"third of that; docs/spectral.md); dt <~ {scene.run.dt / s:.2g} keeps it small")


# --- the pre-run warning (calibrated: docs/validation/dt_warning.md) ---------------------
SPECTRAL_EXPECT_FACTOR = 2.0     # dt / limit from which most measured runs blew up
SPECTRAL_MAY_TEXT = ("at 1.25x the limit 3 of 10 measured runs of 40 time units blew up, "
                     "after 19-29 time units; at 0.5x and 0.8x none")
SPECTRAL_EXPECT_TEXT = ("at 2x the limit 8 of 10 measured runs of 40 time units blew up, "
                        "after 8-40 time units")
ODD_RUNAWAY = 120.0    # (kT/kappa) ((K_odd + A_odd)/mu)^2 with K_odd A_odd <= 0: see below
MESH_STRAIN_LIMIT = 0.1          # harmonic mean |grad u|^2 of the sheet: see below
MESH_SAFE_FRACTION = 0.7         # of the linear limit, at finite temperature


def run_time(scene):
    r = scene.run
    return (r.equilibrate + r.steps) * r.dt


def odd_runaway_number(scene):
    """g = (kT/kappa) ((K_odd + A_odd)/mu)^2 unless K_odd and A_odd have the same sign
    (then 0: det = mu (lam + 2 mu) + K (K + A) >= mu (lam + 2 mu), no in-plane mode is
    soft; what limits those sheets, at any size of K_odd, is the unrelaxed stress of
    `flux_modulus`, a dt limit). Measured (spectral, 32^2, dt = 0.0005, far below every dt limit; the
    calibration matrix's `odd` rows): the fields ran away (exit 3) within 6.3 time units
    at every g >= 139 (lam = mu = 5, 20, 80; K_odd = 0, 1, 2), and at the matrix's
    lam = mu = 20, A_odd = 0.9 A_c row (g = 2900) within 0.1-0.4 at any dt; none in 10-40
    time units at g <= 99. The one scene with K_odd A_odd > 0 (g = 226) ran 10."""
    m = scene.model
    if m.K_odd * m.A_odd > 0:
        return 0.0
    return scene.noise.kT / m.kappa * ((m.K_odd + m.A_odd) / m.mu) ** 2


def mesh_strain_number(scene):
    """Harmonic mean |grad u|^2 over the sheet's sites: sum over its wavevectors of
    q^2 tr S(q), S the continuum Lyapunov covariance with lam + 8 C2 (odd moduli and
    L != D included). q^2 S(q) does not depend on |q| (nor on its direction), so the sum
    is (N - 1) tr S(q = (1, 0)), with no grid allocated."""
    from .linear import inplane_covariance
    m, nz = scene.model, scene.noise
    (lx, ly), (nx, ny) = scene.box_lengths, scene.domain.n
    S = inplane_covariance(1.0, 0.0, scene.lam_continuum, m.mu, m.K_odd, m.A_odd, nz.kT,
                           nz.D, scene.L, lx * ly)
    return float((nx * ny - 1) * (S[0, 0] + S[1, 1]))


def spectral_dt_warning(scene):
    g = odd_runaway_number(scene)
    if g >= ODD_RUNAWAY:
        return (f"warning: odd moduli with (kT/kappa) ((K_odd + A_odd)/mu)^2 = {g:.3g} >= "
                f"{ODD_RUNAWAY:g}: measured, the spectral fields ran away within about 6 "
                "time units at every dt tried (docs/validation/dt_warning.md); expect exit 3")
    lim = spectral_dt_limit(scene)
    if lim is None or scene.run.dt <= lim:
        return None
    ratio = scene.run.dt / lim
    head = (f"warning: [run] dt = {scene.run.dt:g} exceeds the measured stability limit "
            f"~{lim:.3g} of the spectral method for these moduli and kT ({ratio:.2g}x; "
            "docs/validation/dt_warning.md): ")
    tail = f"; this run lasts {run_time(scene):.3g} time units"
    if ratio < SPECTRAL_EXPECT_FACTOR:
        return head + "it may blow up (exit 3): " + SPECTRAL_MAY_TEXT + tail
    return head + "expect a blow-up (exit 3): " + SPECTRAL_EXPECT_TEXT + tail


def mesh_dt_warning(scene):
    lin = mesh_linear_dt_limit(scene)
    dt = scene.run.dt
    if dt > lin:
        return (f"warning: [run] dt = {dt:g} exceeds the mesh's linear stability limit "
                f"~{lin:.3g} (docs/mesh.md): the mesh refuses a dt above its exact limit "
                "(exit 2)")
    if scene.noise.kT <= 0:
        return None
    strain = mesh_strain_number(scene)
    if strain >= MESH_STRAIN_LIMIT:
        box = ("with [barostat] every measured run with it >= 0.15 degenerated or folded "
               "at every dt tried; expect exit 3" if scene.barostat is not None else
               "fixed boxes survived up to 0.38 at dt <= 0.16 dt_lin, barostat runs "
               "folded from 0.15 at every dt tried; it may end with exit 3")
        return (f"warning: the sheet's harmonic in-plane strain, mean |grad u|^2 = "
                f"{strain:.3g}, is >= {MESH_STRAIN_LIMIT:g} (hot or soft, or held up by odd "
                f"moduli; docs/validation/dt_warning.md): {box}")
    if dt > MESH_SAFE_FRACTION * lin:
        return (f"warning: [run] dt = {dt:g} is {dt / lin:.2g}x the mesh's linear limit "
                f"{lin:.3g}: at finite temperature the limit is lower (docs/mesh.md: "
                "0.7-0.99x); it may blow up (exit 3): at 0.9x 4 of 6 measured runs did "
                "within 5.2 time units, at 0.3x and 0.6x none of 12 in 200 "
                "(docs/validation/dt_warning.md)")
    return None


def dt_warning(scene):
    """One-line prediction of a blow-up before the run, else None: what the runs of the
    calibration matrix (docs/validation/dt_warning.md, benchmarks/dt_warning_matrix.py)
    did at such a scene."""
    if scene.run.method == "mesh":
        return mesh_dt_warning(scene)
    return spectral_dt_warning(scene)


# --- memory ------------------------------------------------------------------------------
SPECTRA_BYTES_PER_MODE = 8 + 4 * 16   # ff (float64) + uu (2 x 2 complex128), one q


def driver_spectra_bytes(accumulator_modes, full_modes):
    """Bytes the driver holds for spectra (oddmem.driver): the total and block
    accumulators and the running sum of a flush, in the solver's layout
    (`accumulator_modes` q's), plus the flushed mean and one finished block in the store's
    full (ny, nx) layout. Blocks buffered between commits add one full set each."""
    return (3 * accumulator_modes + 2 * full_modes) * SPECTRA_BYTES_PER_MODE


def _meminfo_available():
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return None


def _cgroup_available():
    """Room left under a cgroup v2 memory limit (containers, batch jobs), or None."""
    try:
        with open("/sys/fs/cgroup/memory.max") as fh:
            limit = fh.read().strip()
        if limit == "max":
            return None
        with open("/sys/fs/cgroup/memory.current") as fh:
            return int(limit) - int(fh.read().strip())
    except (OSError, ValueError):
        return None


def _rlimit_available():
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    return None if soft == resource.RLIM_INFINITY else soft


def available_memory():
    """Bytes this process may still allocate: the smallest of the kernel's MemAvailable,
    the room under a cgroup memory limit and the address-space limit (ulimit -v); None
    if none is known."""
    known = [b for b in (_meminfo_available(), _cgroup_available(), _rlimit_available())
             if b is not None]
    return min(known) if known else None


def _bytes_text(b):
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= size:
            return f"{b / size:.3g} {unit}"
    return f"{b / 1e3:.3g} kB"


def check_memory(scene, estimate, available=None):
    """SceneError naming [domain] n (exit 2, before anything is allocated or written)
    when `estimate` bytes (the solver module's memory_estimate) exceed what is available."""
    from .scene import SceneError
    available = available_memory() if available is None else available
    if available is None or estimate <= available:
        return
    raise SceneError("[domain] n", f"{list(scene.domain.n)} needs about "
                     f"{_bytes_text(estimate)} for the {scene.run.method} solver "
                     f"(estimate), more than the {_bytes_text(available)} of memory "
                     "available; use a smaller grid")
