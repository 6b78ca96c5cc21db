"""The odd-claim validation (docs/validation/odd_claim.md, docs/paper.md "The claim") is
regenerated from the reduced runs committed with it: its analysis, rerun on
docs/validation/odd_claim/data and the committed cross-method verdicts, gives the
committed results.json that the documents quote, and the runs it rests on are what the
documents say they are (zero pressure, long enough, three seeds per odd set)."""
import json
from pathlib import Path

import numpy as np
import pytest

from ..scripts import load_script

HERE = Path(__file__).resolve().parents[2] / "docs" / "validation" / "odd_claim"


def analysis():
    return load_script(HERE / "analyse.py", "odd_claim_analyse")


@pytest.fixture(scope="module")
def regenerated():
    a = analysis()
    return a.results(a.load_runs(HERE / "data"),
                     json.loads((HERE / "compare.json").read_text()))


def same(stored, value):
    """A stored number (NaN stored as null) against the regenerated one."""
    if stored is None:
        return not np.isfinite(value)
    return stored == pytest.approx(value, rel=1e-9, abs=1e-12)


def test_results_json_is_what_the_committed_data_give(regenerated):
    committed = json.loads((HERE / "results.json").read_text())
    for part in ("groups", "claim", "combined_slopes", "against_even", "between_methods"):
        assert sorted(committed[part]) == sorted(regenerated[part]), part
        for key, res in regenerated[part].items():
            for field, value in res.items():
                if isinstance(value, float):
                    assert same(committed[part][key][field], value), (part, key, field)
    assert committed["compare"] == regenerated["compare"]


def test_the_runs_are_at_zero_pressure_long_enough_and_seeded_thrice(regenerated):
    """Each run's block pressure is zero within 4.5 of its standard errors (the family
    of all runs at a false-alarm rate of about 1e-4), its slowest window mode was
    sampled for at least 20 relaxation times, and every odd set of a method and box
    that enters the claim has three seeds or more."""
    for r in regenerated["runs"]:
        assert r["relaxation_times"] >= 20, r
    for run in analysis().load_runs(HERE / "data"):
        assert np.isfinite(run["pressure_error"])
        assert abs(run["pressure"]) < 4.5 * run["pressure_error"], run["file"]
    assert regenerated["claim"]
    for c in regenerated["claim"].values():
        assert min(c["seeds"]) >= 3, c


TRADE = HERE.parent / "tradeoff_science"


def test_the_trade_study_is_what_its_committed_data_give():
    """docs/validation/tradeoff.md, "The trade on the science": its analysis, rerun on
    the committed reduced runs, gives the committed results.json; each odd set has its
    three reference seeds and every setting's run is an independent run (its own seed),
    not a prefix of the reference."""
    a = load_script(TRADE / "analyse.py", "trade_analyse")
    res = a.results(a.load_runs(TRADE / "data"))
    committed = json.loads((TRADE / "results.json").read_text())
    assert [r["file"] for r in committed["runs"]] == [r["file"] for r in res["runs"]]
    for stored, row in zip(committed["runs"], res["runs"]):
        for field, value in row.items():
            if isinstance(value, float):
                assert same(stored[field], value), (row["file"], field)
    for odd, ref in res["reference"].items():
        assert ref["seeds"] == 3, odd
    ref_seeds = {r["seed"] for r in res["runs"] if r["setting"].startswith("reference")}
    assert all(r["seed"] not in ref_seeds for r in res["runs"]
               if not r["setting"].startswith("reference"))
