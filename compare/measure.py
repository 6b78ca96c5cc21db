"""Measured spectra of a run file (either method): means, standard errors, cuts, and the
effective moduli obtained by inverting the harmonic formulas (main text: "replacing the
microscopic values with kappa^R(q), lam^R(q), ...").

Standard errors come from the per-block means: SE = sd_blocks / sqrt(n_blocks) *
sqrt(tau_int), tau_int the integrated autocorrelation time of the block series
(emcee.autocorr.integrated_time, in blocks, floored at 1).

Observables (DESIGN 3.3): `ff` per co-dimension; in-plane spectra are projected on the
right-handed frame (e_L = q_hat, e_T = z x q_hat), so that along (q, 0) `LL = u1u1`,
`LT = Re u1u2`, `TT = u2u2`. The radial cut averages shells of |q| (isotropic theory),
the axis cut uses the (+-q, 0) row only (the paper's Figs. 2, 3).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from oddmem.store import read_run

from .theory import Moduli

OBSERVABLES = ("ff", "u1u1", "u1u2", "u2u2")


@dataclass
class Run:
    path: str
    data: object          # oddmem.store.RunFile (q and area of the box chosen at load)
    scene: object
    moduli: Moduli
    method: str
    pressure: float = float("nan")   # the run's mean sampled pressure (NaN: none)
    pressure_error: float = float("nan")  # its standard error from the block pressures
    #                                       (NaN: the file has none; pressure_stats)
    pressure_blocks: int = 0         # how many finite block pressures the file holds
    box_scale: float = 1.0           # the box's linear scale applied to q and area
    box_source: str = "reference"    # where box_scale came from (actual_box_scale)

    @property
    def area(self):
        return self.data.area

    @property
    def box_length(self):
        return float(np.sqrt(self.data.area))

    @property
    def cutoff(self):
        """UV cutoff Lambda0 = pi / a (the coarser grid step, or the lattice spacing)."""
        a = max(self.scene.grid_spacing) if self.method == "spectral" else 1.0
        return float(np.pi / a)


def load(path, box="reference") -> Run:
    """A run file's spectra, read once (oddmem.store.read_run: verified). box="actual":
    a mesh run's q and area refer to the box the barostat held while sampling (s L_ref,
    s^2 = the stored mean area scale) instead of the reference lattice the file's q and
    area describe (spectral runs: unchanged)."""
    if box not in ("actual", "reference"):
        raise ValueError(f"box must be 'actual' or 'reference' (got {box!r})")
    data = read_run(path)
    scene = data.scene
    method = str(data.provenance.get("method", scene.run.method))
    scale, source = box_scale(data)
    stats = block_pressure_stats(data.block_pressures)
    if box == "actual" and method == "mesh" and scale != 1.0:
        data = replace(data, qx=data.qx / scale, qy=data.qy / scale,
                       area=data.area * scale ** 2)
    else:
        scale, source = 1.0, "reference"
    return Run(str(path), data, scene, Moduli.from_scene(scene), method, data.pressure,
               stats["error"], stats["n_blocks"], scale, source)


def box_scale(data):
    """(linear box scale, source) of a run file's contents: the scale from the mean
    sampled area scale `means/area_scale` (mesh, DESIGN 4.2), else from the last
    checkpoint's `box_scale` (files written before the mean was recorded), else 1."""
    area_scale = data.datasets.get("means/area_scale")
    mean = float(area_scale[0]) if area_scale is not None else math.nan
    if math.isfinite(mean) and mean > 0:
        return math.sqrt(mean), "mean over the samples"
    if "box_scale" in data.checkpoint_attrs:
        return float(data.checkpoint_attrs["box_scale"]), "last checkpoint"
    return 1.0, "reference"


def pressure_stats(path):
    """{"mean", "error", "n_blocks"} of the block pressures `/spectra/blocks/pressure` of
    the run file at `path` (block_pressure_stats)."""
    return block_pressure_stats(read_run(path).block_pressures)


def block_pressure_stats(pressures):
    """{"mean", "error", "n_blocks"} of the block pressures (the blocks that have one;
    error: autocorrelation-corrected, mean_and_error); NaN and 0 blocks where the file
    has none (written before they were recorded)."""
    p = np.asarray(pressures, float)
    p = p[np.isfinite(p)]
    if len(p) < 2:
        return {"mean": float("nan"), "error": float("nan"), "n_blocks": int(len(p))}
    mean, se, _ = mean_and_error(p[:, None])
    return {"mean": float(mean[0]), "error": float(se[0]), "n_blocks": int(len(p))}


