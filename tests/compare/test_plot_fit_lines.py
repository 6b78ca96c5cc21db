"""`oddmem plot` draws what `oddmem fit` measured: the fitted power law of every fitted
observable across its window, the window shaded, labelled axes and legends, and C_u1u2
of either sign. The figure's artists are inspected, not only the PNG.
Deterministic (synthetic run, fixed seed): no false alarms."""
from __future__ import annotations

import argparse
import copy

import numpy as np
import pytest

from compare import commands, plots
from compare import synthetic as sy
from compare.theory import Moduli

matplotlib = pytest.importorskip("matplotlib")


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
