"""oddmem from Python (docs/api.md): the same runs, files and results as the command
line, with the exceptions of `oddmem.errors` in place of exit codes.

    scene = oddmem.Scene.default().replace({"noise.kT": 0.5, "domain.n": [64, 64]})
    result = oddmem.run(scene, "kT05.h5")           # -> RunFile (same file as `oddmem run`)
    result.spectra["ff"], result.qx, result.to_xarray()
    oddmem.theory(scene), oddmem.fit("kT05.h5"), oddmem.compare("a.h5", "b.h5")

`theory`, `fit` and `compare` return the objects that `oddmem theory | fit | compare
--json` print (same keys; numbers and numpy arrays, NaN where the JSON has null).
"""
from __future__ import annotations

import json
import math
import numbers
import os
import sys
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .scene import Scene, parse_scene, scene_path


def as_scene(scene) -> Scene:
    """A Scene, a path to a scene file, TOML text, or a shipped scene's name."""
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, os.PathLike):
        return Scene.from_toml(scene)
    if isinstance(scene, str):
        return Scene.from_toml(scene_path(scene))
    raise TypeError(f"expected a Scene or a scene file, got {type(scene).__name__}")


def _stderr(line):
    print(f"oddmem: {line}", file=sys.stderr)


def run(scene: Scene | str | os.PathLike, out: str | os.PathLike, *, steps: int | None = None,
        seed: int | None = None, resume: bool = False, progress: bool = True,
        overwrite: bool = False, log=_stderr) -> RunFile:
    """Run (or with resume=True continue) a scene, writing the run file `out` exactly as
    `oddmem run` does; returns `open_run(out)`.

    steps / seed override [run] steps (on resume: the target total) and [run] seed. The
    scene is validated for its method before any solver is built (SceneError); its
    warnings (dt beyond a measured stability limit) and notes go to `log`. An existing
    `out` is refused unless resume or overwrite. Raises NumericalFailure (blow-up; the
    file keeps its last good commit), Interrupted (SIGINT/SIGTERM; checkpoint written,
    continue with resume=True), RunFileError (locked or damaged file), StorageError.
    """
    from . import driver, solvers
    scene = as_scene(scene).with_run(steps=steps, seed=seed)
    out = os.fspath(out)
    if resume and not (os.path.exists(out) or os.path.exists(out + ".prev")):
        raise InputError(out, "does not exist (nothing to resume)")
    if not resume and os.path.exists(out) and not overwrite:
        raise InputError(out, "exists; resume it or overwrite it")
    driver.preflight(scene, out, resume)  # refuse before any solver is built
    checked = solvers.validate(scene, log=log)
    with driver.CompileNotice(scene.run.method, enabled=progress):
        solver = solvers.build(scene, checked)
    driver.run(solver, scene, out, resume=resume, progress=progress,
               log=lambda msg, file=None: log(msg.removeprefix("oddmem: ")))
    return open_run(out)


@dataclass
class RunFile:
    """A run file's contents as arrays (either method; layout in oddmem/store.py).

    spectra: {"ff": (ny, nx), "uu": (ny, nx, 2, 2)} means over all samples;
    blocks: the same per block (first axis = block); qx, qy: wavevectors (fftfreq
    order); q: |q| on the (ny, nx) grid; area, n_samples, sample_interval_time,
    pressure (mean sampled pressure, NaN if none); scene: the Scene that made it;
    provenance: the root attributes (versions, host, threads, rng, status, ...).
    """

    path: str
    scene: Scene
    qx: np.ndarray
    qy: np.ndarray
    spectra: dict
    blocks: dict
    area: float
    n_samples: int
    sample_interval_time: float
    pressure: float
    provenance: dict = field(repr=False)

    @property
    def method(self):
        return self.scene.run.method

    @property
    def q(self):
        QX, QY = np.meshgrid(self.qx, self.qy)
        return np.hypot(QX, QY)

    @property
    def status(self):
        return self.provenance.get("status")

    @property
    def steps_done(self):
        return int(self.provenance.get("steps_done", 0))

    def to_xarray(self):
        """An xarray.Dataset: ff(qy, qx), uu(qy, qx, i, j), blocks_ff(block, qy, qx),
        blocks_uu(block, qy, qx, i, j), with units and descriptions (needs the optional
        extra: pip install "oddmem[xarray]")."""
        try:
            import xarray as xr
        except ImportError:
            raise ImportError('RunFile.to_xarray needs xarray: pip install "oddmem[xarray]"'
                              ) from None
        from .store import SPECTRA_LABELS

        def var(name, dims, data):
            units, description = SPECTRA_LABELS[name]
            return xr.Variable(dims, data, {"units": units, "description": description})

        grid, comp = ("qy", "qx"), ("qy", "qx", "i", "j")
        coords = {"qx": var("qx", ("qx",), self.qx), "qy": var("qy", ("qy",), self.qy),
                  "i": var("i", ("i",), np.arange(2)), "j": var("j", ("j",), np.arange(2))}
        coords["block"] = ("block", np.arange(self.blocks["ff"].shape[0]))
        data = {"ff": var("ff", grid, self.spectra["ff"]),
                "uu": var("uu", comp, self.spectra["uu"]),
                "blocks_ff": var("blocks/ff", ("block",) + grid, self.blocks["ff"]),
                "blocks_uu": var("blocks/uu", ("block",) + comp, self.blocks["uu"])}
        attrs = {"path": self.path, "method": self.method, "area": self.area,
                 "n_samples": self.n_samples, "pressure": self.pressure,
                 "sample_interval_time": self.sample_interval_time,
                 "scene": self.scene.text}
        return xr.Dataset(data, coords=coords, attrs=attrs)