def integrated_time(series):
    """tau_int (in samples) of each column of series (n, k); 1 where too short."""
    series = np.asarray(series, float)
    n = series.shape[0]
    if n < 8:
        return np.ones(series.shape[1:])
    from emcee.autocorr import integrated_time as emcee_tau
    flat = series.reshape(n, -1)
    tau = np.ones(flat.shape[1])
    ok = np.ptp(flat, axis=0) > 0
    if ok.any():
        tau[ok] = emcee_tau(flat[:, ok], c=5, tol=0, quiet=True, has_walkers=False)
    return np.clip(tau, 1.0, n / 4).reshape(series.shape[1:])


def mean_and_error(blocks):
    """Mean and autocorrelation-corrected standard error over the first axis."""
    blocks = np.asarray(blocks, float)
    nb = blocks.shape[0]
    mean = blocks.mean(0)
    if nb < 2:
        return mean, np.full(mean.shape, np.nan), np.ones(mean.shape)
    tau = integrated_time(blocks)
    return mean, blocks.std(0, ddof=1) / np.sqrt(nb) * np.sqrt(tau), tau


def frame_components(qx, qy, uu):
    """Re <u u^H> (..., ny, nx, 2, 2) projected on (e_L, e_T): (LL, LT, TT) stacked last."""
    QX, QY = np.meshgrid(qx, qy)
    q = np.hypot(QX, QY)
    with np.errstate(invalid="ignore", divide="ignore"):
        eL = np.stack([QX / q, QY / q], -1)
    eT = np.stack([-eL[..., 1], eL[..., 0]], -1)
    S = np.real(uu)
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    proj = lambda a, b: np.einsum("...i,...ij,...j->...", a, S, b)
    return np.stack([proj(eL, eL), proj(eL, eT), proj(eT, eT)], -1)


@dataclass
class Spectrum:
    """One cut: q (nq,), and per observable mean/se (nq,) and blocks (nb, nq)."""
    kind: str
    q: np.ndarray
    mean: dict = field(default_factory=dict)
    se: dict = field(default_factory=dict)
    blocks: dict = field(default_factory=dict)
    counts: np.ndarray | None = None

    def select(self, mask):
        return Spectrum(self.kind, self.q[mask], {k: v[mask] for k, v in self.mean.items()},
                        {k: v[mask] for k, v in self.se.items()},
                        {k: v[:, mask] for k, v in self.blocks.items()},
                        None if self.counts is None else self.counts[mask])

    def block_range(self, start, stop):
        """The cut from the blocks start:stop only (means and errors recomputed): the
        first and second halves of a run."""
        sp = Spectrum(self.kind, self.q, counts=self.counts)
        for name, blocks in self.blocks.items():
            sp.blocks[name] = blocks[start:stop]
            sp.mean[name], sp.se[name], _ = mean_and_error(sp.blocks[name])
        return sp


def _fields(data, use_blocks=True):
    """Per-block (nb, ny, nx, 4) stack of ff, LL, LT, TT; the running mean if no blocks."""
    if use_blocks and data.blocks["ff"].shape[0] >= 2:
        ff, uu = data.blocks["ff"], data.blocks["uu"]
    else:
        ff, uu = data.spectra["ff"][None], data.spectra["uu"][None]
    return np.concatenate([ff[..., None], frame_components(data.qx, data.qy, uu)], -1)


def _q_max_isotropic(qx, qy):
    """Largest |q| inside the grid's inscribed circle (no anisotropic corners/Nyquist)."""
    return min(np.abs(qx).max(), np.abs(qy).max())


def radial_spectrum(run: Run, q_max=None) -> Spectrum:
    """Averages over the modes of each distinct |q| (exact shells, so a model evaluated
    at q is exactly what the bin measures; no curvature bias from wide shells)."""
    d = run.data
    stack = _fields(d)
    QX, QY = np.meshgrid(d.qx, d.qy)
    q = np.hypot(QX, QY)
    q_max = _q_max_isotropic(d.qx, d.qy) if q_max is None else q_max
    keep = (q > 0) & (q <= q_max * (1 + 1e-12))
    dq = min(np.abs(d.qx[d.qx != 0]).min(), np.abs(d.qy[d.qy != 0]).min())
    key = np.rint((q[keep] / dq) ** 2 * 1e6).astype(np.int64)
    _, inv = np.unique(key, return_inverse=True)
    return _binned("radial", q[keep], stack[:, keep, :], inv)


def axis_spectrum(run: Run) -> Spectrum:
    """The (q, 0) cut: row qy = 0, +q and -q averaged, q > 0."""
    d = run.data
    stack = _fields(d)
    row = int(np.argmin(np.abs(d.qy)))
    keep = d.qx != 0
    q_abs = np.abs(d.qx[keep])
    _, inv = np.unique(np.round(q_abs / q_abs.min(), 6), return_inverse=True)
    return _binned("axis", q_abs, stack[:, row, keep, :], inv)


