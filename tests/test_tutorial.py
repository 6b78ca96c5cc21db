"""docs/tutorial.py runs end to end at a reduced size (ODDMEM_TUTORIAL_TIME = 300 time
units per run instead of 2000; ~7 s of CPU) and its outputs are what it says: two
finished run files, a figure, and a summary whose verdict and effective kappa are those
of a harmonic membrane."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import oddmem

ROOT = Path(__file__).resolve().parents[1]


def test_tutorial_runs_and_its_outputs_hold(tmp_path):
    out = tmp_path / "out"
    env = dict(os.environ, ODDMEM_TUTORIAL_TIME="300", ODDMEM_TUTORIAL_OUT=str(out),
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
               MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, str(ROOT / "docs" / "tutorial.py")], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    runs = [oddmem.open_run(p) for p in summary["files"]]
    assert [r.method for r in runs] == ["spectral", "mesh"]
    for r in runs:
        # 300 time units, one sample per time unit, blocks of 300 // 40 = 7 samples
        assert r.status == "done" and r.n_samples == 280 and r.blocks["ff"].shape[0] == 40
        assert r.scene.model.A_odd == 1.0 and r.scene.noise.kT == 1e-3
    assert runs[0].scene.replace({"run.method": "mesh"}).model == runs[1].scene.model
    figure = Path(summary["figure"])
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 20000
    # seeded runs: the verdict of compare (99 % confidence, so a correct pair of runs is
    # called "disagree" for at most 1 % of seeds); kappa^R at the two smallest q of a
    # harmonic sheet is kappa = 1 up to the noise of 40 short blocks (measured at this size:
    # 1.27 spectral, 1.03 mesh; at 2000 time units 0.95 and 0.97)
    assert summary["agree"] and summary["max_abs_z"] <= summary["threshold"]
    for method, kappa in summary["kappa_R"].items():
        assert abs(math.log(kappa)) < math.log(1.5), (method, kappa)
