"""`oddmem plot` draws what `oddmem fit` measured: the fitted power law of every fitted
observable across its window, the window shaded, labelled axes and legends, and C_u1u2
of either sign (with error bars). The compensated style (C_ff x^4, C_uu x^2 against
q / q_th) of `oddmem plot` and `oddmem paper fig2|fig3`: its data, error bars, fit
window, fitted and predicted slopes, the mesh's lattice-corrected harmonic line, legends
naming the files and a title stating the parameters. The figure's artists are
inspected, not only the PNG.
Deterministic (synthetic run, fixed seed): no false alarms."""
from __future__ import annotations

import argparse
import copy

import numpy as np
import pytest

from compare import commands, measure, paper, paper_plots, plots
from compare import synthetic as sy
from compare.lattice import LatticeSymbols
from compare.loader import load_run
from compare.theory import Moduli, harmonic_curves, inplane_qcut, thermal
from oddmem.cli import build_parser

matplotlib = pytest.importorskip("matplotlib")
from matplotlib.collections import LineCollection  # noqa: E402


@pytest.fixture(scope="module")
def kodd_run(tmp_path_factory):
    """A synthetic K_odd run (C_u1u2 < 0, the sign the old plot dropped)."""
    path = tmp_path_factory.mktemp("plot") / "kodd.h5"
    m = Moduli(20.0, 20.0, 1.0, 2.0, 0.0)
    ff, frame = sy.crossover_spectra(m, 32.0 ** 2, q_c=1.0, eta=0.8, eta_u=0.4, theta=2.0)
    sy.write_synthetic_run(path, sy.scene_text(K_odd=2.0, n=32), ff, frame, n_blocks=16,
                           block_samples=10, seed=3)
    return path


@pytest.fixture(scope="module")
def sign_change_run(tmp_path_factory):
    """K_odd spectra whose C_u1u2 has the opposite sign below q = 0.6 (so the scaled
    values are negative there, many standard errors from zero)."""
    path = tmp_path_factory.mktemp("plot") / "sign.h5"
    m = Moduli(20.0, 20.0, 1.0, 2.0, 0.0)
    ff, frame = sy.crossover_spectra(m, 32.0 ** 2, q_c=1.0, eta=0.8, eta_u=0.4, theta=2.0)

    def flipped(q):
        ll, lt, tt = frame(q)
        return ll, np.where(q < 0.6, -lt, lt), tt
    sy.write_synthetic_run(path, sy.scene_text(K_odd=2.0, n=32), ff, flipped, n_blocks=16,
                           block_samples=10, seed=4)
    return path


@pytest.fixture(scope="module")
def kodd_entry(kodd_run):
    """`oddmem plot`'s entry for the K_odd run (spectrum, theory curves, fit)."""
    return commands.plot_entry(kodd_run)


def _fit_lines(ax):
    return [ln for ln in ax.get_lines()
            if ln.get_linestyle() == "-." and ln.get_label().startswith("fit,")]


def _assert_each_curve_once_in_the_legend(fig):
    """No legend lists an entry twice, nor the harmonic or RG curve under a second name
    (it once showed "harmonic" and the key "harmonic theory" for one curve)."""
    for ax in fig.axes:
        texts = [t.get_text() for t in ax.get_legend().get_texts()]
        drawn = [ln.get_label() for ln in ax.get_lines()]
        # an entry repeats only as often as lines with that label were drawn (the test
        # below draws one run twice)
        assert all(texts.count(t) <= max(1, drawn.count(t)) for t in texts), texts
        for kind in ("harmonic", "RG"):
            assert (sum(t.startswith(kind) for t in texts)
                    == sum(t.startswith(kind) for t in drawn)), (kind, texts)