def _binned(kind, q, vals, inv):
    """Average vals (nb, npts, 4) over the groups inv of points; q per group."""
    counts = np.bincount(inv)
    qbar = np.bincount(inv, q) / counts
    nb = vals.shape[0]
    binned = np.stack([np.bincount(inv, vals[b, :, k]) / counts
                       for b in range(nb) for k in range(4)]).reshape(nb, 4, -1)
    return _spectrum(kind, qbar, binned, counts)


def _spectrum(kind, q, binned, counts):
    sp = Spectrum(kind, q, counts=counts)
    for k, name in enumerate(OBSERVABLES):
        blocks = binned[:, k, :]
        sp.mean[name], sp.se[name], _ = mean_and_error(blocks)
        sp.blocks[name] = blocks
    return sp


# ------------------------------------------------------------------ effective moduli --
def effective_kappa(q, ff, m: Moduli, area, sigma=0.0):
    """kappa^R(q) = kT L_f / (area D_f q^4 C_ff) - sigma / q^2 (paper Eq. 7 inverted)."""
    q = np.asarray(q, float)
    return m.kT * m.L_f / (area * m.D_f * q ** 4 * np.asarray(ff)) - sigma / q ** 2


def effective_inplane(q, ll, lt, tt, m: Moduli, area, free_odd=None):
    """(lam^R, mu^R, odd^R) per q from C_LL, C_LT, C_TT by inverting the closed forms
    (compare.theory). Three equations fix three unknowns, so one odd modulus is held at
    zero: free_odd = 'A_odd' (K_odd = 0) or 'K_odd' (A_odd = 0); default: the one the
    scene has (odd_modulus). Both have closed forms, with s = C area D q^2 / (kT L):
      K_odd = 0:  lam + 2 mu = B = 1/s_LL,  mu = (1 + s_LT^2 B^2) / (s_TT - s_LT^2 B),
                  A_odd = s_LT (B + mu) B;
      A_odd = 0:  with P = lam + 3 mu, Q = lam + mu, J = mu (lam + 2 mu) + K_odd^2, the
                  spectra give s_TT - s_LL = Q / J, s_LL + s_TT = P (1 + 4 r^2) / J and
                  r = K_odd / P = -s_LT / (s_TT - s_LL), so
                  J = 4 / ((s_LL + s_TT)^2 / (1 + 4 r^2) - (s_TT - s_LL)^2),
                  P = (s_LL + s_TT) J / (1 + 4 r^2),  Q = (s_TT - s_LL) J,
                  mu = (P - Q) / 2, lam = Q - mu, K_odd = r P.
    Broadcasts: q (nq,) against spectra (..., nq), e.g. one row per block."""
    free_odd = (odd_modulus(m) or "A_odd") if free_odd is None else free_odd
    q = np.asarray(q, float)
    scale = area * m.D * q ** 2 / (m.kT * m.L)
    s_ll, s_lt, s_tt = (np.asarray(c, float) * scale for c in (ll, lt, tt))
    if free_odd == "A_odd":
        B = 1.0 / s_ll
        mu = (1 + s_lt ** 2 * B ** 2) / (s_tt - s_lt ** 2 * B)
        return {"lam": B - 2 * mu, "mu": mu, "A_odd": s_lt * (B + mu) * B,
                "K_odd": np.zeros_like(B)}
    total, diff = s_ll + s_tt, s_tt - s_ll
    r = -s_lt / diff
    J = 4.0 / (total ** 2 / (1 + 4 * r ** 2) - diff ** 2)
    P, Q = total * J / (1 + 4 * r ** 2), diff * J
    mu = 0.5 * (P - Q)
    return {"lam": Q - mu, "mu": mu, "K_odd": r * P, "A_odd": np.zeros_like(mu)}


def odd_modulus(m: Moduli):
    """The odd modulus the in-plane inversion fits for a scene: "K_odd" where only K_odd
    is set, "A_odd" where A_odd is (with both, K_odd is held at zero), None without
    odd moduli."""
    if m.A_odd != 0.0:
        return "A_odd"
    return "K_odd" if m.K_odd != 0.0 else None


def effective_moduli(spectrum: Spectrum, m: Moduli, area, sigma=0.0):
    """All effective moduli per q of a cut (kappa^R with the tension term removed)."""
    out = {"q": spectrum.q, "kappa": effective_kappa(spectrum.q, spectrum.mean["ff"], m, area,
                                                     sigma)}
    out.update(effective_inplane(spectrum.q, spectrum.mean["u1u1"], spectrum.mean["u1u2"],
                                 spectrum.mean["u2u2"], m, area))
    return out


