"""Run files as `compare` reads them: `load_run` (compare.measure.load with every way a
file can be unusable reported as invalid input, exit 2), the kT = 0 refusal, the note on
a partial file and the box a run's spectra refer to."""
from __future__ import annotations

import numpy as np

from oddmem.errors import InputError

from . import measure


def load_run(path, need_blocks=1, purpose="compare", box="reference"):
    """measure.load with every way a file can be unusable reported as invalid input
    (exit 2, the message names the file): missing, a folder, not HDF5, truncated or
    damaged, not an oddmem run file (or killed before its first commit), a stored scene
    that is invalid, or fewer than `need_blocks` finished blocks of samples (an
    interrupted run in equilibration). A partial file with enough samples loads;
    `partial_note(run)` says so. box: measure.load's ("actual": a mesh run's barostat
    box)."""
    path = str(path)
    run = measure.load(path, box=box)  # oddmem.store.read_run: the plain-words errors
    blocks, samples = int(run.data.blocks["ff"].shape[0]), int(run.data.n_samples)
    if samples == 0 or blocks < need_blocks:
        status = run.data.provenance.get("status", "unknown")
        raise InputError(path, f"holds {samples} samples in {blocks} finished blocks "
                         f"(status {status!r}, {_steps_text(run)}): {purpose} needs at "
                         f"least {max(need_blocks, 1)} block(s); run it longer "
                         "(oddmem run --resume)")
    return run


def check_thermal(run, purpose):
    """InputError naming the file of a kT = 0 run: its spectra are no thermal
    fluctuations (a relaxing initial state, or zeros), so there is nothing to fit, plot
    or compare (and the fit models divide by kT)."""
    if not run.moduli.kT > 0:
        raise InputError(run.path, f"kT = {run.moduli.kT:g}: no thermal spectra to "
                         f"{purpose}")


def _steps_text(run):
    r = run.scene.run
    done = int(run.data.provenance.get("steps_done", 0))
    return f"{done} of {r.equilibrate + r.steps} steps done, {r.equilibrate} equilibration"


def partial_note(run):
    """A one-line note when the run file is not finished (status other than 'done'), or
    None: its results use the samples written so far."""
    status = run.data.provenance.get("status", "done")
    if status == "done":
        return None
    return (f"note: {run.path} is partial (status {status!r}, {_steps_text(run)}): "
            f"the results use its {run.data.n_samples} samples so far")


def run_box(run):
    """The periodic box (L_x, L_y) the run's spectra refer to, from its stored wave
    numbers (L = 2 pi / q_1; the mesh's reference lattice, the spectral grid's box)."""
    return [float(2 * np.pi / abs(q[1])) for q in (run.data.qx, run.data.qy)]
