"""Folds of the phantom dihedral sheet: counted and reported, fatal only when they persist.

A *fold* is a pair of neighbouring faces whose unit normals satisfy n_I . n_J < FOLD_COS,
i.e. a hinge bent by more than ~154 degrees. The paper's sheet (supplement S-2) is a
phantom surface (no self-avoidance) with dihedral springs E = khat (1 - n_I . n_J),
khat = 2 kappa / sqrt 3, so at kappa/kT ~ 1 a fully folded hinge costs only
2 khat ~ 2.3 kT of bending energy. Measured (docs/validation/mesh_folds.md): such folds
are thermal excursions of the discrete model, not a numerical failure: the folded faces
carry ordinary strain (areas 0.9-1.0 of the reference), the total energy and the largest
force at a fold are those of the unfolded sheet, the fold opens again by itself within
~0.01-0.1 time units (at kT = 0 the same configuration unfolds by steepest descent), and
the rate does not grow with dt as dt -> 0.

What is still a failure: a fold that stays (found at every check for at least
FOLD_PERSIST_TIME of simulated time and FOLD_PERSIST_CHECKS checks), i.e. an inverted or
crumpled sheet rather than a hinge excursion; non-finite positions and degenerate faces
stay failures in `MeshSolver.check`.

The run file records the counts (`/mesh/fold_checks`, `/mesh/fold_events`,
`/mesh/checks`, `/mesh/min_dihedral_cos`, DESIGN 4.2) and `oddmem run` prints a summary
line when any fold was seen.
"""
from __future__ import annotations

import numpy as np

from oddmem.store import open_verified

FOLD_COS = -0.9             # n_I . n_J below this: a folded hinge
FOLD_PERSIST_TIME = 1.0     # simulated time a fold must last to be a failure (50-100
#                             measured fold lifetimes at kappa/kT = 0.5-1)
FOLD_PERSIST_CHECKS = 3     # ... seen at this many consecutive checks at least


class FoldCounter:
    """Fold statistics of one run, kept across resume (`state` / `set_state`).

    Tests count at steps that are multiples of `every` ([run] check_every) only, so the
    counts are a sampling at a fixed interval whatever else called check() (the driver's
    first step after a start or resume, block ends), and a resumed run counts exactly as
    an uninterrupted one.

    checks: fold tests counted;
    fold_checks: tests that found at least one folded pair;
    fold_events: tests that found a fold where the previous test found none;
    min_cos: the smallest n_I . n_J any test saw.
    """

    ATTRS = ("checks", "fold_checks", "fold_events", "fold_since_step", "last_step")

    def __init__(self, dt, every=1):
        self.dt, self.every = float(dt), int(every)
        self.checks = self.fold_checks = self.fold_events = 0
        self.fold_since_step = -1   # step of the first test of the current fold (-1: none)
        self.run_length = 0         # consecutive tests with a fold
        self.last_step = -1
        self.min_cos = 1.0

    def record(self, step, cos_min, pair):
        """Count the test at `step` (smallest n_I . n_J cos_min, at face pair `pair`).
        Returns None or the failure message of a persistent fold. Steps off the `every`
        grid are not counted; a second test at the same step counts once."""
        if step % self.every:
            return None
        if step == self.last_step:
            return self._persistent(step, pair) if cos_min < FOLD_COS else None
        self.last_step = step
        self.checks += 1
        self.min_cos = min(self.min_cos, float(cos_min))
        if not cos_min < FOLD_COS:
            self.fold_since_step, self.run_length = -1, 0
            return None
        self.fold_checks += 1
        self.run_length += 1
        if self.fold_since_step < 0:
            self.fold_events += 1
            self.fold_since_step = step
        return self._persistent(step, pair)

    def _persistent(self, step, pair):
        lasted = (step - self.fold_since_step) * self.dt
        if self.run_length >= FOLD_PERSIST_CHECKS and lasted >= FOLD_PERSIST_TIME:
            return (f"face {pair[0]} folded onto face {pair[1]} for {lasted:.3g} time "
                    f"units ({self.run_length} checks; thermal folds at kappa/kT ~ 1 open "
                    "within ~0.1): an inverted or crumpled sheet; probable cause: dt too "
                    "large, or kT/kappa too high for these moduli (raise mu or [mesh] C2)")
        return None

    # --- run file and resume ---------------------------------------------------------------
    def datasets(self):
        return {"mesh/checks": np.int64(self.checks),
                "mesh/fold_checks": np.int64(self.fold_checks),
                "mesh/fold_events": np.int64(self.fold_events),
                "mesh/min_dihedral_cos": np.float64(self.min_cos)}

    def state(self):
        return {"folds": {"checks": self.checks, "fold_checks": self.fold_checks,
                          "fold_events": self.fold_events,
                          "fold_since_step": self.fold_since_step,
                          "run_length": self.run_length, "last_step": self.last_step,
                          "min_cos": self.min_cos}}

    def set_state(self, attrs):
        saved = attrs.get("folds")
        if saved is None:  # a checkpoint written before folds were counted
            return
        for k in ("checks", "fold_checks", "fold_events", "fold_since_step", "run_length",
                  "last_step"):
            setattr(self, k, int(saved[k]))
        self.min_cos = float(saved["min_cos"])


def fold_summary(run_path):
    """One line on the folds a mesh run file recorded, or None (no fold, or no record)."""
    with open_verified(run_path) as f:
        if "mesh/fold_events" not in f:
            return None
        events = int(f["mesh/fold_events"][()])
        if not events:
            return None
        checks, folded = int(f["mesh/checks"][()]), int(f["mesh/fold_checks"][()])
    return (f"mesh: {events} thermal fold events (n_I . n_J < {FOLD_COS} at {folded} of "
            f"{checks} checks, {folded / checks:.2g} of the time); counted, not an error "
            "(docs/mesh.md, 'Folds')")
