"""Figures (matplotlib, Agg): the paper's three panels and the SI theory-figure RG flow.

Non-dimensionalization (captions of paper Figs. 2, 3): every spectrum is divided by its
harmonic amplitude at q_th, i.e. C_ff / (kT / (area kappa q_th^4)), C_u1u1 / H_u1u1(q_th),
C_u1u2 / H_u1u2(q_th) (signed, so the harmonic curve is positive), against q / q_th. Runs
at several temperatures then collapse onto one harmonic line above q_th and one anomalous
master curve below it. In these units the harmonic line is the same for every run, so it
is drawn once, in black, when the runs share it.

Each panel shows, per run (one colour each): the measured (q, 0) cut with its standard
error band, the RG prediction (solid), the power law fitted by `oddmem fit` (dash-dot,
drawn across the fit window, which is shaded) and, for C_u1u2, which can change sign,
|C_u1u2| with filled markers where it has the harmonic sign and open markers where it has
the opposite one.
"""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from .fit import fitted_curves as fit_curves  # noqa: E402
from .theory import inplane_qcut  # noqa: E402

PANELS = (("ff", r"$C_{ff}\,A\kappa q_{th}^4/k_BT$"),
          ("u1u1", r"$C_{u_1u_1}/H_{u_1u_1}(q_{th})$"),
          ("u1u2", r"$|C_{u_1u_2}|/|H_{u_1u_2}(q_{th})|$"))
# fitted quantity of each panel: (key of the fit result, its symbol)
FIT_OF_PANEL = {"ff": ("eta", r"\eta"), "u1u1": ("eta_u", r"\eta_u"),
                "u1u2": ("u1u2", r"\theta")}
HARMONIC_STYLE = dict(ls="--", lw=1.0)
RG_STYLE = dict(ls="-", lw=1.2)
FIT_STYLE = dict(ls="-.", lw=2.0)


def harmonic_scale(m, area, q_th):
    """Harmonic amplitude of each observable at q_th (the captions' units)."""
    cuts = inplane_qcut(q_th, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, area)
    return {"ff": m.kT * m.L_f / (area * m.D_f * m.kappa * q_th ** 4),
            "u1u1": float(cuts["u1u1"]), "u1u2": float(cuts["u1u2"])}


def fitted_curves(fit, m, area, q):
    """The models of `compare.fit` at the fitted parameters, evaluated at q: a dict
    {ff, u1u1, u1u2} holding the observables that were fitted (fit: `fit_exponents`'s
    result)."""
    return fit_curves(fit, m, area, q)


def _same_curve(curves, rtol=1e-6):
    """True if the (x, y) curves coincide on their common x range (log interpolation)."""
    x0, y0 = curves[0]
    for x, y in curves[1:]:
        lo, hi = max(x0.min(), x.min()), min(x0.max(), x.max())
        xs = x0[(x0 >= lo) & (x0 <= hi)]
        if len(xs) < 2 or np.any(y <= 0) or np.any(y0 <= 0):
            return False
        a = np.interp(np.log(xs), np.log(x0), np.log(y0))
        b = np.interp(np.log(xs), np.log(x), np.log(y))
        if not np.allclose(a, b, rtol=0, atol=rtol):
            return False
    return True


def _draw_data(ax, x, y, se, color, label):
    """Measured points with their error band; values <= 0 shown as |y| with open markers."""
    pos, neg = y > 0, y < 0
    ax.plot(x[pos], y[pos], "o", ms=3, color=color, label=label)
    if np.any(neg):
        ax.plot(x[neg], -y[neg], "o", ms=3.5, mfc="none", color=color,
                label=f"{label}: opposite sign, |value|")
    a = np.abs(y)
    ax.fill_between(x, np.where(a - se > 0, a - se, np.nan), a + se, color=color,
                    alpha=0.25, lw=0)


def spectra_figure(entries, out_path, title=None):
    """entries: list of dicts {label, spectrum, moduli, area, q_th, harmonic, rg, fit}
    where harmonic/rg are dicts of curves {q, ff, u1u1, u1u2} (either may be None) and
    fit is `fit_exponents`'s result (optional). Returns the Figure's path; the figure is
    closed after saving (`spectra_axes` builds it without saving, for inspection)."""
    fig = spectra_axes(entries, title)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path


