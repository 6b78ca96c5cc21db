"""The run loop both solvers share: equilibrate, sample spectra, block means, atomic
checkpoints, blow-up detection, signals, progress bar.

A solver is any `oddmem.solvers.Solver` (the Protocol there is the contract; build one
with `oddmem.solvers.build(scene)`, which validates the scene first):
    dt, qx, qy, area                          grid facts (qx, qy in fftfreq order)
    step()                                    advance one time step
    new_accumulator() -> dict of arrays       zeroed sums in the solver's layout, with
                                              "pressure" (1,) and optional further (1,)
                                              sums (mesh: "area_scale", the box's s^2)
    accumulate(acc)                           add the current sample to acc
    full_spectra(acc, n) -> (ff, uu)          means in the store's full (ny, nx) layout
    pressure() -> float                       instantaneous mean pressure -tr<sigma>/2
    check() -> str | None                     blow-up message or None
    state() -> (arrays: dict, attrs: dict)    everything needed to continue bitwise
    set_state(arrays, attrs)
    snapshot() -> dict of arrays              (optional field snapshot)
    run_datasets() -> {path: array}           (optional) written at every flush, e.g.
                                              /acceleration/a_f, a_u (DESIGN 4.1)
The driver owns the step counter and the accumulators; the solver owns its RNG. The
mean of the sampled pressures goes to the run file's `/spectra` attribute `pressure`
(and each block's to `/spectra/blocks/pressure`),
the mean of every further (1,) sum NAME to the dataset `/means/NAME`.

Checkpoints (= flushes) are atomic commits of the whole run file (oddmem.store): at the
start, every `[run] checkpoint_steps` steps, every `[run] checkpoint_seconds` of wall
time (tested every `check_every` steps), on SIGINT/SIGTERM and at the end. Finished
blocks and snapshots are buffered in memory between commits, so a killed run loses at
most the interval since the last commit and a resumed run continues bitwise.
"""
from __future__ import annotations

import os
import signal
import socket
import sys
import threading
import time

import numpy as np
from tqdm import tqdm

from .errors import Interrupted, NumericalFailure  # noqa: F401 (re-exported)
from .methods import REGISTRY
from .scene import SceneError, parse_scene
from .solvers import Solver
from .store import (NoCheckpointYet, RunWriter, check_output_path, check_resume_scene,
                    check_storable, run_file_path, run_lock)

FEW_SAMPLES = 10  # fewer production samples than this: a warning (error bars are poor)


class SignalFlag:
    """Within `with`: record SIGINT/SIGTERM instead of dying (`received`); a second
    signal stops at once. Only the main thread can install it (elsewhere: a no-op)."""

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
        if self.received is not None:  # impatient second signal: default behaviour
            self.__exit__()
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            raise SystemExit(128 + signum)
        self.received = signal.Signals(signum)

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}


def _add(acc, other):
    for k in acc:
        acc[k] += other[k]


def _zero(acc):
    for v in acc.values():
        v[...] = 0