def test_plot_draws_fitted_power_laws_over_the_fit_window(kodd_entry):
    entry = kodd_entry
    fit = entry["fit"]
    lo, hi = fit["window"]
    fig = plots.spectra_axes([entry])
    axes = fig.axes
    assert len(axes) == 3                       # ff, u1u1, u1u2 (odd moduli)
    for ax, key in zip(axes, ("ff", "u1u1", "u1u2")):
        lines = _fit_lines(ax)
        assert len(lines) == 1, key
        x, y = (np.asarray(v) for v in lines[0].get_data())
        # drawn across exactly the fit window, in units of q_th
        assert x.min() == pytest.approx(lo / entry["q_th"], rel=1e-9)
        assert x.max() == pytest.approx(hi / entry["q_th"], rel=1e-9)
        assert np.all(np.isfinite(y)) and np.all(y > 0)
        # the line is the fitted model, in the panel's units
        name = plots.FIT_OF_PANEL[key][0]
        assert f"{fit[name]['value']:.3g}" in lines[0].get_label()
        scale = plots.harmonic_scale(entry["moduli"], entry["area"], entry["q_th"])[key]
        model = plots.fitted_curves(fit, entry["moduli"], entry["area"],
                                    x * entry["q_th"])[key]
        np.testing.assert_allclose(y, model / scale if key != "u1u2" else
                                   np.abs(model / scale), rtol=1e-12)
        # the window is shaded: a vertical span from lo to hi
        spans = [p for p in ax.patches if hasattr(p, "get_width")
                 and np.allclose([p.get_x(), p.get_x() + p.get_width()],
                                 [lo / entry["q_th"], hi / entry["q_th"]])]
        assert spans, key
        assert ax.get_xlabel() and ax.get_ylabel()
        assert ax.get_legend() is not None
        texts = [t.get_text() for t in ax.get_legend().get_texts()]
        assert "fit window" in texts and "fitted power law (oddmem fit)" in texts
        assert sum(t.startswith("harmonic") for t in texts) == 1, texts
    _assert_each_curve_once_in_the_legend(fig)
    matplotlib.pyplot.close(fig)


def test_fitted_curve_is_not_drawn_where_the_model_is_unphysical(kodd_entry):
    """A negative fitted tension puts a pole into 1/C_ff: the line stops there instead
    of drawing |model| through it."""
    entry = copy.deepcopy(kodd_entry)
    ff = entry["fit"]["fits"]["ff"]
    log_c, eta = ff["params"][:2]
    q_m = np.sqrt(np.prod(entry["fit"]["window"]))     # the pole: mid-window
    ff["params"] = [log_c, eta,
                    -(entry["moduli"].kappa * q_m ** 2 + np.exp(log_c) * q_m ** (2 - eta))]
    fig = plots.spectra_axes([entry])
    (line,) = _fit_lines(fig.axes[0])
    x, y = (np.asarray(v, float) for v in line.get_data())
    model = plots.fitted_curves(entry["fit"], entry["moduli"], entry["area"],
                                x * entry["q_th"])["ff"]
    assert np.any(model <= 0) and np.any(model > 0)
    assert np.all(np.isnan(y[model <= 0])) and np.all(y[model > 0] > 0)
    matplotlib.pyplot.close(fig)


def test_negative_u1u2_is_drawn_as_magnitude_with_open_markers(sign_change_run):
    entry = commands.plot_entry(sign_change_run)
    sp = entry["spectrum"]
    scale = plots.harmonic_scale(entry["moduli"], entry["area"], entry["q_th"])["u1u2"]
    y = sp.mean["u1u2"] / scale
    assert np.count_nonzero(y < 0) >= 3 and np.count_nonzero(y > 0) >= 3
    fig = plots.spectra_axes([entry])
    ax = fig.axes[2]
    dots = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    filled = [ln for ln in dots if ln.get_markerfacecolor() != "none"]
    open_ = [ln for ln in dots if ln.get_markerfacecolor() == "none"]
    assert len(filled) == len(open_) == 1       # no point of either sign is dropped
    np.testing.assert_allclose(open_[0].get_ydata(), -y[y < 0])
    np.testing.assert_allclose(filled[0].get_ydata(), y[y > 0])
    assert "opposite sign" in open_[0].get_label()
    assert ax.get_yscale() == "log"
    matplotlib.pyplot.close(fig)