def spectra_axes(entries, title=None):
    """The figure of `spectra_figure`, not saved: one panel per observable."""
    has_odd = any(e["moduli"].K_odd != 0 or e["moduli"].A_odd != 0 for e in entries)
    panels = PANELS if has_odd else PANELS[:2]
    legend_rows = math.ceil((6 + 4 * len(entries)) / 2)
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels),
                                                      3.8 + 0.17 * legend_rows),
                             constrained_layout=True)
    scales = [harmonic_scale(e["moduli"], e["area"], e["q_th"]) for e in entries]
    for ax, (key, ylabel) in zip(axes, panels):
        harm = [(e["harmonic"]["q"] / e["q_th"], e["harmonic"][key] / s[key])
                for e, s in zip(entries, scales) if e.get("harmonic") and s[key] != 0]
        shared_harmonic = len(harm) == len(entries) and _same_curve(harm)
        if shared_harmonic:   # one line across every run's q range
            x_all = np.concatenate([h[0] for h in harm])
            y_all = np.concatenate([h[1] for h in harm])
            order = np.argsort(x_all)
            ax.plot(x_all[order], y_all[order], color="k", **HARMONIC_STYLE,
                    label="harmonic (the same for every run)" if len(entries) > 1
                    else "harmonic")
        for i, (e, scale) in enumerate(zip(entries, scales)):
            if scale[key] == 0:
                continue
            color = f"C{i % 10}"
            sp = e["spectrum"]
            x = sp.q / e["q_th"]
            _draw_data(ax, x, sp.mean[key] / scale[key], sp.se[key] / abs(scale[key]),
                       color, e["label"])
            if e.get("harmonic") is not None and not shared_harmonic:
                ax.plot(e["harmonic"]["q"] / e["q_th"], e["harmonic"][key] / scale[key],
                        color=color, **HARMONIC_STYLE, label=f"harmonic, {e['label']}")
            if e.get("rg") is not None:   # narrower for later runs: coinciding curves
                ax.plot(e["rg"]["q"] / e["q_th"], e["rg"][key] / scale[key], color=color,
                        ls=RG_STYLE["ls"], lw=max(0.8, 2.6 - 0.6 * i),
                        label=f"RG, {e['label']}")   # stay visible as nested stripes
            _draw_fit(ax, e, key, scale[key], color)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(r"$q/q_{th}$ (along $(q, 0)$)")
        ax.set_ylabel(ylabel)
        ax.axvline(1.0, color="0.6", lw=0.6, ls=":")
        ax.legend(handles=ax.get_legend_handles_labels()[0] + _style_handles(),
                  fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    if title:
        fig.suptitle(title, fontsize=9)
    return fig


def _draw_fit(ax, e, key, scale, color):
    """The fitted power law across its window (dash-dot) and the window (shaded)."""
    fit = e.get("fit")
    if not fit:
        return
    lo, hi = fit["window"]
    ax.axvspan(lo / e["q_th"], hi / e["q_th"], color=color, alpha=0.08, lw=0)
    q = np.geomspace(lo, hi, 100)
    curve = fitted_curves(fit, e["moduli"], e["area"], q).get(key)
    name, symbol = FIT_OF_PANEL[key]
    value = fit.get(name, {})
    if curve is None or not np.isfinite(value.get("value", np.nan)):
        return
    y = curve / scale
    # C_u1u2 is drawn as a magnitude; C_ff and C_u1u1 are positive, and a fitted model
    # that is not (a negative fitted tension puts a pole into 1/C_ff) is not drawn there
    y = np.abs(y) if key == "u1u2" else np.where(y > 0, y, np.nan)
    bound = " (at its bound)" if fit.get("fits", {}).get(key, {}).get("at_bound") else ""
    ax.plot(q / e["q_th"], y, color=color, **FIT_STYLE,
            label=(f"fit, {e['label']}: ${symbol}$ = {value['value']:.3g} "
                   f"$\\pm$ {value['error']:.2g}{bound}"))


def _style_handles():
    """Legend keys for what the line styles and the shading mean."""
    return [Line2D([], [], color="0.4", **HARMONIC_STYLE, label="harmonic theory"),
            Line2D([], [], color="0.4", **RG_STYLE, label="RG prediction"),
            Line2D([], [], color="0.4", **FIT_STYLE, label="fitted power law (oddmem fit)"),
            Patch(color="0.4", alpha=0.15, label="fit window"),
            Patch(color="0.4", alpha=0.35, label="measured $\\pm$ 1 s.e.")]


def rg_flow_figure(flows, out_path, floor=1e-10):
    """Running moduli X^R / X^o and the running stress |sigma^R| / mu^o against L / l_th
    (SI theory figure). flows: list of (label, Flow, l_th). The stress is tuned to vanish
    at the far end of the flow, so there it falls to rounding error: values below
    `floor` times its largest value are numerical zeros and are not drawn."""
    keys = (("kappa", r"$\kappa^R/\kappa$"), ("mu", r"$\mu^R/\mu$"),
            ("lam", r"$|\lambda^R/\lambda|$"), ("K_odd", r"$K^R/K$"), ("A_odd", r"$A^R/A$"))
    names = {k: i for i, k in enumerate(("lam", "mu", "K_odd", "A_odd", "sigma", "L", "D_f"))}
    fig, axes = plt.subplots(1, len(flows), figsize=(5 * len(flows), 3.8),
                             constrained_layout=True, squeeze=False)
    for ax, (label, flow, l_th) in zip(axes[0], flows):
        L = 2 * np.pi / (flow.Lambda0 * np.exp(-flow.s)) / l_th
        y0 = flow.y[:, 0]
        lows = []
        for key, lab in keys:
            if key == "kappa":
                ratio = flow.y[names["D_f"]] / y0[names["D_f"]]
            else:
                if y0[names[key]] == 0:
                    continue
                ratio = flow.y[names[key]] / y0[names[key]]
            ax.plot(L, np.abs(ratio), label=lab)
            lows.append(np.abs(ratio).min())
        sig = flow.y[names["sigma"]] / flow.moduli.mu
        real = np.abs(sig) > floor * np.abs(sig).max()
        for sign, style, lab in ((1, ":", r"$\sigma^R/\mu > 0$"),
                                 (-1, "-.", r"$-\sigma^R/\mu$ ($\sigma^R < 0$)")):
            part = np.where(real & (sign * sig > 0), sign * sig, np.nan)
            if np.any(np.isfinite(part)):
                ax.plot(L, part, style, color="k", label=lab)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(bottom=min(1e-4, 0.3 * min(lows)))
        ax.set_xlabel(r"$L/\ell_{th}$")
        ax.set_ylabel(r"running modulus / microscopic value; $|\sigma^R|/\mu$")
        ax.set_title(f"{label}: $\\sigma_0$ = {flow.moduli.sigma0:.3g}", fontsize=9)
        ax.legend(fontsize=7)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path