class _Loop:
    """The state of one run between checkpoints: counters, accumulators, clocks."""

    def __init__(self, solver, scene, writer, log):
        self.solver, self.scene, self.writer, self.log = solver, scene, writer, log
        self.total = solver.new_accumulator()
        self.block = solver.new_accumulator()
        self.step, self.n_samples = 0, 0
        self.wall_before, self.cpu_before = 0.0, 0.0
        self.t0, self.cpu0 = time.perf_counter(), time.process_time()
        self.last_flush = self.t0
        self.new_blocks = []

    # --- checkpoint in / out -------------------------------------------------------------
    def restore(self, checkpoint):
        """Continue from a checkpoint read by RunWriter.open_for_resume."""
        arrays, attrs = dict(checkpoint["arrays"]), checkpoint["attrs"]
        self.step, self.n_samples = int(attrs["step"]), int(attrs["n_samples"])
        self.wall_before = float(checkpoint["run_attrs"].get("wall_seconds", 0.0))
        self.cpu_before = float(checkpoint["run_attrs"].get("cpu_seconds", 0.0))
        for k in self.total:
            if k not in ("ff", "uu") and "acc_total_" + k not in arrays:
                # a checkpoint written before this sum (the pressure, the mesh's area
                # scale) was accumulated: its mean is unknown (NaN), the spectra are not
                self.total[k][...] = self.block[k][...] = np.nan
                continue
            self.total[k][...] = arrays.pop("acc_total_" + k)
            self.block[k][...] = arrays.pop("acc_block_" + k)
        self.solver.set_state(arrays, attrs)

    def checkpoint(self):
        arrays, attrs = self.solver.state()
        arrays = dict(arrays)
        for k in self.total:
            arrays["acc_total_" + k] = self.total[k]
            arrays["acc_block_" + k] = self.block[k]
        attrs = dict(attrs, step=self.step, n_samples=self.n_samples)
        return {"arrays": arrays, "attrs": attrs}

    def running_means(self):
        """(ff, uu, mean pressure) of all samples so far (zeros and NaN before any)."""
        if not self.n_samples:
            return 0.0, 0.0, float("nan")
        both = {k: self.total[k] + self.block[k] for k in self.total}
        ff, uu = self.solver.full_spectra(both, self.n_samples)
        return ff, uu, float(both["pressure"][0] / self.n_samples)

    def scalar_means(self):
        """{"means/NAME": (1,) mean} of the further (1,) sums of the accumulator."""
        if not self.n_samples:
            return {}
        return {"means/" + k: (self.total[k] + self.block[k]) / self.n_samples
                for k in self.total if k not in ("ff", "uu", "pressure")}

    def flush(self, reason="periodic", status="running", event=None, scene_text=None):
        """One atomic commit of everything done so far (scene_text: a new scene text for
        the file, e.g. a resume's larger [run] steps)."""
        wall = self.wall_before + time.perf_counter() - self.t0
        cpu = self.cpu_before + time.process_time() - self.cpu0
        ff, uu, pressure = self.running_means()
        self.writer.flush(ff, uu, self.n_samples, self.new_blocks, self.checkpoint(), wall,
                          cpu_time=cpu, reason=reason, status=status, event=event,
                          pressure=pressure, scene_text=scene_text,
                          datasets={**getattr(self.solver, "run_datasets", dict)(),
                                    **self.scalar_means()})
        self.new_blocks.clear()
        self.last_flush = time.perf_counter()

    def fail(self, problem, bar):
        """Blow-up: the file keeps the last good checkpoint, its status says why."""
        bar.close()
        message = (f"numerical failure at step {self.step}: {problem}; the file keeps the "
                   "last good checkpoint")
        self.writer.discard_snapshots()
        self.writer.mark("failed", message, event=_event("failed", self.step))
        raise NumericalFailure(message)

    # --- stepping ------------------------------------------------------------------------
    def sample(self, bar):
        """Accumulate one sample; close a block when it is full."""
        r = self.scene.run
        self.solver.accumulate(self.block)
        self.n_samples += 1
        if self.n_samples % r.block_samples == 0:
            problem = self.solver.check()
            if problem:
                self.fail(problem, bar)
            ff, uu = self.solver.full_spectra(self.block, r.block_samples)
            self.new_blocks.append((ff, uu, self.block["pressure"][0] / r.block_samples))
            _add(self.total, self.block)
            _zero(self.block)

    def periodic_checks(self, bar, signals, should_stop, out_path):
        """Every check_every steps: progress, blow-up test, signals, wall-time checkpoint."""
        bar.update(self.step - bar.n)
        problem = self.solver.check()
        if problem:
            self.fail(problem, bar)
        stop = signals.received or (should_stop() if should_stop else None)
        if stop:
            signum = stop if isinstance(stop, signal.Signals) else signal.SIGTERM
            name = signum.name if isinstance(stop, signal.Signals) else "stop requested"
            self.flush("signal", status="interrupted", event=_event(name, self.step))
            bar.close()
            raise Interrupted(f"{name} at step {self.step}: checkpoint written to "
                              f"{out_path}; continue with --resume", signum)
        if time.perf_counter() - self.last_flush > self.scene.run.checkpoint_seconds:
            self.flush("periodic")

    def advance(self, out_path, progress, should_stop, signals):
        r = self.scene.run
        total_steps = r.equilibrate + r.steps
        bar = None  # started after the first step, which may compile: an honest ETA
        while self.step < total_steps:
            if bar is None:
                with CompileNotice(r.method, enabled=progress):
                    self.solver.step()
                    self.solver.accumulate(self.solver.new_accumulator())  # scratch
                    self.solver.check()  # compiles the sampling kernels too
                bar = _progress_bar(total_steps, self.step, progress)
            else:
                self.solver.step()
            self.step += 1
            production = self.step - r.equilibrate
            if production > 0 and production % r.sample_every == 0:
                self.sample(bar)
            if r.snapshot_every and production > 0 and production % r.snapshot_every == 0:
                self.writer.append_snapshot(self.solver.snapshot(), self.step)
            if self.step % r.check_every == 0 or self.step == total_steps:
                self.periodic_checks(bar, signals, should_stop, out_path)
            if r.checkpoint_steps and self.step % r.checkpoint_steps == 0 and (
                    self.step < total_steps):
                self.flush("periodic")
        if bar is None:  # nothing left to do (a finished run resumed)
            bar = _progress_bar(total_steps, self.step, progress)
        self.flush("end", status="done")
        bar.close()
        return self.step


