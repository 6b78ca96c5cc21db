"""kappa^R per exact |q| shell of a run file, and the ratio of two runs' kappa^R on common q.

kappa^R(q) = kT L_f / (D_f area q^4 C_ff(q)) (the harmonic flexural formula inverted,
main text: "replacing the microscopic values with kappa^R(q)") on the exact |q| shells
of `radial_spectrum`, in the box the barostat held (mesh: s L_ref; box="actual"); its
error is the block error of C_ff propagated (relative error of kappa = that of C_ff).
x = q / q_th with q_th = 2 pi / l_th, l_th the classical thermal length of the run's
continuum moduli.

`kappa_ratio` interpolates log kappa^R of the second run linearly in log q at the first
run's shells (extrapolating by at most 10 % in q below the second run's range); its
error adds both relative errors in quadrature (for the interpolated one the larger of
the two neighbouring shells'). "tension" is (kappa_a - kappa_b) q^2: constant in q if
the two differ by a tension term sigma / q^2. `pooled` gives inverse-variance means. `running_moduli_bins`: kappa^R and 1 / mu^R of a
run in logarithmic |q| bins, per block, the input of the crossover fit of several runs
(compare.fit.crossover).
"""
from __future__ import annotations

import math

import numpy as np

from .fit.rules import lattice_window_end
from .measure import load, pressure_stats, radial_spectrum
from .theory import thermal_length_classical


def kappa_shells(path, n):
    """kappa^R and its error on the lowest n |q| shells of one run file (a dict of lists,
    with the run's method, box scale, area, l_th, q_th and mean pressure)."""
    run = load(path, box="actual")
    m = run.moduli
    sp = radial_spectrum(run)
    q, ff, se = sp.q[:n], sp.mean["ff"][:n], sp.se["ff"][:n]
    kap = m.kT * m.L_f / (run.area * m.D_f * q ** 4 * ff)
    l_th = thermal_length_classical(m.kappa, m.kT, m.lam, m.mu)
    ps = pressure_stats(path)
    return {"file": str(path).split("/")[-1], "method": run.method,
            "box_scale": run.box_scale, "area": run.area, "l_th": l_th,
            "q_th": 2 * math.pi / l_th, "n_blocks": int(sp.blocks["ff"].shape[0]),
            "pressure": ps["mean"], "pressure_error": ps["error"],
            "q": q.tolist(), "x": (q * l_th / (2 * math.pi)).tolist(),
            "modes": sp.counts[:n].tolist(), "kappa": kap.tolist(),
            "kappa_error": (kap * se / ff).tolist()}


def kappa_ratio(a, b):
    """Rows {q, x, kappa_a, kappa_b, ratio, tension, and their errors} at the shells of
    `a` (a `kappa_shells` dict) within the q range of `b` (its kappa^R interpolated)."""
    qa, qb = np.array(a["q"]), np.array(b["q"])
    ka, kb = np.array(a["kappa"]), np.array(b["kappa"])
    ra = np.array(a["kappa_error"]) / ka
    rb = np.array(b["kappa_error"]) / kb
    rows = []
    for i, q in enumerate(qa):
        if q < qb[0] * 0.9 or q > qb[-1]:
            continue
        j = int(np.clip(np.searchsorted(qb, q) - 1, 0, len(qb) - 2))
        t = (math.log(q) - math.log(qb[j])) / (math.log(qb[j + 1]) - math.log(qb[j]))
        kbq = math.exp((1 - t) * math.log(kb[j]) + t * math.log(kb[j + 1]))
        rel = math.hypot(ra[i], max(rb[j], rb[j + 1]))
        r = ka[i] / kbq
        dk_err = math.hypot(ra[i] * ka[i], max(rb[j], rb[j + 1]) * kbq)
        rows.append({"q": float(q), "x": a["x"][i], "kappa_a": float(ka[i]),
                     "kappa_b": kbq, "ratio": r, "ratio_error": r * rel,
                     "tension": (ka[i] - kbq) * q * q, "tension_error": dk_err * q * q})
    return rows


def pooled(rows, key, q_lo=0.0, q_hi=np.inf):
    """Inverse-variance weighted mean of rows[key] over q_lo <= q <= q_hi, its error, and
    chi^2/dof about it."""
    sel = [r for r in rows if q_lo <= r["q"] <= q_hi]
    v = np.array([r[key] for r in sel])
    e = np.array([r[key + "_error"] for r in sel])
    w = 1 / e ** 2
    m = float(np.sum(w * v) / np.sum(w))
    chi2 = float(np.sum(w * (v - m) ** 2) / max(len(v) - 1, 1))
    return {"mean": m, "error": float(np.sum(w) ** -0.5), "chi2_dof": chi2, "n": len(v),
            "q_range": [float(sel[0]["q"]), float(sel[-1]["q"])]}


LOG_BIN_WIDTH = 0.1  # ln q: the bins of `running_moduli_bins`


def running_moduli_bins(run, width=LOG_BIN_WIDTH):
    """A run's (compare.measure.load(path, box="actual")) running moduli in logarithmic
    |q| bins, as per-block means of the linear observables q^4 C_ff and q^2 C_TT (exact
    shells pooled, each mode weighted equally; in the box the barostat held), so that
    blocks and runs pool without bias:

        kappa^R(q) = kappa_scale / <q^4 C_ff>,   1 / mu^R(q) = inv_mu_scale <q^2 C_TT>

    (the harmonic formulas inverted; 1 / mu^R for an even sheet). Bins of `width` in ln q
    from the lowest q; q per bin is the mode-weighted geometric mean. Also the run's
    method, box, q_th (2 pi / l_th, classical) and q_lattice (mesh: where the harmonic
    lattice corrections reach 2 %, compare.fit.rules.lattice_window_end; inf otherwise).
    A dict of lists (JSON-ready): what `compare.fit.crossover` fits."""
    m = run.moduli
    sp = radial_spectrum(run)
    q, w = sp.q, sp.counts.astype(float)
    b = np.floor(np.log(q / q[0]) / width + 1e-9).astype(int)
    nbin = int(b.max()) + 1
    weight = np.bincount(b, w, nbin)
    keep = weight > 0

    def pooled(blocks):  # (blocks, shells) -> (blocks, bins): mode-weighted bin means
        return np.stack([np.bincount(b, w * row, nbin)[keep] / weight[keep] for row in blocks])

    l_th = thermal_length_classical(m.kappa, m.kT, m.lam, m.mu)
    return {"file": str(run.path).split("/")[-1], "method": run.method,
            "n": list(run.scene.domain.n), "seed": run.scene.run.seed,
            "box_scale": run.box_scale, "area": run.area, "l_th": l_th,
            "q_th": 2 * math.pi / l_th, "q_lattice": lattice_window_end(run),
            "kappa_scale": m.kT * m.L_f / (m.D_f * run.area),
            "inv_mu_scale": m.D * run.area / (m.kT * m.L),
            "q": np.exp(np.bincount(b, w * np.log(q), nbin)[keep] / weight[keep]).tolist(),
            "modes": weight[keep].astype(int).tolist(),
            "q4_C_ff_blocks": pooled(sp.blocks["ff"] * q ** 4).tolist(),
            "q2_C_TT_blocks": pooled(sp.blocks["u2u2"] * q ** 2).tolist()}