def test_shared_harmonic_line_once_and_rg_lines_in_each_runs_colour(kodd_entry, kodd_run,
                                                                   tmp_path):
    fig = plots.spectra_axes([kodd_entry, kodd_entry])
    ax = fig.axes[0]
    harmonic = [ln for ln in ax.get_lines() if ln.get_label().startswith("harmonic")]
    assert len(harmonic) == 1 and harmonic[0].get_color() == "k"
    _assert_each_curve_once_in_the_legend(fig)
    rg = [ln for ln in ax.get_lines() if ln.get_label().startswith("RG,")]
    assert len({ln.get_color() for ln in rg}) == len(rg) == 2
    matplotlib.pyplot.close(fig)
    out = tmp_path / "p.png"
    assert commands.plot(argparse.Namespace(files=[str(kodd_run)], output=str(out))) == 0
    assert out.stat().st_size > 10000


# ------------------------------------------------------------- compensated style --
@pytest.fixture(scope="module")
def mesh_run(tmp_path_factory):
    """A synthetic K_odd mesh run (16 x 16 triangular lattice) of the K_odd moduli."""
    path = tmp_path_factory.mktemp("plot") / "kodd_mesh.h5"
    m = Moduli(20.0, 20.0, 1.0, 2.0, 0.0)
    ff, frame = sy.crossover_spectra(m, 16 * 16 * sy.ROW_HEIGHT, q_c=1.0, eta=0.8,
                                     eta_u=0.4, theta=2.0)
    sy.write_synthetic_run(path, sy.scene_text(K_odd=2.0, n=16, method="mesh"), ff, frame,
                           n_blocks=16, block_samples=10, seed=5)
    return path


@pytest.fixture(scope="module")
def compensated_entries(kodd_run, mesh_run):
    return [commands.plot_entry(p, "compensated") for p in (kodd_run, mesh_run)]


def _units(run):
    """(x = q / q_th, the harmonic values at q_th per observable) of a run file, from
    the run and the closed-form theory (not from compare.plots)."""
    m = run.moduli
    q_th = thermal(m)["q_th"]
    cut = inplane_qcut(q_th, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L, run.area)
    return q_th, {"ff": m.kT / (run.area * m.kappa * q_th ** 4),
                  "u1u1": float(cut["u1u1"]), "u1u2": float(cut["u1u2"])}


def _points(ax, label):
    """The measured markers of one run (filled, then open: opposite sign), as (x, y)."""
    lines = [ln for ln in ax.get_lines() if ln.get_marker() == "o"
             and ln.get_label() in (label, f"{label}: opposite sign, |value|")]
    x = np.concatenate([ln.get_xdata() for ln in lines])
    y = np.concatenate([ln.get_ydata() for ln in lines])
    order = np.argsort(x)
    return x[order], y[order]


def _bars(ax):
    """(x, lower, upper) of every error bar of a panel (errorbar's LineCollections)."""
    segs = [s for c in ax.collections if isinstance(c, LineCollection)
            for s in c.get_segments()]
    return (np.array([s[0, 0] for s in segs]), np.array([s[0, 1] for s in segs]),
            np.array([s[1, 1] for s in segs]))


def test_compensated_panels_are_the_spectra_times_x4_and_x2_in_harmonic_units(
        kodd_run, compensated_entries):
    run = load_run(kodd_run, purpose="test", box="actual")
    sp = measure.axis_spectrum(run)
    q_th, unit = _units(run)
    x = sp.q / q_th
    fig = plots.spectra_axes(compensated_entries[:1], style="compensated")
    for ax, (key, power) in zip(fig.axes, (("ff", 4), ("u1u1", 2), ("u1u2", 2))):
        want = np.abs(sp.mean[key] * x ** power / unit[key])
        got_x, got_y = _points(ax, compensated_entries[0]["label"])
        np.testing.assert_allclose(got_x, x, rtol=1e-12)
        np.testing.assert_allclose(got_y, want, rtol=1e-10)
        # the harmonic line is flat at 1 in these units (no tension)
        (harmonic,) = [ln for ln in ax.get_lines() if ln.get_label() == "harmonic"]
        np.testing.assert_allclose(harmonic.get_ydata(), 1.0, rtol=1e-10)
        # error bars: +-se x^power around every point
        bx, lower, upper = _bars(ax)
        order = np.argsort(bx)
        np.testing.assert_allclose(bx[order], x, rtol=1e-12)
        np.testing.assert_allclose(upper[order] - want,
                                   sp.se[key] * x ** power / abs(unit[key]), rtol=1e-10)
        assert ax.get_yscale() == ax.get_xscale() == "log"
        assert "x^" in ax.get_ylabel()
    matplotlib.pyplot.close(fig)


