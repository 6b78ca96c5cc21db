"""Synthetic run files with known spectra (harmonic, or anomalous with a crossover), for
tests and demonstrations that must not depend on the solvers.

Each block mean is the sample covariance of `block_samples` complex Gaussian modes with
the prescribed covariance per q, so the noise has the statistics of a real run. With
`n_relax` the samples are correlated in time like a run that sampled n_relax relaxation
times of its slowest flexural mode (AR(1) per mode, correlation time proportional to
C_ff(q), as the overdamped rate D_f kappa^R(q) q^4 = D_f kT / (area C_ff) is), so few
relaxation times give few independent blocks. Crossovers: the fit's own sum form
(crossover_spectra), another shape (shaped_crossover_spectra), the one-loop RG's
running moduli (rg_spectra) and any prescribed running moduli kappa^R(q), lam^R(q),
mu^R(q), K_odd^R(q), A_odd^R(q) (running_moduli_spectra). Mesh-like files (method "mesh") store the reference
lattice's q and area while the spectra follow the actual box (box_scale), as mesh runs
under a barostat do.
"""
from __future__ import annotations

import numpy as np

from oddmem.scene import Scene, parse_scene
from oddmem.store import RunWriter

from . import rg
from .theory import Moduli, inplane_frame_covariance

SPECTRAL_SCENE = Scene.from_toml("""\
[model]
lam = 20.0
mu = 20.0
kappa = 1.0
[noise]
kT = 1.0
[domain]
n = [64, 64]
spacing = 1.0
[run]
method = "spectral"
dt = 0.01
steps = 1000
sample_every = 10
""")


def scene_text(lam=20.0, mu=20.0, kappa=1.0, K_odd=0.0, A_odd=0.0, kT=1.0, n=64,
               method="spectral", barostat=False, C2=0.0):
    """The synthetic runs' scene (SPECTRAL_SCENE with these moduli, kT and an n x n
    grid; method "mesh": an n x n triangular lattice with [mesh] C2; barostat: a
    [barostat] with target 0) as canonical TOML."""
    changes = {"model.lam": lam, "model.mu": mu, "model.kappa": kappa, "model.K_odd": K_odd,
               "model.A_odd": A_odd, "noise.kT": kT, "domain.n": [n, n]}
    if method == "mesh":
        changes.update({"run.method": "mesh", "mesh.C2": C2})
    if barostat:
        changes["barostat.target"] = 0.0
    return SPECTRAL_SCENE.replace(changes).to_toml()


ROW_HEIGHT = np.sqrt(3.0) / 2


def grid(n, spacing=1.0, method="spectral"):
    """(qx, qy, area) of the file: an n x n grid, or (mesh) the n x n triangular
    reference lattice (rows sqrt(3)/2 apart, mesh.lattice)."""
    q = 2 * np.pi * np.fft.fftfreq(n, spacing)
    if method == "mesh":
        return q, 2 * np.pi * np.fft.fftfreq(n, ROW_HEIGHT), n * n * ROW_HEIGHT
    return q, q.copy(), (n * spacing) ** 2


def crossover_spectra(m: Moduli, area, q_c, eta, eta_u, theta=None):
    """Frame spectra (ff, LL, LT, TT) as functions of |q|: harmonic above q_c, the power
    laws q^-(4-eta), q^-(2+eta_u), q^-theta below (the fit models of compare.fit)."""
    def ff(q):
        return m.kT / (area * (m.kappa * q ** 4 + m.kappa * q_c ** eta * q ** (4 - eta)))

    def frame(q):
        ll, lt, tt = inplane_frame_covariance(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D,
                                              m.L, area)
        llc = inplane_frame_covariance(q_c, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D,
                                       m.L, area)
        ll = ll + llc[0] * (q_c / q) ** (2 + eta_u)
        tt = tt + llc[2] * (q_c / q) ** (2 + eta_u)
        if theta is not None:
            lt = lt + llc[1] * (q_c / q) ** theta
        return ll, lt, tt
    return ff, frame


