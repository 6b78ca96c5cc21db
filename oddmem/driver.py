"""The run loop both solvers share: equilibrate, sample spectra, block means, flushes,
checkpoints, blow-up detection, signals, progress bar.

A solver is any object with
    dt, qx, qy, area                          grid facts (qx, qy in fftfreq order)
    step()                                    advance one time step
    new_accumulator() -> dict of arrays       zeroed spectra sums in the solver's layout
    accumulate(acc)                           add the current sample to acc
    full_spectra(acc, n) -> (ff, uu)          means in the store's full (ny, nx) layout
    check() -> str | None                     blow-up message or None
    state() -> (arrays: dict, attrs: dict)    everything needed to continue bitwise
    set_state(arrays, attrs)
    snapshot() -> dict of arrays              (optional field snapshot)
The driver owns the step counter and the accumulators; the solver owns its RNG.
"""
from __future__ import annotations

import signal
import sys
import time

import numpy as np
from tqdm import tqdm

from .store import RunWriter


class NumericalFailure(RuntimeError):
    """Detected blow-up (exit code 3)."""


class Interrupted(RuntimeError):
    """SIGINT/SIGTERM: checkpoint written, run can be resumed."""


class _Signals:
    def __init__(self):
        self.received = None

    def __enter__(self):
        self._old = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread (e.g. a dask worker thread)
                pass
        return self

    def _handle(self, signum, frame):
        self.received = signal.Signals(signum).name

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)


def _add(acc, other):
    for k in acc:
        acc[k] += other[k]


def _zero(acc):
    for v in acc.values():
        v[...] = 0


def run(solver, scene, out_path, resume=False, progress=True, log=print):
    """Drive `solver` for scene.run.equilibrate + scene.run.steps steps, writing out_path.

    Returns the number of steps done. Raises NumericalFailure / Interrupted.
    """
    r = scene.run
    total_steps = r.equilibrate + r.steps
    total = solver.new_accumulator()
    block = solver.new_accumulator()
    step, n_samples, wall_before = 0, 0, 0.0
    if resume:
        writer = RunWriter(out_path)
        ckpt = writer.read_checkpoint()
        if ckpt is None:
            raise FileNotFoundError(f"{out_path} has no checkpoint to resume from")
        arrays, attrs = ckpt["arrays"], ckpt["attrs"]
        step, n_samples = int(attrs["step"]), int(attrs["n_samples"])
        wall_before = float(attrs.get("wall_seconds", 0.0))
        for k in total:
            total[k][...] = arrays.pop("acc_total_" + k)
            block[k][...] = arrays.pop("acc_block_" + k)
        solver.set_state(arrays, attrs)
    else:
        writer = RunWriter.create(out_path, scene, solver.qx, solver.qy, solver.area,
                                  r.sample_every * solver.dt, r.threads)

    t0 = time.perf_counter()
    last_flush = t0
    new_blocks = []

    def flush():
        nonlocal last_flush
        arrays, attrs = solver.state()
        for k in total:
            arrays["acc_total_" + k] = total[k]
            arrays["acc_block_" + k] = block[k]
        wall = wall_before + time.perf_counter() - t0
        attrs = dict(attrs, step=step, n_samples=n_samples, wall_seconds=wall)
        if n_samples:
            both = {k: total[k] + block[k] for k in total}
            ff, uu = solver.full_spectra(both, n_samples)
        else:
            ff = uu = 0.0
        writer.flush(ff, uu, n_samples, new_blocks, {"arrays": arrays, "attrs": attrs}, wall)
        new_blocks.clear()
        last_flush = time.perf_counter()

    if not resume:
        flush()  # the initial state is the first good checkpoint
    bar = tqdm(total=total_steps, initial=step, disable=not progress, unit="step",
               mininterval=1.0, file=sys.stderr, dynamic_ncols=True)
    with _Signals() as signals:
        while step < total_steps:
            solver.step()
            step += 1
            if step > r.equilibrate and (step - r.equilibrate) % r.sample_every == 0:
                solver.accumulate(block)
                n_samples += 1
                if n_samples % r.block_samples == 0:
                    problem = solver.check()
                    if problem:
                        _fail(problem, step, bar)
                    new_blocks.append(solver.full_spectra(block, r.block_samples))
                    _add(total, block)
                    _zero(block)
                    flush()
                if r.snapshot_every and n_samples % r.snapshot_every == 0:
                    writer.append_snapshot(solver.snapshot(), step)
            if step % r.check_every == 0 or step == total_steps:
                bar.update(step - bar.n)
                problem = solver.check()
                if problem:
                    _fail(problem, step, bar)
                if signals.received:
                    flush()
                    bar.close()
                    raise Interrupted(f"{signals.received} at step {step}: checkpoint written"
                                      f" to {out_path}; continue with --resume")
                if time.perf_counter() - last_flush > r.checkpoint_seconds:
                    flush()
        flush()
    bar.close()
    return step


def _fail(problem, step, bar):
    bar.close()
    raise NumericalFailure(f"numerical failure at step {step}: {problem}; the file keeps the "
                           "last good checkpoint")
