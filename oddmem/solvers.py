"""The solver contract in code: what the run loop needs from a method, and the one place
that checks a scene for its method.

    validate(scene) -> Checked      hard problems raise SceneError (exit 2), before any
                                    solver is built; soft ones come back as lines
    build(scene) -> Solver          validate, then construct the method's solver
    REGISTRY[name]                  oddmem.methods.Method: the method's hooks

The methods and their registry are in `oddmem.methods` (a new method: one package with a
`Method`, and one line there or a `register` call). Solver modules are imported when a
solver is built (`spectral` and `mesh` never import each other, and importing `oddmem`
loads neither). The driver (`oddmem.driver.run`), the sweep and the Python API
(`oddmem.api`) build solvers only through `build`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .acceleration import run_notes
from .limits import accuracy_note, check_memory, dt_warning
from .methods import REGISTRY, Method, method_of  # noqa: F401 (the registry, re-exported)


@runtime_checkable
class Solver(Protocol):
    """What `oddmem.driver.run` needs from a method (DESIGN 4.2).

    Grid facts: `dt`; `qx`, `qy` (numpy fftfreq order) and `area` of the reference
    state, as the run file stores them. The solver owns its fields and its RNG; the
    driver owns the step counter and the accumulators.
    """

    dt: float
    qx: np.ndarray
    qy: np.ndarray
    area: float

    def step(self) -> None:
        """Advance one time step."""

    def new_accumulator(self) -> dict:
        """Zeroed sums in the solver's own layout; always holds "pressure" (shape (1,))."""

    def accumulate(self, acc: dict) -> None:
        """Add the current sample to acc (spectra and `pressure()`)."""

    def full_spectra(self, acc: dict, n: int) -> tuple:
        """(ff (ny, nx), uu (ny, nx, 2, 2)): means of n samples in the store's layout."""

    def pressure(self) -> float:
        """The instantaneous mean pressure P = -tr<sigma>/2 (the barostat's variable)."""

    def check(self) -> str | None:
        """A blow-up message, or None."""

    def state(self) -> tuple:
        """(arrays, attrs): everything needed to continue bitwise."""

    def set_state(self, arrays: dict, attrs: dict) -> None:
        """Restore a `state()`."""

    def snapshot(self) -> dict:
        """Field snapshot arrays ([run] snapshot_every)."""


@dataclass(frozen=True)
class Checked:
    """A scene that passed `validate`, with the lines to show the user: `warnings` (a dt
    beyond a measured stability limit) and `notes` (accuracy)."""

    scene: object
    warnings: tuple = ()
    notes: tuple = ()

    @property
    def lines(self):
        return self.warnings + self.notes


def validate(scene, log=None) -> Checked:
    """Check a scene for its method before any solver is built: a grid whose memory
    estimate exceeds the available memory is refused first (SceneError); the measured limits of
    oddmem.limits give warnings and notes (passed to `log` first, if given, so they are
    shown even when the scene is then refused); the method's own hard checks (its
    `check_run`; mesh: dt above the lattice's exact linear limit, or a linearly unstable
    lattice) raise SceneError."""
    method = method_of(scene)
    # refuse before warning about a run that cannot start
    check_memory(scene, method.estimate_memory(scene))
    warning, note = dt_warning(scene), accuracy_note(scene)
    checked = Checked(scene, (warning,) if warning else (),
                      ((note,) if note else ()) + tuple(run_notes(scene)))
    for line in checked.lines if log else ():
        log(line)
    method.refuse(scene)
    return checked


def build(scene, checked: Checked | None = None):
    """The validated solver of scene.run.method (pass `checked` to skip re-validating)."""
    if checked is None or checked.scene is not scene:
        validate(scene)
    return construct(scene)


def construct(scene):
    """The method's solver without validation: for probes that study unstable dt
    (mesh.stability) and tests of the solver itself; runs use `build`."""
    return method_of(scene).solver_class()(scene)
