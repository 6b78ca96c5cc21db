"""Figures (matplotlib, Agg): the paper's three panels and the SI theory-figure RG flow.

Non-dimensionalization (captions of paper Figs. 2, 3): every spectrum is divided by its
harmonic amplitude at q_th, i.e. C_ff / (kT / (area kappa q_th^4)), C_u1u1 / H_u1u1(q_th),
C_u1u2 / H_u1u2(q_th) (signed, so the curve is positive), against q / q_th. Runs at
several temperatures then collapse onto one harmonic line above q_th and one anomalous
master curve below it.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .theory import inplane_qcut  # noqa: E402

PANELS = (("ff", r"$C_{ff}\,A\kappa q_{th}^4/k_BT$"),
          ("u1u1", r"$C_{u_1u_1}/H_{u_1u_1}(q_{th})$"),
          ("u1u2", r"$C_{u_1u_2}/H_{u_1u_2}(q_{th})$"))


def harmonic_scale(m, area, q_th):
    """Harmonic amplitude of each observable at q_th (the captions' units)."""
    cuts = inplane_qcut(q_th, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, area)
    return {"ff": m.kT * m.L_f / (area * m.D_f * m.kappa * q_th ** 4),
            "u1u1": float(cuts["u1u1"]), "u1u2": float(cuts["u1u2"])}


def spectra_figure(entries, out_path, title=None):
    """entries: list of dicts {label, spectrum, moduli, area, q_th, harmonic, rg} where
    harmonic/rg are dicts of curves {q, ff, u1u1, u1u2} (either may be None)."""
    has_odd = any(e["moduli"].K_odd != 0 or e["moduli"].A_odd != 0 for e in entries)
    panels = PANELS if has_odd else PANELS[:2]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.6),
                             constrained_layout=True)
    for i, e in enumerate(entries):
        color = f"C{i % 10}"
        scale = harmonic_scale(e["moduli"], e["area"], e["q_th"])
        sp = e["spectrum"]
        x = sp.q / e["q_th"]
        for ax, (key, ylabel) in zip(axes, panels):
            if scale[key] == 0:
                continue
            y, se = sp.mean[key] / scale[key], sp.se[key] / abs(scale[key])
            pos = y > 0
            ax.plot(x[pos], y[pos], ".", ms=3, color=color, label=e["label"])
            lo = np.where(y - se > 0, y - se, np.nan)
            ax.fill_between(x, lo, y + se, color=color, alpha=0.25, lw=0)
            for curve, style in ((e.get("harmonic"), "--"), (e.get("rg"), "-")):
                if curve is not None:
                    ax.plot(curve["q"] / e["q_th"], curve[key] / scale[key], style,
                            color=color, lw=1)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(r"$q/q_{th}$")
            ax.set_ylabel(ylabel)
            ax.axvline(1.0, color="0.7", lw=0.5)
    axes[0].legend(fontsize=7, title="dashed: harmonic, solid: RG", title_fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path


def rg_flow_figure(flows, out_path):
    """Running moduli X^R / X^o against L / l_th (SI theory figure). flows: list of
    (label, Flow, l_th)."""
    keys = (("kappa", r"$\kappa^R/\kappa$"), ("mu", r"$\mu^R/\mu$"),
            ("lam", r"$\lambda^R/\lambda$"), ("K_odd", r"$K^R/K$"), ("A_odd", r"$A^R/A$"))
    fig, axes = plt.subplots(1, len(flows), figsize=(5 * len(flows), 3.8),
                             constrained_layout=True, squeeze=False)
    for ax, (label, flow, l_th) in zip(axes[0], flows):
        L = 2 * np.pi / (flow.Lambda0 * np.exp(-flow.s)) / l_th
        y0 = flow.y[:, 0]
        names = {k: i for i, k in enumerate(("lam", "mu", "K_odd", "A_odd", "sigma", "L",
                                             "D_f"))}
        for key, lab in keys:
            if key == "kappa":
                ratio = flow.y[names["D_f"]] / y0[names["D_f"]]
            else:
                if y0[names[key]] == 0:
                    continue
                ratio = flow.y[names[key]] / y0[names[key]]
            ax.plot(L, np.abs(ratio), label=lab)
        sig = flow.y[names["sigma"]]
        ax.plot(L, np.abs(sig) / flow.moduli.mu, ":", color="k",
                label=r"$|\sigma^R|/\mu$")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(r"$L/\ell_{th}$")
        ax.set_title(f"{label}: $\\sigma_0$ = {flow.moduli.sigma0:.3g}", fontsize=9)
        ax.legend(fontsize=7)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path