def shaped_crossover_spectra(m: Moduli, area, q_c, eta, eta_u, theta, shape=1.0,
                             lattice=0.0):
    """C_ff = kT / (area kappa q^4 (1 + (q_c/q)^(s eta))^(1/s)) (1 - lattice q^2): the
    fit's own sum form at s = 1, a smoother (s > 1) or sharper crossover otherwise;
    in-plane: harmonic plus the power laws of crossover_spectra, times the same factor."""
    def ff(q):
        with np.errstate(invalid="ignore"):
            x = (q_c / q) ** eta
            return (m.kT / (area * m.kappa * q ** 4 * (1 + x ** shape) ** (1 / shape))
                    * (1 - lattice * q ** 2))

    def frame(q):
        ll, lt, tt = inplane_frame_covariance(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT,
                                              m.D, m.L, area)
        c = inplane_frame_covariance(q_c, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D,
                                     m.L, area)
        with np.errstate(invalid="ignore"):
            corr = 1 - lattice * q ** 2
            return ((ll + c[0] * (q_c / q) ** (2 + eta_u)) * corr,
                    (lt + c[1] * (q_c / q) ** theta) * corr,
                    (tt + c[2] * (q_c / q) ** (2 + eta_u)) * corr)
    return ff, frame


def running_moduli_spectra(m: Moduli, area, running):
    """Spectra of prescribed renormalized moduli: running(q) -> {"kappa", "lam", "mu",
    "K_odd", "A_odd"} and optionally "sigma" at |q| (arrays of q's shape); C_ff = kT /
    (area (kappa^R q^4 + sigma^R q^2)), in-plane harmonic with the running moduli at
    scale q (compare.rg.predicted_spectra's rule). The zero mode, q = inf in
    write_synthetic_run, takes the moduli at q = 1 (its spectra vanish; discarded)."""
    def at(q):
        q = np.asarray(q, float)
        return running(np.where(np.isfinite(q), q, 1.0))

    def ff(q):
        r = at(q)
        tension = r["sigma"] * q ** 2 if "sigma" in r else 0.0
        return m.kT / (area * (r["kappa"] * q ** 4 + tension))

    def frame(q):
        r = at(q)
        return inplane_frame_covariance(q, r["lam"], r["mu"], r["K_odd"], r["A_odd"],
                                        m.kT, m.D, m.L, area)
    return ff, frame


def rg_spectra(m: Moduli, area, cutoff, box_length):
    """Spectra of the one-loop RG (compare.rg.scene_flow: the stress tuned to vanish at
    the box scale; running_moduli_spectra of its running moduli), and the flow for the
    local exponents (compare.rg.local_exponent)."""
    flow = rg.scene_flow(m, cutoff, box_length)

    def running(q):
        flat = np.asarray(q, float).ravel()
        return {k: v.reshape(np.shape(q)) for k, v in flow.at(flat).items()}
    return (*running_moduli_spectra(m, area, running), flow)


def local_slopes(ff_of_q, frame_of_q, q, h=1e-3):
    """The exact spectra's local exponents at q: eta = d ln(q^4 C_ff)/d ln q, eta_u =
    -d ln(q^2 C_u1u1)/d ln q and theta = -d ln|C_u1u2|/d ln q (what a power law fitted
    around q measures)."""
    a, b = q * np.exp(-h), q * np.exp(h)
    ff = lambda x: float(np.asarray(ff_of_q(np.array([x])))[0])
    cut = lambda i: (lambda x: abs(float(np.asarray(frame_of_q(np.array([x]))[i])[0])))
    slope = lambda f, p: (np.log(f(b) * b ** p) - np.log(f(a) * a ** p)) / (2 * h)
    return {"eta": float(slope(ff, 4)), "eta_u": float(-slope(cut(0), 2)),
            "u1u2": float(-slope(cut(1), 0))}


def _correlated_normals(rng, phi, n_samples):
    """n_samples unit complex normals of phi's shape, AR(1) in time per entry with
    coefficient phi (stationary from the first); one sample at a time."""
    normal = lambda: (rng.standard_normal(phi.shape)
                      + 1j * rng.standard_normal(phi.shape)) / np.sqrt(2)
    z, root = normal(), np.sqrt(1 - phi ** 2)
    for _ in range(n_samples):
        yield z
        z = phi * z + root * normal()


def _correlated_blocks(rng, ff, chol, n_blocks, block_samples, tau):
    """Block means of |f|^2 and u u^H from AR(1) samples with correlation times tau."""
    phi = np.exp(-1.0 / np.maximum(tau, 1e-12))
    shape = ff.shape
    f_gen = _correlated_normals(rng, phi, n_blocks * block_samples)
    u_gen = _correlated_normals(rng, np.repeat(phi[..., None], 2, -1),
                                n_blocks * block_samples)
    amp = np.sqrt(ff)
    blocks = []
    for _ in range(n_blocks):
        bff = np.zeros(shape)
        buu = np.zeros(shape + (2, 2), complex)
        for _ in range(block_samples):
            f = amp * next(f_gen)
            u = np.einsum("yxij,yxj->yxi", chol, next(u_gen))
            bff += np.abs(f) ** 2
            buu += u[..., :, None] * u[..., None, :].conj()
        blocks.append((bff / block_samples, buu / block_samples))
    return blocks