ODD_RATIO_NAMES = {"K_odd": "K_odd/mu", "A_odd": "A_odd/mu"}


def odd_ratio(q, ll, lt, tt, m: Moduli, area, odd):
    """R = odd^R / mu^R per q (odd: "K_odd" or "A_odd", the modulus effective_inplane
    fits, the other held at zero); broadcasts like effective_inplane."""
    eff = effective_inplane(q, ll, lt, tt, m, area, free_odd=odd)
    return eff[odd] / eff["mu"]


def odd_ratio_spectrum(spectrum: Spectrum, m: Moduli, area):
    """The odd ratio R(q) = odd^R(q) / mu^R(q) of a cut, odd the scene's odd modulus
    (odd_modulus; None without one): {"observable" ("K_odd/mu" or "A_odd/mu"),
    "odd_modulus", "cut", "q", "value", "error", "blocks" (nb, nq), "tau"}.
    value: R of the mean spectra (the inversion is nonlinear, so R of one block's
    spectra is biased by its noise, R of their mean much less); blocks: R of each
    block's spectra, whose fluctuations are those of R of the mean to first order;
    error: their mean_and_error (autocorrelation corrected), tau their tau_int."""
    odd = odd_modulus(m)
    if odd is None:
        return None
    cut = lambda source: [source[k] for k in ("u1u1", "u1u2", "u2u2")]
    with np.errstate(invalid="ignore", divide="ignore"):
        value = odd_ratio(spectrum.q, *cut(spectrum.mean), m, area, odd)
        blocks = odd_ratio(spectrum.q, *cut(spectrum.blocks), m, area, odd)
    _, error, tau = mean_and_error(blocks)
    return {"observable": ODD_RATIO_NAMES[odd], "odd_modulus": odd, "cut": spectrum.kind,
            "q": spectrum.q, "value": value, "error": error, "blocks": blocks, "tau": tau}


# ------------------------------------------------------------- relaxation times --
MIN_BLOCKS_PER_TAU = 20   # a block estimate of tau_int needs this many tau's of data
RESOLVED_TAU_BLOCKS = 2.0  # tau_int of the block means below this: not resolved


def block_time(run):
    """The duration of one block: sample interval x samples per block."""
    return run.data.sample_interval_time * run.scene.run.block_samples


def sampled_time(run):
    """T: the time the run sampled (samples x sample interval; equilibration excluded)."""
    return run.data.n_samples * run.data.sample_interval_time


def acceleration_at(run, q):
    """The Fourier-acceleration factor a_f of the flexural mode (q, 0) (the grid's
    nearest q_x > 0 on the q_y = 0 row; 1 without [acceleration]): an accelerated mode
    relaxes a_f times faster (docs/choosing.md)."""
    a_f = run.data.datasets.get("acceleration/a_f")
    if a_f is None:
        return 1.0
    row = int(np.argmin(np.abs(run.data.qy)))
    col = int(np.argmin(np.where(run.data.qx > 0, np.abs(run.data.qx - q), np.inf)))
    return float(a_f[row, col])


def flexural_relaxation_time(run, spectrum, index=0):
    """(measured, model) relaxation times of |f_q|^2 at q = spectrum.q[index].
    measured: the integrated autocorrelation time of the block means of C_ff(q) (tau_int
    in blocks x block_time), NaN where the blocks do not resolve it (tau_int <
    RESOLVED_TAU_BLOCKS blocks: shorter than about a block) or the run is too short to
    measure it (fewer than MIN_BLOCKS_PER_TAU tau_int's of blocks); model: 1 / (a_f D_f
    kappa^R q^4) with kappa^R from the measured C_ff(q) (paper Eq. 7 inverted, no
    tension; effective_kappa) and a_f the run's acceleration factor of that mode."""
    blocks = spectrum.blocks["ff"][:, index:index + 1]
    tau_blocks = float(integrated_time(blocks)[0])
    resolved = (tau_blocks >= RESOLVED_TAU_BLOCKS
                and blocks.shape[0] >= MIN_BLOCKS_PER_TAU * tau_blocks)
    measured = tau_blocks * block_time(run) if resolved else float("nan")
    q = float(spectrum.q[index])
    kappa_r = float(effective_kappa(q, spectrum.mean["ff"][index], run.moduli, run.area))
    model = 1.0 / (acceleration_at(run, q) * run.moduli.D_f * kappa_r * q ** 4)
    return measured, model
