"""Paper Figs. 2-3 from pooled data sets (compare.paper): three panels, C_ff, C_u1u1 and
|C_u1u2| in the captions' units against q/q_th, log axes.

Styles: colour = kappa/kT (one colour per value, viridis over log10 kappa/kT); marker
shape and RG line style = moduli set; filled markers = mesh, open markers = spectral;
the shaded band is +-1 standard error of the pooled seeds; coloured lines = the RG
prediction (compare.rg, stress tuned to zero at the box); black dashed = harmonic (the
same curve for every data set in these units). C_u1u2 is drawn as |value|; a point of
the opposite sign to the harmonic one is marked with a cross.
"""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from . import paper  # noqa: E402

PANELS = {"fig2": (("ff", r"$C_{ff}\,/\,[k_BT/(A\kappa q_{th}^4)]$"),
                   ("u1u1", r"$C_{u_1u_1}\,/\,\frac{k_BT(2K_{odd}^2+\mu(\lambda+3\mu))}"
                    r"{A(\lambda+3\mu)(K_{odd}^2+\mu(\lambda+2\mu))q_{th}^2}$"),
                   ("u1u2", r"$|C_{u_1u_2}|\,/\,\frac{k_BT K_{odd}(\lambda+\mu)}"
                    r"{A(\lambda+3\mu)(K_{odd}^2+\mu(\lambda+2\mu))q_{th}^2}$")),
          "fig3": (("ff", r"$C_{ff}\,/\,[k_BT/(A\kappa q_{th}^4)]$"),
                   ("u1u1", r"$C_{u_1u_1}\,/\,[k_BT/(A(\lambda+2\mu)q_{th}^2)]$"),
                   ("u1u2", r"$|C_{u_1u_2}|\,/\,\frac{k_BT A_{odd}}"
                    r"{A(\lambda+3\mu)(\lambda+2\mu)q_{th}^2}$"))}
MARKERS = "os^Dvp*"
RG_LINES = ("-", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1)))   # per moduli set
METHOD_FILL = {"mesh": True, "spectral": False}


def _colour(kappa_over_kT, lo, hi):
    t = 0.5 if hi == lo else (math.log10(kappa_over_kT) - lo) / (hi - lo)
    return plt.get_cmap("viridis")(0.05 + 0.75 * t)


def _draw(ax, x, y, se, colour, marker, filled):
    a = np.abs(y)
    ax.plot(x, a, marker, ms=3.5, color=colour, mfc=colour if filled else "none", lw=0)
    flipped = y < 0
    if np.any(flipped):
        ax.plot(x[flipped], a[flipped], "x", ms=4, color=colour, lw=0)
    ax.fill_between(x, np.where(a - se > 0, a - se, np.nan), a + se, color=colour,
                    alpha=0.18, lw=0)


def figure(datasets, figure_name, out_path, title=None):
    """Draw Fig. 2 ('fig2') or Fig. 3 ('fig3') of `datasets` (compare.paper.DataSet) into
    out_path. Returns the number of data sets drawn."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 6.2), constrained_layout=True)
    temps = [math.log10(d.kappa_over_kT) for d in datasets]
    lo, hi = min(temps), max(temps)
    sets = list(dict.fromkeys(paper.moduli_set(d.moduli) for d in datasets))
    curves = [paper.pooled_curve(d) for d in datasets]
    x_all = np.concatenate([c.x for c in curves])
    xs = np.geomspace(x_all.min(), x_all.max(), 120)
    harmonic = paper.theory_curves(datasets[0], xs, with_rg=False)["harmonic"]
    theory = {}   # one RG curve per data set (both methods share it), over its own q
    for d in datasets:
        x_d = np.concatenate([c.x for e, c in zip(datasets, curves) if e.key == d.key])
        x_d = np.geomspace(x_d.min(), x_d.max(), 60)
        theory.setdefault(d.key, (x_d, paper.theory_curves(d, x_d)["rg"]))
    for ax, (key, ylabel) in zip(axes, PANELS[figure_name]):
        for k, (x_d, rg_curves) in theory.items():
            if rg_curves is not None:
                ax.plot(x_d, np.abs(rg_curves[key]), ls=RG_LINES[sets.index(k[1:]) %
                                                                 len(RG_LINES)],
                        lw=1.1, color=_colour(k[0], lo, hi))
        ax.plot(xs, np.abs(harmonic[key]), "k--", lw=1.0, zorder=5)
        for d, c in zip(datasets, curves):
            _draw(ax, c.x, c.y[key], c.se[key], _colour(d.kappa_over_kT, lo, hi),
                  MARKERS[sets.index(paper.moduli_set(d.moduli)) % len(MARKERS)],
                  METHOD_FILL.get(d.method, True))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axvline(1.0, color="0.6", lw=0.6, ls=":")
        ax.set_xlabel(r"$q/q_{th}$ (along $(q, 0)$)")
        ax.set_ylabel(ylabel)
    handles = _legend(datasets, sets, lo, hi)
    fig.legend(handles=handles, fontsize=8, loc="outside lower center",
               ncol=min(len(handles), 5))
    if title:
        fig.suptitle(title, fontsize=9)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return len(datasets)


def _legend(datasets, sets, lo, hi):
    handles = [Line2D([], [], color=_colour(v, lo, hi), lw=3,
                      label=f"$\\kappa/k_BT$ = {v:g}")
               for v in sorted({d.kappa_over_kT for d in datasets})]
    for i, s in enumerate(sets):
        lam, mu, K, A = s
        odd = f"$K_{{odd}}$ = {K:.4g}" if K else f"$A_{{odd}}$ = {A:.4g}"
        label = f"{odd} ($\\lambda+8C_2$ = {lam:.4g}, $\\mu$ = {mu:.4g})"
        handles.append(Line2D([], [], marker=MARKERS[i % len(MARKERS)], color="0.3",
                              ls=RG_LINES[i % len(RG_LINES)], lw=1.0, label=label))
    for method in sorted({d.method for d in datasets}):
        filled = METHOD_FILL.get(method, True)
        handles.append(Line2D([], [], marker="o", color="0.3", lw=0,
                              mfc="0.3" if filled else "none",
                              label=f"{method} ({'filled' if filled else 'open'})"))
    handles += [Line2D([], [], color="k", ls="--", label="harmonic"),
                Line2D([], [], color="0.3", ls="-",
                       label="RG ($\\sigma^R$ = 0 at the box; line style = moduli set)"),
                Line2D([], [], marker="x", color="0.3", lw=0,
                       label="opposite sign (|value|)")]
    return handles
