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
the opposite one, with its error bars.

Compensated style (`style="compensated"`): every spectrum is multiplied by the power of
x = q / q_th that makes its harmonic line flat, C_ff x^4 and C_uu x^2 in the same units,
so that a factor of 2 fills the panel instead of the bottom of 15 decades: below q_th
C_ff x^4 ~ x^eta, C_u1u1 x^2 ~ x^-eta_u and |C_u1u2| x^2 ~ x^(2 - theta)
(`compensated_slope`). Every panel then shows error bars, the fit window (shaded), the
fitted curve and the slope of the predicted asymptotic exponent (dotted, through the
fitted curve at the window's centre) and, for a mesh run, its lattice-corrected harmonic
line (compare.lattice.lattice_harmonic, drawn as a thin line in the run's colour).
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from .fit import fitted_curves as fit_curves  # noqa: E402
from .theory import inplane_qcut  # noqa: E402

STYLES = ("raw", "compensated")
PANELS = (("ff", r"$C_{ff}\,A\kappa q_{th}^4/k_BT$"),
          ("u1u1", r"$C_{u_1u_1}/H_{u_1u_1}(q_{th})$"),
          ("u1u2", r"$|C_{u_1u_2}|/|H_{u_1u_2}(q_{th})|$"))
COMPENSATED_PANELS = (("ff", r"$C_{ff}\,x^4\,A\kappa q_{th}^4/k_BT$"),
                      ("u1u1", r"$C_{u_1u_1}\,x^2/H_{u_1u_1}(q_{th})$"),
                      ("u1u2", r"$|C_{u_1u_2}|\,x^2/|H_{u_1u_2}(q_{th})|$"))
# the power of x = q / q_th that makes each panel's harmonic line flat
COMPENSATION = {"ff": 4, "u1u1": 2, "u1u2": 2}
# fitted quantity of each panel: (key of the fit result, its symbol)
FIT_OF_PANEL = {"ff": ("eta", r"\eta"), "u1u1": ("eta_u", r"\eta_u"),
                "u1u2": ("u1u2", r"\theta")}
HARMONIC_STYLE = dict(ls="--", lw=1.0)
RG_STYLE = dict(ls="-", lw=1.2)
FIT_STYLE = dict(ls="-.", lw=2.0)
PREDICTED_STYLE = dict(ls=":", lw=1.6)
LATTICE_STYLE = dict(ls=(0, (6, 2)), lw=0.9)


def compensation(key, x, style):
    """The factor x^COMPENSATION[key] of the compensated style (1 for raw)."""
    return np.asarray(x, float) ** COMPENSATION[key] if style == "compensated" else 1.0


def compensated_slope(key, exponent):
    """Log-log slope below q_th of a compensated panel whose spectrum follows the
    exponent: C_ff ~ q^-(4 - eta) gives C_ff x^4 ~ x^eta, C_u1u1 ~ q^-(2 + eta_u) gives
    x^-eta_u, |C_u1u2| ~ q^-theta gives x^(2 - theta)."""
    return {"ff": exponent, "u1u1": -exponent, "u1u2": 2.0 - exponent}[key]


def parameter_text(e):
    """One line stating an entry's run parameters: kappa/kT, lam, mu, K_odd, A_odd, box
    (L_x x L_y), method."""
    m, box = e["moduli"], e["box"]
    return (f"{e.get('file', e['label'])}: $\\kappa/k_BT$ = {m.kappa / m.kT:.4g}, "
            f"$\\lambda$ = {m.lam:.4g}, $\\mu$ = {m.mu:.4g}, $K_{{odd}}$ = {m.K_odd:.4g}, "
            f"$A_{{odd}}$ = {m.A_odd:.4g}, box {box[0]:.4g} x {box[1]:.4g}, {e['method']}")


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


def draw_points(ax, x, y, se, color, label, bars):
    """Measured points with their errors (bars: error bars, else a band); values < 0
    shown as |y| with open markers. An error bar that would reach zero stops at the
    panel's bottom (the point is consistent with zero)."""
    pos, neg = y > 0, y < 0
    ax.plot(x[pos], y[pos], "o", ms=3, color=color, label=label)
    if np.any(neg):
        ax.plot(x[neg], -y[neg], "o", ms=3.5, mfc="none", color=color,
                label=f"{label}: opposite sign, |value|")
    a = np.abs(y)
    if bars:
        error_bars(ax, x, a, se, color)
    else:
        ax.fill_between(x, np.where(a - se > 0, a - se, np.nan), a + se, color=color,
                        alpha=0.25, lw=0)


def error_bars(ax, x, a, se, color):
    """+-se bars on the magnitudes a (log axes): a bar that would reach zero (a point
    consistent with zero) leaves through the panel's bottom (`limits_from_lines`)."""
    ax.errorbar(x, a, yerr=[np.minimum(se, a * (1 - 1e-9)), se], fmt="none",
                ecolor=color, elinewidth=0.8, alpha=0.7)


def spectra_figure(entries, out_path, title=None, style="raw"):
    """entries: list of dicts {label, spectrum, moduli, area, q_th, harmonic, rg, fit}
    (optional: lattice, the mesh's lattice-corrected harmonic curves; file, box (L_x,
    L_y) and method, stated in the title by `parameter_text`) where harmonic/rg/lattice are dicts of curves {q, ff,
    u1u1, u1u2} (any may be None) and fit is `fit_exponents`'s result (optional). style:
    "raw" or "compensated" (module docstring). Returns the Figure's path; the figure is
    closed after saving (`spectra_axes` builds it without saving, for inspection)."""
    fig = spectra_axes(entries, title, style)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path


def spectra_axes(entries, title=None, style="raw"):
    """The figure of `spectra_figure`, not saved: one panel per observable."""
    if style not in STYLES:
        raise ValueError(f"style must be one of {STYLES} (got {style!r})")
    has_odd = any(e["moduli"].K_odd != 0 or e["moduli"].A_odd != 0 for e in entries)
    panels = PANELS if style == "raw" else COMPENSATED_PANELS
    panels = panels if has_odd else panels[:2]
    legend_rows = 4 + 7 * len(entries)   # one column: run labels name their files
    text = [parameter_text(e) for e in entries if "box" in e]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels),
                                                      3.8 + 0.1 * legend_rows
                                                      + 0.16 * len(text)),
                             constrained_layout=True)
    scales = [harmonic_scale(e["moduli"], e["area"], e["q_th"]) for e in entries]
    for ax, (key, ylabel) in zip(axes, panels):
        bars = style == "compensated" or key == "u1u2"
        harm = [(e["harmonic"]["q"] / e["q_th"],
                 e["harmonic"][key] / s[key]
                 * compensation(key, e["harmonic"]["q"] / e["q_th"], style))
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
            w = compensation(key, x, style)
            draw_points(ax, x, w * sp.mean[key] / scale[key],
                        w * sp.se[key] / abs(scale[key]), color, e["label"], bars)
            for name, curve, kw in (("harmonic", None if shared_harmonic else
                                     e.get("harmonic"), HARMONIC_STYLE),
                                    ("lattice-corrected harmonic", e.get("lattice"),
                                     LATTICE_STYLE)):
                if curve is not None:
                    xc = curve["q"] / e["q_th"]
                    ax.plot(xc, np.abs(curve[key] / scale[key]) * compensation(key, xc, style),
                            color=color, **kw, label=f"{name}, {e['label']}")
            if e.get("rg") is not None:   # narrower for later runs: coinciding curves
                xr = e["rg"]["q"] / e["q_th"]
                ax.plot(xr, e["rg"][key] / scale[key] * compensation(key, xr, style),
                        color=color, ls=RG_STYLE["ls"], lw=max(0.8, 2.6 - 0.6 * i),
                        label=f"RG, {e['label']}")   # stay visible as nested stripes
            _draw_fit(ax, e, key, scale[key], color, style)
        ax.set_xscale("log")
        ax.set_yscale("log")
        if bars:
            limits_from_lines(ax)
        ax.set_xlabel(r"$x = q/q_{th}$ (along $(q, 0)$)" if style == "compensated"
                      else r"$q/q_{th}$ (along $(q, 0)$)")
        ax.set_ylabel(ylabel)
        ax.axvline(1.0, color="0.6", lw=0.6, ls=":")
        ax.legend(handles=ax.get_legend_handles_labels()[0] + _style_handles(style, bars),
                  fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=1)
    heading = ([title] if title else []) + text
    if heading:
        fig.suptitle("\n".join(heading), fontsize=8)
    return fig


def _draw_fit(ax, e, key, scale, color, style="raw"):
    """The fitted curve across its window (dash-dot), the window (shaded) and, in the
    compensated style, the predicted asymptotic slope through the fitted curve at the
    window's centre (dotted)."""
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
    x = q / e["q_th"]
    y = curve / scale * compensation(key, x, style)
    # C_u1u2 is drawn as a magnitude; C_ff and C_u1u1 are positive, and a fitted model
    # that is not (a negative fitted tension puts a pole into 1/C_ff) is not drawn there
    y = np.abs(y) if key == "u1u2" else np.where(y > 0, y, np.nan)
    bound = " (at its bound)" if fit.get("fits", {}).get(key, {}).get("at_bound") else ""
    ax.plot(x, y, color=color, **FIT_STYLE,
            label=(f"fit, {e['label']}: ${symbol}$ = {value['value']:.3g} "
                   f"$\\pm$ {value['error']:.2g}{bound}"))
    predicted = fit.get("predicted", {}).get(name)
    mid = len(x) // 2
    if style == "compensated" and predicted is not None and np.isfinite(y[mid]):
        ax.plot(x, y[mid] * (x / x[mid]) ** compensated_slope(key, predicted),
                color=color, **PREDICTED_STYLE,
                label=f"predicted slope, {e['label']}: ${symbol}$ = {predicted:.3g}")


def _style_handles(style="raw", bars=False):
    """Legend keys for what the fit lines, the shading and the errors mean (the harmonic
    and RG lines carry their own labels: a key for them would list each curve twice)."""
    handles = [Line2D([], [], color="0.4", **FIT_STYLE, label="fitted power law (oddmem fit)"),
               Patch(color="0.4", alpha=0.15, label="fit window")]
    if style == "compensated":
        handles.append(Line2D([], [], color="0.4", **PREDICTED_STYLE,
                              label="slope of the predicted asymptotic exponent"))
    if bars:
        handles.append(Line2D([], [], color="0.4", marker="|", ls="none", ms=8,
                              label="measured $\\pm$ 1 s.e. (bars)"))
    else:
        handles.append(Patch(color="0.4", alpha=0.35, label="measured $\\pm$ 1 s.e."))
    return handles


def limits_from_lines(ax, pad=1.6):
    """y limits (log axis) spanning the panel's points and curves, not its error bars:
    a bar that reaches zero (a point consistent with zero) leaves through the bottom."""
    ys = [np.asarray(ln.get_ydata(), float) for ln in ax.get_lines()]
    ys = np.concatenate([y[np.isfinite(y) & (y > 0)] for y in ys]) if ys else ys
    if len(ys):
        ax.set_ylim(ys.min() / pad, ys.max() * pad)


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