def _progress_bar(total_steps, initial, progress):
    return tqdm(total=total_steps, initial=initial, disable=not progress, unit="step",
                mininterval=1.0, file=sys.stderr, dynamic_ncols=True)


class CompileNotice:
    """Within `with` (building a solver, its first step and a scratch sample): if it
    lasts longer than `after` seconds, numba is compiling the kernels (a fresh install or
    an emptied numba cache). Say so on stderr, once per process, with the typical time
    (README, "First run": the method's `compile_seconds`); the progress bar starts
    after it."""

    announced = False

    def __init__(self, method, enabled=True, after=2.0, stream=None):
        self.method, self.enabled, self.after = method, enabled, after
        self.stream = stream or sys.stderr

    def _show(self):
        if CompileNotice.announced:
            return
        CompileNotice.announced = True
        method = REGISTRY.get(self.method)
        typical = method.compile_seconds if method else None  # CPU seconds (README)
        about = f", ~{typical} s" if typical else ""
        print(f"oddmem: compiling numba kernels (first run only{about})...",
              file=self.stream, flush=True)

    def __enter__(self):
        self._timer = threading.Timer(self.after, self._show)
        self._timer.daemon = True
        if self.enabled:
            self._timer.start()
        return self

    def __exit__(self, *exc):
        self._timer.cancel()
        if self.enabled:
            self._timer.join()


