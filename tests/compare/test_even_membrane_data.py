"""The even-membrane validation (docs/validation/even_membrane.md) is regenerated from
the reduced runs committed with it: its analysis, rerun on docs/validation/
even_membrane/data, gives the committed results.json that the document quotes, and the
runs it rests on are what the document says they are (zero pressure, long enough)."""
import json
from pathlib import Path

import numpy as np
import pytest

from ..scripts import load_script

HERE = Path(__file__).resolve().parents[2] / "docs" / "validation" / "even_membrane"


def analysis():
    return load_script(HERE / "analyse.py", "even_membrane_analyse")


@pytest.fixture(scope="module")
def regenerated():
    a = analysis()
    return a.results(a.load_runs(HERE / "data"))


def test_results_json_is_what_the_committed_data_give(regenerated):
    committed = json.loads((HERE / "results.json").read_text())
    assert sorted(committed["asymptotic"]) == sorted(regenerated["asymptotic"])
    for key, res in regenerated["asymptotic"].items():
        for field in ("exponent", "error", "fit_error", "chi2_dof", "n_points",
                      "predicted_window", "z"):
            stored = committed["asymptotic"][key][field]  # NaN is stored as null
            if stored is None:
                assert not np.isfinite(res[field]), (key, field)
            else:
                assert stored == pytest.approx(res[field], rel=1e-6), (key, field)
    assert [r["eta"] for r in committed["runs"]] == pytest.approx(
        [r["eta"] for r in regenerated["runs"]], rel=1e-9)


def test_the_runs_are_at_zero_pressure_and_long_enough(regenerated):
    """Each run's block pressure is zero within 4.5 of its standard errors (the family
    of all runs at a false-alarm rate of about 1e-4) and its slowest window mode was
    sampled for at least 20 relaxation times (no `relaxation_times` warning)."""
    rows = regenerated["runs"]
    assert len(rows) >= 2
    for r in rows:
        assert r["relaxation_times"] >= 20, r
    for run in analysis().load_runs(HERE / "data"):
        assert abs(run["pressure"]) < 4.5 * run["pressure_error"], run["file"]
        assert np.isfinite(run["pressure_error"])
