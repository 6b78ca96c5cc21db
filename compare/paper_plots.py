"""Paper Figs. 2-3 from pooled data sets (compare.paper): three panels, C_ff, C_u1u1 and
|C_u1u2| in the captions' units against q/q_th, log axes.

Styles: colour = kappa/kT (one colour per value, viridis over log10 kappa/kT); marker
shape and RG line style = moduli set; filled markers = mesh, open markers = spectral;
the shaded band is +-1 standard error of the pooled seeds; coloured lines = the RG
prediction (compare.rg, stress tuned to zero at the box); black dashed = harmonic (the
same curve for every data set in these units). C_u1u2 is drawn as |value|; a point of
the opposite sign to the harmonic one is marked with a cross; the C_u1u2 panel shows
error bars (whether a sign flip is noise).

Compensated style (`style="compensated"`, compare.plots): C_ff x^4 and C_uu x^2 in the
same units against x = q / q_th, the harmonic line flat, error bars on every panel, and
per method the master fit of `oddmem paper table` (compare.fit.fit_master): its window
shaded, its fitted exponent's slope (dash-dot) and the predicted asymptotic exponent's
slope (dotted), both through the method's points in the window (geometric means); for
the mesh data sets the lattice-corrected harmonic line (compare.lattice.lattice_harmonic)
in the data set's colour.
"""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from . import measure, paper  # noqa: E402
from .fit import fit_master  # noqa: E402
from .lattice import lattice_harmonic  # noqa: E402
from .loader import run_box  # noqa: E402
from .plots import (COMPENSATED_PANELS, FIT_OF_PANEL, FIT_STYLE, LATTICE_STYLE,  # noqa: E402
                    PREDICTED_STYLE, compensated_slope, compensation, error_bars,
                    limits_from_lines)
from .theory import thermal  # noqa: E402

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
METHOD_SHADE = {"mesh": "tab:red", "spectral": "tab:blue"}   # fit windows and slopes


def _colour(kappa_over_kT, lo, hi):
    t = 0.5 if hi == lo else (math.log10(kappa_over_kT) - lo) / (hi - lo)
    return plt.get_cmap("viridis")(0.05 + 0.75 * t)


def _draw(ax, x, y, se, colour, marker, filled, bars):
    a = np.abs(y)
    ax.plot(x, a, marker, ms=3.5, color=colour, mfc=colour if filled else "none", lw=0)
    flipped = y < 0
    if np.any(flipped):
        ax.plot(x[flipped], a[flipped], "x", ms=4, color=colour, lw=0)
    if bars:
        error_bars(ax, x, a, se, colour)
    else:
        ax.fill_between(x, np.where(a - se > 0, a - se, np.nan), a + se, color=colour,
                        alpha=0.18, lw=0)


def method_fits(datasets, n_boot=None):
    """{method: compare.fit.fit_master of its runs} (the exponent table's fits); a
    method without points in the default window is left out."""
    out = {}
    for method in sorted({d.method for d in datasets}):
        runs = [r for d in datasets if d.method == method for r in d.runs]
        try:
            out[method] = fit_master(runs, tension="auto",
                                     **({} if n_boot is None else {"n_boot": n_boot}))
        except ValueError:   # no run has points in the window
            pass
    return out


def figure(datasets, figure_name, out_path, title=None, style="raw", n_boot=None):
    """Draw Fig. 2 ('fig2') or Fig. 3 ('fig3') of `datasets` (compare.paper.DataSet) into
    out_path, raw or compensated (module docstring; the compensated style fits the
    master curves, n_boot bootstrap replicates). Returns the number of data sets drawn."""
    fits = method_fits(datasets, n_boot) if style == "compensated" else None
    fig = figure_axes(datasets, figure_name, title, style, fits)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return len(datasets)