def open_run(path: str | os.PathLike) -> RunFile:
    """Read a run file (written by `oddmem run`, `oddmem.run` or a sweep)."""
    from .store import _attr, open_run_file
    path = os.fspath(path)
    with open_run_file(path) as f:
        sp = f["spectra"]
        prov = {k: _attr(v) for k, v in f.attrs.items()}
        for k in ("versions", "thread_counts", "rng", "events"):
            if isinstance(prov.get(k), str):
                prov[k] = json.loads(prov[k])
        return RunFile(
            path=path, scene=parse_scene(prov["scene"]), qx=sp["qx"][...], qy=sp["qy"][...],
            spectra={"ff": sp["ff"][...], "uu": sp["uu"][...]},
            blocks={"ff": sp["blocks/ff"][...], "uu": sp["blocks/uu"][...]},
            area=float(sp.attrs["area"]), n_samples=int(sp.attrs["n_samples"]),
            sample_interval_time=float(sp.attrs["sample_interval_time"]),
            pressure=float(sp.attrs.get("pressure", np.nan)), provenance=prov)


def _path(run_or_path):
    return run_or_path.path if isinstance(run_or_path, RunFile) else os.fspath(run_or_path)


def theory(scene: Scene | str | os.PathLike) -> dict:
    """`oddmem theory --json`: thermal lengths, predicted exponents, the harmonic (q, 0)
    curves on the scene's own wavevectors, the fixed point and the RG spectra."""
    from compare.reports import theory_report
    return theory_report(as_scene(scene))[1]


def fit(run_or_path: RunFile | str | os.PathLike, window: tuple[float, float] | None = None,
        tension: str | float = "auto") -> dict:
    """`oddmem fit --json`: exponents with errors, tension, effective moduli. window:
    (q_min, q_max), default automatic below q_th; tension: "auto" (fixed at the measured
    -P where a barostat holds the pressure, free otherwise), "free" or a number; the
    result's `tension_rule` says which was used."""
    from compare.reports import fit_report
    return fit_report(_path(run_or_path), _window_pair(window), tension)[1]


def _window_pair(window):
    """`fit`'s window: None or (q_min, q_max), two real numbers (InputError otherwise;
    the range itself is checked against the run's q by the fit)."""
    if window is None:
        return None
    try:
        lo, hi = (float(_real(v)) for v in window)
    except (TypeError, ValueError):
        raise InputError("window", f"must be (q_min, q_max), two numbers (got {window!r})"
                         ) from None
    return lo, hi


def _real(v):
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Real, np.number)):
        raise TypeError(v)
    return v


def compare(a: RunFile | str | os.PathLike, b: RunFile | str | os.PathLike,
            confidence: float | None = None) -> dict:
    """`oddmem compare --json`: the agreement of two run files (key "agree" says whether
    they agree at the stated confidence, a number 0 < confidence < 1, default 0.99;
    compare/agreement.py states the rule)."""
    from compare import agreement as ag
    return ag.agreement(_path(a), _path(b), confidence=_confidence(confidence))


def _confidence(confidence):
    """None -> the default confidence; else a real number strictly between 0 and 1."""
    from compare.agreement import DEFAULT_CONFIDENCE
    if confidence is None:
        return DEFAULT_CONFIDENCE
    try:
        c = float(_real(confidence))
    except TypeError:
        c = math.nan
    if not 0 < c < 1:
        raise InputError("confidence", "must be a number between 0 and 1, exclusive "
                         f"(got {confidence!r})")
    return c
