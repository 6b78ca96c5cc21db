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

import math
import numbers
import os
import sys

import numpy as np

from compare import agreement as ag
from compare import reports

from . import driver, solvers
from .errors import InputError
from .scene import Scene, scene_path
from .store import RunFile, read_run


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


def open_run(path: str | os.PathLike) -> RunFile:
    """Read a run file (written by `oddmem run`, `oddmem.run` or a sweep), after
    verifying its checksums: RunFileError naming the object that does not match
    (oddmem.store.read_run), InputError for a file that is no run file."""
    return read_run(os.fspath(path))


def _path(run_or_path):
    return run_or_path.path if isinstance(run_or_path, RunFile) else os.fspath(run_or_path)


def theory(scene: Scene | str | os.PathLike) -> dict:
    """`oddmem theory --json`: thermal lengths, predicted exponents, the harmonic (q, 0)
    curves on the scene's own wavevectors, the fixed point and the RG spectra."""
    return reports.theory_report(as_scene(scene))[1]


def fit(run_or_path: RunFile | str | os.PathLike, window: tuple[float, float] | None = None,
        tension: str | float = "auto") -> dict:
    """`oddmem fit --json`: exponents with errors (their kind; the scene's RG curve fitted
    in the same window and the z-score against it), tension, the run's relaxation
    times, the systematics of the tension and window choices, effective moduli, and
    `odd_ratio` (K_odd/mu or A_odd/mu per q and its slope; None without odd moduli). window:
    (q_min, q_max), default automatic below q_th; tension: "auto" (fixed at the measured
    -P where a barostat holds the pressure, free otherwise), "free" or a number; the
    result's `tension_rule` says which was used."""
    return reports.fit_report(_path(run_or_path), _window_pair(window), tension)[1]


def fit_asymptotic(paths, x_max: float = 0.15) -> dict:
    """`oddmem fit --asymptotic FILE ... --json`: the asymptotic eta (and, for an even
    sheet, eta_u) of several runs of one sheet and method (box sizes, seeds): a power law
    fitted to all their binned running moduli at x = q / q_th <= x_max, from 3 q_min of
    each run (compare.fit.crossover.asymptotic_exponents): each exponent's "exponent",
    "error" (delete-one-run jackknife: seed to seed), "fit_error", "chi2_dof",
    "predicted_window" (the one-loop RG fitted the same way; absent where its flow
    fails), "z", "systematics"; with the runs, the moduli, "predicted_asymptotic" and
    "predicted_window" {"status", "rule"} (whether the RG window was fitted, or why not)."""
    return reports.asymptotic_report([_path(p) for p in paths], float(_real(x_max)))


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
    return ag.agreement(_path(a), _path(b), confidence=_confidence(confidence))


def _confidence(confidence):
    """None -> the default confidence; else a real number strictly between 0 and 1."""
    if confidence is None:
        return ag.DEFAULT_CONFIDENCE
    try:
        c = float(_real(confidence))
    except TypeError:
        c = math.nan
    if not 0 < c < 1:
        raise InputError("confidence", "must be a number between 0 and 1, exclusive "
                         f"(got {confidence!r})")
    return c