def test_raw_u1u2_panel_has_error_bars(kodd_entry):
    fig = plots.spectra_axes([kodd_entry])
    sp = kodd_entry["spectrum"]
    bx, lower, upper = _bars(fig.axes[2])
    assert len(bx) == len(sp.q)
    assert len(_bars(fig.axes[0])[0]) == 0      # C_ff keeps its band
    matplotlib.pyplot.close(fig)


def test_legends_name_the_files_and_the_title_states_the_parameters(compensated_entries):
    fig = plots.spectra_axes(compensated_entries, style="compensated")
    for ax in fig.axes:
        texts = [t.get_text() for t in ax.get_legend().get_texts()]
        for stem in ("kodd", "kodd_mesh"):
            assert any(t.startswith(f"{stem} (") for t in texts), (stem, texts)
    title = fig._suptitle.get_text()
    for stem, method, box in (("kodd", "spectral", "box 32 x 32"),
                              ("kodd_mesh", "mesh", "box 16 x 13.86")):
        line = next(ln for ln in title.splitlines() if ln.startswith(f"{stem}:"))
        for part in (r"$\kappa/k_BT$ = 1,", r"$\lambda$ = 20,", r"$\mu$ = 20,",
                     "$K_{odd}$ = 2,", "$A_{odd}$ = 0,", box, method):
            assert part in line, (part, line)
    matplotlib.pyplot.close(fig)


def test_compensated_fit_window_fitted_curve_and_predicted_slope(compensated_entries):
    entry = compensated_entries[0]
    fit, q_th = entry["fit"], entry["q_th"]
    lo, hi = (v / q_th for v in fit["window"])
    fig = plots.spectra_axes([entry], style="compensated")
    for ax, (key, power) in zip(fig.axes, (("ff", 4), ("u1u1", 2), ("u1u2", 2))):
        spans = [p for p in ax.patches if hasattr(p, "get_width")
                 and np.allclose([p.get_x(), p.get_x() + p.get_width()], [lo, hi])]
        assert len(spans) == 1, key
        (line,) = _fit_lines(ax)
        x, y = (np.asarray(v, float) for v in line.get_data())
        model = plots.fitted_curves(fit, entry["moduli"], entry["area"], x * q_th)[key]
        _, unit = _units(load_run(fit["file"], purpose="test", box="actual"))
        np.testing.assert_allclose(y, np.abs(model * x ** power / unit[key]), rtol=1e-10)
        name, _ = plots.FIT_OF_PANEL[key]
        (pred,) = [ln for ln in ax.get_lines()
                   if ln.get_label().startswith("predicted slope,")]
        px, py = (np.asarray(v, float) for v in pred.get_data())
        exponent = fit["predicted"][name]
        slope = {"ff": exponent, "u1u1": -exponent, "u1u2": 2 - exponent}[key]
        np.testing.assert_allclose(np.diff(np.log(py)) / np.diff(np.log(px)), slope,
                                   atol=1e-9)
        assert px.min() == pytest.approx(lo) and px.max() == pytest.approx(hi)
        mid = len(px) // 2                       # through the fitted curve mid-window
        assert py[mid] == pytest.approx(y[mid], rel=1e-12)
        assert f"{exponent:.3g}" in pred.get_label()
    matplotlib.pyplot.close(fig)


def _lattice_harmonic_by_hand(run):
    """(x, {ff, u1u1}) of the mesh's harmonic times (1 + delta) in the captions' units,
    from compare.lattice's symbols at the run's axis modes (reference wave numbers)."""
    sp = measure.axis_spectrum(run)
    q_th, unit = _units(run)
    lat = LatticeSymbols(run.scene, run.moduli)
    delta = np.array([lat.frame(q * run.box_scale, 0.0) for q in sp.q])
    harm = harmonic_curves(sp.q, run.moduli, run.area)
    return sp.q / q_th, {"ff": harm["ff"] * (1 + delta[:, 0]) / unit["ff"],
                         "u1u1": harm["u1u1"] * (1 + delta[:, 1]) / unit["u1u1"]}