def write_synthetic_run(path, text, ff_of_q, frame_of_q, n_blocks=64, block_samples=20,
                        seed=0, n_relax=None, box_scale=1.0, pressure=float("nan"),
                        block_pressures=None, tau_samples=None):
    """A run file whose blocks sample the given spectra; returns the path. n_relax: the
    slowest flexural mode's relaxation times in the whole run (None: independent
    samples); box_scale: the spectra follow the box box_scale L_ref while the file
    stores the reference q and area and `means/area_scale` (mesh runs under a
    barostat); pressure: the stored mean pressure; block_pressures: (n_blocks,) stored
    as /spectra/blocks/pressure (None: NaN, as in files without them); tau_samples: one
    AR(1) correlation time (in samples) of every mode instead of n_relax's: |f|^2 and
    u u^H then decorrelate as exp(-2 t / tau_samples), tau_int = coth(1 / tau_samples)
    samples (for the blocks, divided by block_samples when they are much longer). The
    file's clock follows the slowest flexural mode: its relaxation time tau_f = area
    C_ff / (kT L_f) (= 1 / (D_f kappa^R q^4), paper Eq. 7) is n_blocks block_samples /
    n_relax samples (tau_samples samples; one sample without either: about independent
    samples), and its scene's run.block_samples is block_samples, so that T / tau_f of
    the run is what was asked for."""
    scene = parse_scene(text).replace({"run.block_samples": int(block_samples)})
    n = scene.domain.n[0]
    qx, qy, area = grid(n, scene.domain.spacing, scene.run.method)
    QX, QY = np.meshgrid(qx / box_scale, qy / box_scale)
    q = np.hypot(QX, QY)
    q[0, 0] = np.inf
    ff = ff_of_q(q)
    ll, lt, tt = frame_of_q(q)
    eL = np.stack([QX / q, QY / q], -1)
    eT = np.stack([-eL[..., 1], eL[..., 0]], -1)
    o = lambda a, b: a[..., :, None] * b[..., None, :]
    S = (ll[..., None, None] * o(eL, eL) + tt[..., None, None] * o(eT, eT)
         + lt[..., None, None] * (o(eL, eT) + o(eT, eL)))
    S[0, 0] = np.eye(2) * 1e-30
    ff[0, 0] = 0.0
    chol = np.linalg.cholesky(S)
    rng = np.random.default_rng(seed)
    sample_time = area * box_scale ** 2 * np.max(ff) / (scene.noise.kT * scene.L_f)  # tau_f
    if tau_samples is not None:
        sample_time /= float(tau_samples)
    elif n_relax is not None:
        sample_time *= float(n_relax) / (n_blocks * block_samples)
    w = RunWriter.create(path, scene, qx, qy, area, sample_time, 1)
    datasets = ({} if box_scale == 1.0 else
                {"means/area_scale": np.array([float(box_scale) ** 2])})
    if n_relax is not None or tau_samples is not None:
        if tau_samples is not None:
            tau = np.full(ff.shape, float(tau_samples))
        else:
            tau = n_blocks * block_samples / float(n_relax) * ff / np.max(ff)
        blocks = _correlated_blocks(rng, ff, chol, n_blocks, block_samples, tau)
        return _write(w, blocks, n_blocks * block_samples, pressure, datasets, path,
                      block_pressures)
    blocks = []
    for _ in range(n_blocks):
        z = (rng.standard_normal((block_samples, n, n, 2))
             + 1j * rng.standard_normal((block_samples, n, n, 2))) / np.sqrt(2)
        u = np.einsum("yxij,syxj->syxi", chol, z)
        buu = np.einsum("syxi,syxj->yxij", u, u.conj()) / block_samples
        bff = ff * rng.gamma(block_samples, 1.0 / block_samples, size=ff.shape)
        blocks.append((bff, buu))
    return _write(w, blocks, n_blocks * block_samples, pressure, datasets, path,
                  block_pressures)


def _write(writer, blocks, n_samples, pressure, datasets, path, block_pressures=None):
    mff = np.mean([b[0] for b in blocks], 0)
    muu = np.mean([b[1] for b in blocks], 0)
    ckpt = {"arrays": {"dummy": np.zeros(1)}, "attrs": {"step": n_samples}}
    if block_pressures is not None:
        blocks = [(b[0], b[1], p) for b, p in zip(blocks, block_pressures, strict=True)]
    writer.flush(mff, muu, n_samples, blocks, ckpt, 0.0, pressure=pressure,
                 datasets=datasets)
    return path