def figure_axes(datasets, figure_name, title=None, style="raw", fits=None):
    """The figure of `figure`, not saved. fits: {method: fit_master result} drawn in the
    compensated style (its window, fitted and predicted slopes)."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 6.6), constrained_layout=True)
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
    lattice = ({d.key: lattice_curve(d) for d in datasets if d.method == "mesh"}
               if style == "compensated" else {})
    panels = PANELS[figure_name] if style == "raw" else COMPENSATED_PANELS
    for ax, (key, ylabel) in zip(axes, panels):
        w = lambda x, key=key: compensation(key, x, style)   # noqa: E731
        bars = style == "compensated" or key == "u1u2"
        for k, (x_d, rg_curves) in theory.items():
            if rg_curves is not None:
                ax.plot(x_d, np.abs(rg_curves[key]) * w(x_d),
                        ls=RG_LINES[sets.index(k[1:]) % len(RG_LINES)],
                        lw=1.1, color=_colour(k[0], lo, hi))
        ax.plot(xs, np.abs(harmonic[key]) * w(xs), "k--", lw=1.0, zorder=5)
        for k, (x_l, y_l) in lattice.items():
            ax.plot(x_l, np.abs(y_l[key]) * w(x_l), color=_colour(k[0], lo, hi),
                    **LATTICE_STYLE)
        for d, c in zip(datasets, curves):
            _draw(ax, c.x, c.y[key] * w(c.x), c.se[key] * w(c.x),
                  _colour(d.kappa_over_kT, lo, hi),
                  MARKERS[sets.index(paper.moduli_set(d.moduli)) % len(MARKERS)],
                  METHOD_FILL.get(d.method, True), bars)
        ax.set_xscale("log")
        ax.set_yscale("log")
        if bars:
            limits_from_lines(ax)
        for method, fit in (fits or {}).items():
            _draw_master_fit(ax, key, fit, method, datasets, curves, figure_name)
        ax.axvline(1.0, color="0.6", lw=0.6, ls=":")
        ax.set_xlabel(r"$x = q/q_{th}$ (along $(q, 0)$)" if style == "compensated"
                      else r"$q/q_{th}$ (along $(q, 0)$)")
        ax.set_ylabel(ylabel)
    handles = _legend(datasets, sets, lo, hi, style, fits)
    fig.legend(handles=handles, fontsize=8, loc="outside lower center",
               ncol=min(len(handles), 4))
    heading = ([title] if title else []) + [box_text(datasets)]
    fig.suptitle("\n".join(heading), fontsize=9)
    return fig


def lattice_curve(ds):
    """(x, {ff, u1u1, u1u2}) of a mesh data set's lattice-corrected harmonic line, at
    its first run's axis modes, in the captions' units."""
    run = ds.runs[0]
    q_th = thermal(ds.moduli)["q_th"]
    sp = measure.axis_spectrum(run)
    unit = paper.caption_units(ds.moduli, paper.box_area(run), q_th)
    lat = lattice_harmonic(run, sp.q)
    return sp.q / q_th, {k: lat[k] / unit[k] for k in unit if unit[k] != 0}


def _draw_master_fit(ax, key, fit, method, datasets, curves, figure_name):
    """One method's master fit on a compensated panel: the window (shaded), the fitted
    exponent's slope (dash-dot) and the predicted one's (dotted) through the geometric
    mean of the method's points in the window."""
    x_lo, x_hi = fit["window"]
    colour = METHOD_SHADE.get(method, "0.4")
    ax.axvspan(x_lo, x_hi, color=colour, alpha=0.07, lw=0)
    name, _ = FIT_OF_PANEL[key]
    pts = [(c.x, np.abs(c.y[key]) * compensation(key, c.x, "compensated"))
           for d, c in zip(datasets, curves) if d.method == method and key in c.y]
    x = np.concatenate([p[0] for p in pts]) if pts else np.empty(0)
    y = np.concatenate([p[1] for p in pts]) if pts else np.empty(0)
    inside = (x >= x_lo * (1 - 1e-9)) & (x <= x_hi * (1 + 1e-9)) & (y > 0)
    value = fit.get(name, {}).get("value", float("nan"))
    if not inside.any() or not math.isfinite(value):
        return
    x_m, y_m = np.exp(np.mean(np.log(x[inside]))), np.exp(np.mean(np.log(y[inside])))
    xl = np.geomspace(x_lo, x_hi, 20)
    for exponent, style in ((value, FIT_STYLE), (paper.rg_values(figure_name)[name],
                                                 PREDICTED_STYLE)):
        if exponent is not None:
            ax.plot(xl, y_m * (xl / x_m) ** compensated_slope(key, exponent),
                    color=colour, **style)


def box_text(datasets):
    """The boxes of the data sets, per method: L_x x L_y and L / l_th."""
    parts = []
    for method in sorted({d.method for d in datasets}):
        boxes = sorted({tuple(round(v, 4) for v in run_box(r))
                        for d in datasets if d.method == method for r in d.runs})
        ratios = [math.sqrt(paper.box_area(r)) / thermal(d.moduli)["l_th"]
                  for d in datasets if d.method == method for r in d.runs]
        span = (f"{min(ratios):.3g}" if f"{min(ratios):.3g}" == f"{max(ratios):.3g}"
                else f"{min(ratios):.3g}-{max(ratios):.3g}")
        parts.append(f"{method}: box " + ", ".join(f"{a:.4g} x {b:.4g}" for a, b in boxes)
                     + f" (L/l_th = {span})")
    return "; ".join(parts)


def _legend(datasets, sets, lo, hi, style="raw", fits=None):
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
    if style == "compensated":
        if any(d.method == "mesh" for d in datasets):
            handles.append(Line2D([], [], color="0.3", **LATTICE_STYLE,
                                  label="mesh: lattice-corrected harmonic"))
        for method, fit in (fits or {}).items():
            colour = METHOD_SHADE.get(method, "0.4")
            values = ", ".join(f"${sym}$ = {fit[name]['value']:.3g} $\\pm$ "
                               f"{fit[name]['error']:.2g}"
                               for name, sym in FIT_OF_PANEL.values()
                               if math.isfinite(fit.get(name, {}).get("value", math.nan)))
            values = values or f"no exponent ({fit['n_points']} point(s) in the window)"
            handles.append(Line2D([], [], color=colour, **FIT_STYLE,
                                  label=f"{method} master fit (window shaded): {values}"))
        handles.append(Line2D([], [], color="0.3", **PREDICTED_STYLE,
                              label="slope of the predicted asymptotic exponent"))
    return handles
