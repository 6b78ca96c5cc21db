"""Issue 4 test 5 and the command line: theory/fit/plot JSON contracts (DESIGN 4.3)."""
import json
import os

import numpy as np
import pytest

from oddmem.cli import main

SOLVER_SCENE = """\
[model]
lam = 20.0
mu = 20.0
kappa = 1.0
K_odd = 0.0
A_odd = 1.0
[noise]
kT = 1.0
[domain]
n = [{n}, {n}]
[run]
method = "{method}"
dt = {dt}
steps = {steps}
equilibrate = 100
sample_every = 5
block_samples = 4
seed = 3
[barostat]
target = 0.0
tau = 10.0
"""


def _json(capsys, argv):
    assert main(argv) == 0
    out = capsys.readouterr().out
    return json.loads(out)


def test_theory_json(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(SOLVER_SCENE.format(n=16, method="spectral", dt=0.01, steps=100))
    d = _json(capsys, ["theory", str(path), "--json"])
    for key in ("l_th", "q_th", "exponents", "harmonic"):
        assert key in d
    assert set(d["exponents"]) >= {"eta", "eta_u", "u1u2"}
    assert set(d["harmonic"]) >= {"q", "ff", "u1u1", "u1u2", "u2u2"}
    q = np.array(d["harmonic"]["q"])
    assert np.allclose(q, 2 * np.pi * np.arange(1, 8) / 16)
    assert d["q_th"] == pytest.approx(2 * np.pi / d["l_th"])
    assert d["exponents"]["u1u2"] == pytest.approx(2.4)


def test_fit_json_plot_and_compare(crossover_run, tmp_path, capsys):
    d = _json(capsys, ["fit", str(crossover_run), "--json", "--window", "0.09", "0.9"])
    for key in ("eta", "eta_u", "u1u2", "tension"):
        assert set(d[key]) >= {"value", "error"}
    assert d["window"] == [0.09, 0.9] and "q_th" in d
    out = tmp_path / "p.png"
    assert main(["plot", str(crossover_run), str(crossover_run), "-o", str(out)]) == 0
    assert out.stat().st_size > 10_000
    # a run agrees with itself (issue 5's `oddmem compare`: exit 0 agree, 1 disagree)
    assert main(["compare", str(crossover_run), str(crossover_run)]) == 0


@pytest.mark.parametrize("method", ["spectral", "mesh"])
def test_solver_run_file_loads_fits_and_plots(method, tmp_path, capsys):
    try:
        __import__(f"{method}.solver")
    except Exception as err:  # the solver is not there (yet)
        pytest.skip(f"{method}.solver does not import: {err}")
    scene = tmp_path / f"{method}.toml"
    dt = 0.01 if method == "spectral" else 0.002
    scene.write_text(SOLVER_SCENE.format(n=16, method=method, dt=dt, steps=400))
    out = tmp_path / f"{method}.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    d = _json(capsys, ["fit", str(out), "--json"])
    assert d["method"] == method and np.isfinite(d["eta"]["value"])
    png = tmp_path / f"{method}.png"
    assert main(["plot", str(out), "-o", str(png)]) == 0
    assert png.stat().st_size > 10_000
    from compare.commands import print_summary
    print_summary(out)
    assert "harm_ff" in capsys.readouterr().out