def _event(kind, step):
    return {"kind": kind, "step": int(step), "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "host": socket.gethostname(), "pid": os.getpid()}


def sampling_warning(scene):
    """Refuse (SceneError) a run that would take no sample; a warning line (or None)
    where it takes fewer than FEW_SAMPLES or fewer than one block."""
    r = scene.run
    n_samples = r.steps // r.sample_every
    if r.steps == 0:
        raise SceneError("[run] steps", "must be > 0: a run with no production steps "
                         "takes no sample")
    if n_samples == 0:
        raise SceneError("[run] sample_every", f"must be <= [run] steps = {r.steps} (got "
                         f"{r.sample_every}): no sample would be taken")
    if n_samples < max(FEW_SAMPLES, r.block_samples):
        blocks = n_samples // r.block_samples
        return (f"only {n_samples} samples ([run] steps / sample_every) in {blocks} "
                f"blocks of {r.block_samples}: spectra will be noisy"
                + ("" if blocks else " and have no error bars"))
    return None


def snapshot_warning(scene):
    """A warning line where `[run] snapshot_every` (production steps between field
    snapshots) exceeds `[run] steps`: the run would write no snapshot. None otherwise."""
    r = scene.run
    if r.snapshot_every > r.steps:
        return (f"[run] snapshot_every = {r.snapshot_every} > [run] steps = {r.steps} "
                "(both count production steps): no snapshot will be written")
    return None


def preflight(scene, out_path, resume=False):
    """The checks of a run before anything is built or written: the output path, what a
    run file can store (seed), and (fresh runs) that samples will be taken. Raises
    SceneError / InputError; returns the warning lines (few samples, no snapshot)."""
    check_output_path(run_file_path(out_path), exists_ok=True)
    check_storable(scene)
    found = [snapshot_warning(scene)]
    if not resume:  # a resumed file has its samples
        found.append(sampling_warning(scene))
    return [w for w in found if w]


def run(solver, scene, out_path, resume=False, progress=True, log=print, lock=True,
        should_stop=None):
    """Drive `solver` for scene.run.equilibrate + scene.run.steps steps, writing out_path.

    resume: continue out_path from its last good commit (its previous commit if the file
    is damaged). A symbolic link out_path stands for the file it leads to (created if
    the link dangles; store.run_file_path). lock: hold `out_path.lock` (of that file)
    so no second process writes the same file.
    should_stop: optional callable polled every check_every steps; true = checkpoint and
    raise Interrupted (used by sweeps). Returns the number of steps done. Raises
    NumericalFailure / Interrupted / store.RunLocked / store.RunFileDamaged /
    store.SceneMismatch / store.StorageError, and SceneError (before writing anything)
    for a run that would take no sample or that a run file cannot store.
    """
    if not isinstance(solver, Solver):
        raise TypeError(f"{type(solver).__name__} does not implement oddmem.solvers.Solver")
    out_path = run_file_path(out_path)  # a link: lock and write the file it leads to
    for warning in preflight(scene, out_path, resume):
        log(f"oddmem: {warning}", file=sys.stderr)
    if lock:
        with run_lock(out_path, wait=False):
            return _signalled_run(solver, scene, out_path, resume, progress, log,
                                  should_stop)
    return _signalled_run(solver, scene, out_path, resume, progress, log, should_stop)


def _signalled_run(*args):
    """_run with SIGINT/SIGTERM recorded from before the run file is created, so that a
    signal in the start-up window is answered at the first check (checkpoint, exit
    130/143) instead of killing the process with its default action."""
    with SignalFlag() as signals:
        return _run(*args, signals)


def _run(solver, scene, out_path, resume, progress, log, should_stop, signals):
    r = scene.run
    if resume:
        try:
            writer, checkpoint = RunWriter.open_for_resume(
                out_path, log=lambda msg: log(msg, file=sys.stderr))
        except NoCheckpointYet:  # killed between creating the file and its first commit
            log(f"oddmem: {out_path} has no checkpoint yet; starting it afresh",
                file=sys.stderr)
            return _run(solver, scene, out_path, False, progress, log, should_stop, signals)
        check_resume_scene(out_path, checkpoint["scene"], scene)
        loop = _Loop(solver, scene, writer, log)
        loop.restore(checkpoint)
        event = dict(_event("resume", loop.step), threads=r.threads, steps=r.steps)
        # records the resume; the state is unchanged. The file's scene becomes the one
        # resumed with where its values differ (only RERUN_MAY_CHANGE keys can: a new
        # target [run] steps), so it says what the file holds and reproduces it
        changed = parse_scene(checkpoint["scene"]) != scene
        loop.flush("resume", event=event, scene_text=scene.text if changed else None)
    else:
        writer = RunWriter.create(out_path, scene, solver.qx, solver.qy, solver.area,
                                  r.sample_every * solver.dt, r.threads)
        loop = _Loop(solver, scene, writer, log)
        loop.flush("start")  # the initial state is the first good checkpoint
    return loop.advance(out_path, progress, should_stop, signals)