def test_mesh_lattice_line_is_the_harmonic_times_one_plus_delta(mesh_run,
                                                               compensated_entries):
    run = load_run(mesh_run, purpose="test", box="actual")
    x, want = _lattice_harmonic_by_hand(run)
    fig = plots.spectra_axes(compensated_entries, style="compensated")
    for ax, (key, power) in zip(fig.axes[:2], (("ff", 4), ("u1u1", 2))):
        lines = [ln for ln in ax.get_lines()
                 if ln.get_label().startswith("lattice-corrected harmonic")]
        assert [ln.get_label() for ln in lines] == [
            f"lattice-corrected harmonic, {compensated_entries[1]['label']}"]  # mesh only
        lx, ly = (np.asarray(v, float) for v in lines[0].get_data())
        np.testing.assert_allclose(lx, x, rtol=1e-12)
        np.testing.assert_allclose(ly, want[key] * x ** power, rtol=1e-10)
        assert np.ptp(want[key] * x ** power) > 1e-3    # the correction is visible
    matplotlib.pyplot.close(fig)


def test_plot_command_style_option(kodd_run, tmp_path):
    out = tmp_path / "c.png"
    args = build_parser().parse_args(["plot", str(kodd_run), "-o", str(out),
                                      "--style", "compensated"])
    assert args.style == "compensated"
    assert commands.plot(args) == 0 and out.stat().st_size > 10000
    with pytest.raises(SystemExit):
        build_parser().parse_args(["plot", str(kodd_run), "-o", str(out),
                                   "--style", "log"])


def test_paper_compensated_figure(kodd_run, mesh_run):
    runs = [load_run(p, need_blocks=2, purpose="test", box="actual")
            for p in (kodd_run, mesh_run)]
    sets = paper.group(runs)
    fits = paper_plots.method_fits(sets, n_boot=4)
    fig = paper_plots.figure_axes(sets, "fig2", style="compensated", fits=fits)
    spectral = next(d for d in sets if d.method == "spectral")
    curve = paper.pooled_curve(spectral)
    for ax, (key, power) in zip(fig.axes, (("ff", 4), ("u1u1", 2), ("u1u2", 2))):
        want = np.abs(curve.y[key]) * curve.x ** power
        hit = [ln for ln in ax.get_lines() if ln.get_marker() == "o"
               and len(ln.get_xdata()) == len(curve.x)
               and np.allclose(ln.get_xdata(), curve.x, rtol=1e-12)]
        assert hit and np.allclose(hit[0].get_ydata(), want, rtol=1e-10), key
        assert len(_bars(ax)[0]) == sum(len(paper.pooled_curve(d).x) for d in sets)
        lo, hi = fits["spectral"]["window"]
        assert any(np.allclose([p.get_x(), p.get_x() + p.get_width()], [lo, hi])
                   for p in ax.patches if hasattr(p, "get_width")), key
    x, want = _lattice_harmonic_by_hand(runs[1])
    for ax, (key, power) in zip(fig.axes[:2], (("ff", 4), ("u1u1", 2))):
        lattice = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"
                   and ln.get_color() != "k"]
        assert len(lattice) == 1, key
        np.testing.assert_allclose(lattice[0].get_ydata(), want[key] * x ** power,
                                   rtol=1e-10)
    title = fig._suptitle.get_text()
    assert "mesh: box 16 x 13.86" in title and "spectral: box 32 x 32" in title
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any(t.startswith("spectral master fit") for t in texts)
    matplotlib.pyplot.close(fig)
    # raw style: the C_u1u2 panel carries error bars, the others their band
    fig = paper_plots.figure_axes(sets, "fig2")
    assert len(_bars(fig.axes[2])[0]) > 0 and len(_bars(fig.axes[0])[0]) == 0
    matplotlib.pyplot.close(fig)
