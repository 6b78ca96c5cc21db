"""Synthetic run files with known spectra (harmonic, or anomalous with a crossover), for
tests and demonstrations that must not depend on the solvers.

Each block mean is the sample covariance of `block_samples` complex Gaussian modes with
the prescribed covariance per q, so the noise has the statistics of a real run.
"""
from __future__ import annotations

import numpy as np

from oddmem.scene import Scene, parse_scene
from oddmem.store import RunWriter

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


def scene_text(lam=20.0, mu=20.0, kappa=1.0, K_odd=0.0, A_odd=0.0, kT=1.0, n=64):
    """The synthetic runs' scene (SPECTRAL_SCENE with these moduli, kT and an n x n
    grid) as canonical TOML."""
    return SPECTRAL_SCENE.replace({
        "model.lam": lam, "model.mu": mu, "model.kappa": kappa, "model.K_odd": K_odd,
        "model.A_odd": A_odd, "noise.kT": kT, "domain.n": [n, n]}).to_toml()


def grid(n, spacing=1.0):
    q = 2 * np.pi * np.fft.fftfreq(n, spacing)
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


def write_synthetic_run(path, text, ff_of_q, frame_of_q, n_blocks=64, block_samples=20,
                        seed=0):
    """A run file whose blocks sample the given spectra; returns the path."""
    scene = parse_scene(text)
    n = scene.domain.n[0]
    qx, qy, area = grid(n, scene.domain.spacing)
    QX, QY = np.meshgrid(qx, qy)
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
    w = RunWriter.create(path, scene, qx, qy, area, 1.0, 1)
    blocks = []
    for _ in range(n_blocks):
        z = (rng.standard_normal((block_samples, n, n, 2))
             + 1j * rng.standard_normal((block_samples, n, n, 2))) / np.sqrt(2)
        u = np.einsum("yxij,syxj->syxi", chol, z)
        buu = np.einsum("syxi,syxj->yxij", u, u.conj()) / block_samples
        bff = ff * rng.gamma(block_samples, 1.0 / block_samples, size=ff.shape)
        blocks.append((bff, buu))
    mff = np.mean([b[0] for b in blocks], 0)
    muu = np.mean([b[1] for b in blocks], 0)
    ckpt = {"arrays": {"dummy": np.zeros(1)}, "attrs": {"step": n_blocks * block_samples}}
    w.flush(mff, muu, n_blocks * block_samples, blocks, ckpt, 0.0)
    return path
