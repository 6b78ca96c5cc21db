"""DESIGN 3.5 (slow): a fixed box puts the sheet under tension (a q^2 term in 1/C_ff); the
zero-pressure barostat removes it. Both are read off run files by `compare`'s fit, the
analysis a user runs (`oddmem fit`), in a weakly anharmonic scene (l_th ~ 12 > q_min^-1)."""
import pytest

from compare.commands import fit_report
from oddmem.cli import main

from ..scenes import SHEET

SCENE = SHEET.replace({
    "noise.kT": 0.02, "domain.n": [32, 32], "run.dt": 0.1, "run.steps": 160000,
    "run.equilibrate": 10000, "run.sample_every": 20, "run.block_samples": 25,
    "run.initial": "harmonic", "run.seed": 7})


FORMER_FIT = {"model": "crossover", "window_fraction": 1.0}


def fitted_tension(tmp_path, changes):
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE.replace(changes).to_toml())
    out = tmp_path / "run.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet", "--force"]) == 0
    # the fitted tension itself, in the crossover model over the window to q_th (what
    # this test measures; the default fit fixes it under a barostat)
    return fit_report(out, tension="free", **FORMER_FIT)[1]["tension"]


def fitted_tension_of_first_order_spectrum(tmp_path):
    """What `compare`'s fit reads as "tension" from the exact first-order C_ff of this
    scene's box at zero pressure, which has no tension at all: kT / (area kappa q^4
    (1 + delta(q))), delta = compare.theory.one_loop_kappa_shift (exchange, shape and
    anisotropy terms; along (q, 0), as a function of |q|), in a noise-free-ish synthetic
    file (64 blocks of 400 samples). The shape term (~ 1/q^4 in kappa) and the exchange
    term make a q^2-like term in 1/C_ff that the fit model's tension absorbs.
    Measured: 0.047 +- 0.001."""
    import warnings

    import numpy as np

    from compare import measure, synthetic as sy, theory as th
    from compare.commands import thermal
    from compare.fit import fit_exponents
    n, kT, lam, mu = 32, 0.02, 20.0, 20.0
    area = float(n * n)
    k = 2 * np.pi * np.fft.fftfreq(n)
    qs = np.linspace(0.99 * 2 * np.pi / n, 1.5 * np.pi, 200)
    delta = [th.one_loop_kappa_shift(np.array([q, 0.0]), k, k, area, kT, 1.0, lam, mu)[
        "total"] for q in qs]
    ff = lambda q: kT / (area * q ** 4 * (1 + np.interp(q, qs, delta)))
    frame = lambda q: th.inplane_frame_covariance(q, lam, mu, 0.0, 0.0, kT, 1.0, 1.0, area)
    path = tmp_path / "first_order.h5"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sy.write_synthetic_run(path, sy.scene_text(kT=kT, n=n), ff, frame, n_blocks=64,
                               block_samples=400, seed=3)
        run = measure.load(path)
        sp = measure.radial_spectrum(run)
        return fit_exponents(sp, run.moduli, run.area, q_th=thermal(run.moduli)["q_th"],
                             q_iso=sp.q.max(), seed=1, tension="free",
                             **FORMER_FIT)["tension"]


@pytest.mark.slow  # measured 21 min on the loaded 2-core machine (2 runs of 160000 steps)
@pytest.mark.timeout(5400)
def test_fixed_box_has_tension_and_zero_pressure_leaves_only_the_first_order_term(tmp_path):
    """160000 steps (4x the former default-suite run, whose errors, 0.039 and 0.034, could
    not tell a removed tension from one mostly left). Measured (seed 7): fixed box
    0.174 +- 0.014, zero pressure 0.051 +- 0.011, 4.8 errors from 0, but equal to what
    the fit reads from the exact first-order, tension-free spectrum of this box
    (0.047 +- 0.001): the barostat removes the tension; the fit's tension parameter also
    carries the finite-box first-order kappa shift. The default suite
    checks the barostat's stress exactly (tests/spectral/test_barostat.py)."""
    fixed = fitted_tension(tmp_path, {})
    free = fitted_tension(tmp_path, {"barostat": {"target": 0.0, "tau": 20.0}})
    ref = fitted_tension_of_first_order_spectrum(tmp_path)
    print("fixed", fixed, "free", free, "first-order reference", ref)
    assert fixed["value"] > 5 * fixed["error"]
    difference_error = (fixed["error"] ** 2 + free["error"] ** 2) ** 0.5
    assert fixed["value"] - free["value"] > 5 * difference_error
    # zero pressure: no tension beyond the first-order term (4 combined errors)
    residual_error = (free["error"] ** 2 + ref["error"] ** 2) ** 0.5
    assert abs(free["value"] - ref["value"]) < 4 * residual_error
    assert ref["value"] < 0.4 * fixed["value"]  # and that term is not the fixed box's
