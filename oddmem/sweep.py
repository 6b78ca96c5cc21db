"""`oddmem sweep SWEEP.toml`: one base scene, a table and/or grid of parameters, one run
file per point, one index of all points; executed on Dask distributed.

Format (docs/production.md):

    [sweep]
    base = "scene.toml"      # or an inline [base] table (with [base.model], ...)
    name = "tableS1"         # prefix of the run files (default: the sweep file's stem)
    out = "tableS1"          # directory of run files and index (default: the name)
    threads = 1              # threads per point (default: cores // workers)
    retries = 2              # Dask retries of a point that raised
    fit = false              # add compare's exponent fit to the index

    [grid]                   # cartesian product; last key varies fastest
    "noise.kT" = [0.5, 1.0]
    model = {K_odd = [0.0, 2.0]}     # nested tables mean the same as dotted keys

    [[point]]                # explicit rows (a table); with a [grid], rows x grid
    "model.A_odd" = 1.0

Point i (in that order) gets `run.stream = i` unless it sets `run.stream` itself, so all
points draw independent streams of the same seed (oddmem.rng). Its file is
OUT/NAME-iiii.h5, its row is in OUT/NAME-index.csv and OUT/NAME-index.json (written
atomically after every finished point).

Rerunning a sweep runs only points whose file is missing or unfinished (a killed point
resumes from its checkpoint); a worker that dies mid-point is retried by the scheduler
and resumes the same way. A lock per run file (oddmem.store.run_lock) guarantees no
point is written by two processes at once.
"""
from __future__ import annotations

import copy
import csv
import io
import itertools
import json
import logging
import math
import os
import signal
import sys
import time
import tomllib
import uuid
from dataclasses import dataclass, field

from compare import reports

from . import driver, solvers
from .errors import EXIT_FAILED_POINTS, InputError, Interrupted, NumericalFailure
from .methods import method_of
from .paths import check_writable_folder
from .scene import SCHEMA, SceneError, build_scene, parse_scene, toml_text
from .store import (THREAD_ENV, RunFileDamaged, rerun_invariant, run_lock, run_status,
                    write_text_atomic)

SWEEP_KEYS = {"base", "name", "out", "threads", "retries", "fit"}
FIT_KEYS = ("eta", "eta_u", "u1u2", "tension")
FIT_EXPONENT_FIELDS = ("error_kind", "scaled_by_chi2", "chi2_scale", "predicted_window", "z")
FIT_CSV_EXTRA = ("eta_predicted_window", "eta_z", "eta_error_kind", "relaxation_times")
STOP_POLL_SECONDS = 2.0
SCHEDULER_CONNECT_SECONDS = 5.0   # bounded wait for `--scheduler ADDR` to answer


class SweepError(InputError):
    """Invalid sweep file (exit 2): `oddmem: sweep: <key>: <what is wrong>`."""

    prefix = "sweep: "


@dataclass
class Point:
    """One sweep point: its id, the parameters it sets, its validated scene, its file."""
    id: int
    params: dict
    scene_text: str
    path: str

    @property
    def scene(self):
        return parse_scene(self.scene_text)


@dataclass
class Sweep:
    path: str
    name: str
    out_dir: str
    threads: int | None
    retries: int
    fit: bool
    points: list = field(default_factory=list)

    @property
    def index_base(self):
        return os.path.join(self.out_dir, f"{self.name}-index")


# --- reading the sweep file --------------------------------------------------------------
def flatten(table, prefix=""):
    """{'model': {'K_odd': [..]}, 'noise.kT': [..]} -> {'model.K_odd': .., 'noise.kT': ..}"""
    flat = {}
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, path + "."))
        else:
            flat[path] = value
    return flat


def check_key_path(path, where):
    """A key path 'section.key' of the scene schema."""
    parts = path.split(".")
    if len(parts) != 2 or parts[0] not in SCHEMA or parts[1] not in SCHEMA[parts[0]]:
        raise SweepError(f"{where} {path!r}", "not a scene key path 'section.key' "
                         "(for example 'noise.kT')")


def parameter_rows(raw):
    """The list of parameter dicts: [[point]] rows x [grid] cartesian product."""
    grid = flatten(raw.get("grid", {}))
    for key, values in grid.items():
        check_key_path(key, "[grid]")
        if not isinstance(values, list) or not values:
            raise SweepError(f"[grid] {key!r}", "must be a non-empty list")
    rows = [flatten(p) for p in raw.get("point", [])] or [{}]
    for row in rows:
        for key in row:
            check_key_path(key, "[[point]]")
    combos = [dict(zip(grid, values)) for values in itertools.product(*grid.values())]
    table = [dict(row, **combo) for row in rows for combo in combos]
    if table == [{}]:
        raise SweepError("[grid]/[[point]]", "no points: give a [grid] and/or [[point]] tables")
    return table


def base_scene_data(raw, sweep_dir):
    """(data, text) of the base scene: the file `[sweep] base` or the inline [base]."""
    spec = raw.get("sweep", {})
    if "base" in spec and "base" in raw:
        raise SweepError("base", "give either [sweep] base = FILE or a [base] table")
    if "base" in raw:
        return raw["base"]
    if "base" not in spec:
        raise SweepError("base", "missing: [sweep] base = \"scene.toml\" or [base]")
    path = os.path.join(sweep_dir, spec["base"])
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as err:
        raise SweepError(f"base {spec['base']!r}",
                         f"cannot read ({err.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise SweepError(f"base {spec['base']!r}", f"not a valid TOML scene file ({err})") from None


def set_key(data, path, value):
    section, key = path.split(".")
    data.setdefault(section, {})[key] = value


def point_scene_text(base, params, point_id, threads, label):
    """Validated TOML text of one point: base + params, its stream and its threads."""
    data = copy.deepcopy(base)
    data.setdefault("run", {})
    for path, value in params.items():
        set_key(data, path, value)
    if "run.stream" not in params:
        data["run"]["stream"] = point_id
    if threads is not None:
        data["run"]["threads"] = threads
    where = ", ".join(f"{k} = {v!r}" for k, v in params.items())
    text = toml_text(data, header=f"{label} point {point_id}: {where}")
    try:
        build_scene(data, text=text)
    except SceneError as err:
        raise InputError(f"sweep point {point_id} ({where})", str(err)) from None
    return text


def cores():
    """Cores this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def default_threads(workers, scheduler=False):
    """Threads per point so that the concurrent points fill, not oversubscribe, the
    cores: cores // workers for the embedded cluster (default workers: one per core),
    all cores when serial (workers = 0), 1 on an external scheduler."""
    if scheduler:
        return 1
    if workers == 0:
        return cores()
    return max(1, cores() // (workers or cores()))


def load_sweep(path, workers=None, scheduler=False):
    """Parse and validate a sweep file and all its points (SceneError on any problem)."""
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except OSError as err:
        raise InputError(str(path), f"cannot read sweep file ({err.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise InputError(str(path), f"not a valid TOML sweep file ({err})") from None
    for section in raw:
        if section not in ("sweep", "base", "grid", "point"):
            raise SweepError(f"[{section}]", "unknown section (allowed: sweep, base, "
                             "grid, point)")
    spec = raw.get("sweep", {})
    for key in spec:
        if key not in SWEEP_KEYS:
            raise SweepError(f"[sweep] {key}",
                             f"unknown key (allowed: {', '.join(sorted(SWEEP_KEYS))})")
    sweep_dir = os.path.dirname(os.path.abspath(path))
    name = spec.get("name", os.path.splitext(os.path.basename(path))[0])
    out_dir = os.path.join(sweep_dir, spec.get("out", name))
    threads = spec.get("threads")
    if threads is not None and (not isinstance(threads, int) or threads < 1):
        raise SweepError("[sweep] threads", "must be an integer >= 1")
    sweep = Sweep(path=str(path), name=name, out_dir=out_dir, threads=threads,
                  retries=int(spec.get("retries", 2)), fit=bool(spec.get("fit", False)))
    base = base_scene_data(raw, sweep_dir)
    per_point = threads if threads is not None else default_threads(workers, scheduler)
    for i, params in enumerate(parameter_rows(raw)):
        text = point_scene_text(base, params, i, per_point, f"sweep {name}")
        sweep.points.append(Point(i, params, text,
                                  os.path.join(out_dir, f"{name}-{i:04d}.h5")))
    return sweep


# --- the state of a point on disk --------------------------------------------------------
def comparable(scene):
    """A scene's values a rerun must keep: store.rerun_invariant, the one definition a
    resume (store.check_resume_scene) uses too."""
    return rerun_invariant(scene)


def point_state(point):
    """What running `point` means now: 'run' (fresh), 'resume', 'skip' (done or failed
    numerically) or 'mismatch' (its file holds another scene), with the file status."""
    status = run_status(point.path)
    if status["status"] in ("missing", "damaged"):
        return "run", status
    try:
        same = comparable(parse_scene(status["scene"])) == comparable(point.scene)
    except SceneError:
        same = False
    if not same:
        return "mismatch", status
    scene = point.scene
    total = scene.run.equilibrate + scene.run.steps
    if status["status"] == "failed":
        return "skip", status
    if status["status"] == "done" and status["steps_done"] >= total:
        return "skip", status
    return "resume", status


# --- running one point (on a Dask worker, or in this process) ----------------------------
def thread_environment(threads):
    """Environment of a worker process whose points use `threads` threads each."""
    return {k: str(threads) for k in THREAD_ENV}


def _stop_flag(event_name, poll_seconds=STOP_POLL_SECONDS):
    """A should_stop callable that polls a Dask Event (at most every poll_seconds), or
    None."""
    if not event_name:
        return None
    from distributed import Event
    event, last = Event(event_name), [time.monotonic() - poll_seconds]

    def should_stop():
        now = time.monotonic()
        if now - last[0] < poll_seconds:
            return False
        last[0] = now
        return event.is_set()
    return should_stop


def simulate(point, resume, should_stop):
    """Run or resume the point's simulation; returns (status, exit code, message)."""
    scene = point.scene
    solver = solvers.build(scene)
    try:
        try:
            driver.run(solver, scene, point.path, resume=resume, progress=False,
                       lock=False, should_stop=should_stop)
        except RunFileDamaged:  # nothing readable to resume: start the point afresh
            driver.run(solver, scene, point.path, resume=False, progress=False,
                       lock=False, should_stop=should_stop)
    except NumericalFailure as err:
        return "failed", 3, str(err)
    except Interrupted as err:
        return "interrupted", err.exit_code, str(err)
    return "done", 0, ""


def run_point(point, fit=False, stop_event=None, should_stop=None):
    """The task of one point: under the file's lock, skip it if done, else run or
    resume it; returns its index row. The sweep's stop request comes from the Dask
    Event `stop_event` (on a worker) or from `should_stop` (in the sweep's process)."""
    os.makedirs(os.path.dirname(point.path), exist_ok=True)
    if stop_event and _stop_flag(stop_event, poll_seconds=0)():
        return pending_row(point)  # the sweep was stopped before this point started
    if should_stop is not None and should_stop():
        return pending_row(point)
    with run_lock(point.path, wait=True):
        action, status = point_state(point)
        if action == "mismatch":
            return index_row(point, "failed", 2, message="file holds another scene")
        if action == "skip":
            return summarize(point, fit)
        state, code, message = simulate(point, action == "resume",
                                        should_stop or _stop_flag(stop_event))
    if state != "done":
        return progress_row(point, state, code, message)
    return summarize(point, fit)


# --- the index ---------------------------------------------------------------------------
def index_row(point, status, exit_code, steps=0, wall=0.0, message="", fit=None):
    row = {"id": point.id, "file": os.path.basename(point.path), "status": status,
           "exit_code": exit_code, "steps": steps, "wall_s": round(float(wall), 3),
           "params": dict(point.params), "message": message}
    if fit is not None:
        row["fit"] = fit
    return row


def progress_row(point, status, exit_code, message=""):
    """The row of a point that is not done (interrupted, failed, pending) with the steps
    and wall seconds its file holds so far (0 without a file)."""
    held = run_status(point.path)
    return index_row(point, status, exit_code, steps=held["steps_done"],
                     wall=held.get("wall_seconds", 0.0), message=message)


def fit_summary(path):
    """compare's exponent fit of a finished file: {key: {value, error, at_bound}} (the
    exponents also with error_kind, predicted_window and z, as `oddmem fit` gives them)
    and relaxation_times (T / tau_f of the window's slowest mode), or an error.
    at_bound: the value sits at a fit bound (compare.fit.EXPONENT_BOUNDS), so it and its
    error say nothing about the exponent."""
    try:
        _, res = reports.fit_report(path)
        out = {k: {"value": float(res[k]["value"]), "error": float(res[k]["error"]),
                   "at_bound": bool(res[k].get("at_bound", False))}
               for k in FIT_KEYS}
        for k in FIT_KEYS:
            out[k].update({f: res[k][f] for f in FIT_EXPONENT_FIELDS if f in res[k]})
        out["relaxation_times"] = float(res["relaxation_times"]["value"])
        return out
    except Exception as err:  # a failed fit must not fail the sweep
        return {"error": f"{type(err).__name__}: {err}"}


def summarize(point, fit=False):
    """The index row of a point from its file."""
    status = run_status(point.path)
    code = {"done": 0, "failed": 3}.get(status["status"], 1)
    row = index_row(point, status["status"], code, steps=status["steps_done"],
                    wall=status.get("wall_seconds", 0.0), message=status.get("message", ""))
    if fit and status["status"] == "done":
        row["fit"] = fit_summary(point.path)
    return row


def pending_row(point):
    return progress_row(point, "pending", "")


def csv_text(rows, param_keys, fit):
    """The index as CSV: one row per point, parameters and fit results as columns."""
    columns = ["id", "file", "status", "exit_code", "steps", "wall_s"] + list(param_keys)
    if fit:
        columns += [f"{k}{suffix}" for k in FIT_KEYS for suffix in ("", "_err", "_at_bound")]
        columns += list(FIT_CSV_EXTRA)
    columns.append("message")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    for row in rows:
        flat = {k: row[k] for k in ("id", "file", "status", "exit_code", "steps", "wall_s",
                                    "message")}
        flat.update({k: row["params"].get(k, "") for k in param_keys})
        for k in FIT_KEYS if fit else ():
            got = row.get("fit", {}).get(k, {})
            flat[k], flat[f"{k}_err"] = got.get("value", ""), got.get("error", "")
            flat[f"{k}_at_bound"] = got.get("at_bound", "")
        if fit:
            got = row.get("fit", {})
            eta = got.get("eta", {})
            flat.update(eta_predicted_window=eta.get("predicted_window", ""),
                        eta_z=eta.get("z", ""), eta_error_kind=eta.get("error_kind", ""),
                        relaxation_times=got.get("relaxation_times", ""))
        if fit and "error" in row.get("fit", {}):
            flat["message"] = (flat["message"] + " fit: " + row["fit"]["error"]).strip()
        w.writerow(flat)
    return buf.getvalue()


def write_index(sweep, rows):
    """OUT/NAME-index.csv and .json, each replaced atomically."""
    rows = sorted(rows.values(), key=lambda r: r["id"])
    keys = list(dict.fromkeys(k for p in sweep.points for k in p.params))
    write_text_atomic(sweep.index_base + ".csv", csv_text(rows, keys, sweep.fit))
    doc = {"sweep": os.path.abspath(sweep.path), "name": sweep.name,
           "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "points": rows}
    write_text_atomic(sweep.index_base + ".json", json.dumps(_finite(doc), indent=1,
                                                             allow_nan=False))


def _finite(x):
    """JSON-safe copy: NaN and infinities (a fit without a result) become null."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


# --- executing -------------------------------------------------------------------------
def plan_ffts_once(points):
    """Build each distinct configuration that a method sets up once (its `warm_up_key`;
    spectral: FFTW's measured plans) here, so that it lands in the cache that all local
    workers load (same plans = same bits)."""
    seen = set()
    for point in points:
        scene = point.scene
        key = method_of(scene).warm_up_key(scene)
        if key is None:
            continue
        key = (scene.run.method, key)
        if key not in seen:
            seen.add(key)
            solvers.construct(scene)  # plans only; the points are validated when they run


def execute_serial(sweep, todo, rows, log, signals):
    """Run the points one after another in this process (`--workers 0`); a signal
    (recorded by `signals`, a driver.SignalFlag) stops the running point at its next
    check (checkpointed, 'interrupted') and leaves the rest pending."""
    for point in todo:
        if signals.received:
            return signals.received
        row = run_point(point, sweep.fit, should_stop=lambda: signals.received)
        record(sweep, rows, point, row, log, len(todo))
        if row["status"] == "interrupted":
            return signals.received or signal.Signals(row["exit_code"] - 128)
    return signals.received


def local_cluster(workers, threads):
    """An embedded Dask LocalCluster: `workers` processes, one task each, BLAS/numba
    threads limited to the points' threads."""
    from distributed import LocalCluster
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                        dashboard_address=":0", env=thread_environment(threads),
                        silence_logs=logging.ERROR)


def execute_dask(sweep, todo, rows, client, log, signals):
    """Submit every point (retries on errors; the scheduler reschedules points of dead
    workers), record each as it completes; on SIGINT/SIGTERM (recorded by `signals`)
    ask running points to checkpoint and stop. Returns the signal received, or None."""
    from distributed import Event, as_completed
    if signals.received:
        return signals.received
    token = uuid.uuid4().hex[:8]
    stop = Event(f"oddmem-stop-{token}", client=client)
    futures = {client.submit(run_point, p, sweep.fit, stop.name, pure=False,
                             retries=sweep.retries, key=f"oddmem-{sweep.name}-{p.id}-{token}"):
               p for p in todo}
    completed = as_completed(futures)
    while not completed.is_empty():
        for future in completed.next_batch(block=False):
            record(sweep, rows, futures[future], future_row(future, futures[future]),
                   log, len(todo))
        if signals.received:
            log(f"oddmem sweep: {signals.received.name}; running points checkpoint "
                "and stop ...")
            stop.set()
            for future, point in futures.items():
                if rows[point.id]["status"] == "pending":
                    record(sweep, rows, point, future_row(future, point, timeout=300),
                           log, len(todo))
            return signals.received
        time.sleep(0.1)
    return None


def record(sweep, rows, point, row, log, n):
    """Put a finished point's row into the index on disk and say so."""
    rows[point.id] = row
    write_index(sweep, rows)
    log_row(log, row, n)


def future_row(future, point, timeout=None):
    """The row a finished future stands for (an error after all retries = failed)."""
    try:
        return future.result(timeout=timeout)
    except Exception as err:
        return progress_row(point, "failed", 1, message=f"{type(err).__name__}: {err}")


def log_row(log, row, n):
    log(f"oddmem sweep: point {row['id']} {row['status']} "
        f"({row['steps']} steps, {row['wall_s']:.1f} s) of {n} to run")


def connect(args, threads):
    """(client, cluster): to `--scheduler` (InputError if it does not answer within
    SCHEDULER_CONNECT_SECONDS) or to a new embedded LocalCluster."""
    from distributed import Client
    if args.scheduler:
        try:
            return Client(args.scheduler, timeout=SCHEDULER_CONNECT_SECONDS), None
        except (OSError, TimeoutError, ValueError) as err:
            raise InputError("--scheduler", f"cannot reach a Dask scheduler at "
                             f"{args.scheduler!r} within {SCHEDULER_CONNECT_SECONDS:g} s "
                             f"({type(err).__name__}: {err})") from None
    cluster = local_cluster(args.workers or cores(), threads)
    return Client(cluster), cluster


def existing_rows(sweep):
    """Index rows of all points from their files before anything runs; refuses a sweep
    whose files hold other scenes (exit 2)."""
    rows, todo = {}, []
    for point in sweep.points:
        action, status = point_state(point)
        if action == "mismatch":
            raise InputError(point.path, f"sweep point {point.id}: the file holds another "
                             "scene; move it away or restore the sweep's parameters")
        if action == "skip":
            rows[point.id] = summarize(point)
        else:
            rows[point.id] = pending_row(point)
            todo.append(point)
    return rows, todo


def check_workers(workers):
    """`--workers`: None (one per core), 0 (serial, in this process) or a positive count."""
    if workers is not None and workers < 0:
        raise InputError("--workers", f"must be >= 0 (0 runs the points in this process, "
                         f"N > 0 starts N local workers; got {workers})")


def prepare_out_dir(sweep):
    """Create the sweep's output folder and prove it writable (InputError naming it)."""
    check_writable_folder(sweep.out_dir, f"[sweep] out {sweep.out_dir}", create=True)


def run_sweep(sweep, args, log=print):
    """Run the sweep's missing and unfinished points; returns the exit code. Bad
    `--workers`, an unreachable `--scheduler` or an unwritable `out` are refused before
    anything is written. SIGINT or SIGTERM at any moment (start-up included) stops it:
    running points checkpoint, the index says which are interrupted or pending, exit
    130/143; a rerun resumes them."""
    check_workers(args.workers)
    with driver.SignalFlag() as signals:
        client = connect(args, None)[0] if args.scheduler else None
        try:
            prepare_out_dir(sweep)
            return _run_sweep(sweep, args, log, signals, client)
        finally:
            if client is not None:
                client.close()


def _run_sweep(sweep, args, log, signals, client):
    rows, todo = existing_rows(sweep)
    if sweep.fit:
        for point in sweep.points:
            if point not in todo and rows[point.id]["status"] == "done":
                rows[point.id]["fit"] = fit_summary(point.path)
    write_index(sweep, rows)
    log(f"oddmem sweep: {len(sweep.points)} points, {len(sweep.points) - len(todo)} "
        f"already finished, {len(todo)} to run")
    stopped = None
    if todo and args.workers == 0 and client is None:
        stopped = execute_serial(sweep, todo, rows, log, signals)
    elif todo and client is not None:
        plan_ffts_once(todo)
        stopped = execute_dask(sweep, todo, rows, client, log, signals)
    elif todo:
        plan_ffts_once(todo)
        client, cluster = connect(args, todo[0].scene.run.threads)
        try:
            stopped = execute_dask(sweep, todo, rows, client, log, signals)
        finally:
            client.close()
            cluster.close()
    write_index(sweep, rows)
    code = exit_code(rows.values(), log, sweep)
    if stopped:
        log("oddmem sweep: stopped; rerun the same command to continue")
        return 128 + int(stopped)
    return code


def exit_code(rows, log, sweep):
    """0 when every point is done, else 1; says which points are not done."""
    bad = [r for r in rows if r["status"] != "done"]
    if not bad:
        log(f"oddmem sweep: all points done; index {sweep.index_base}.csv")
        return 0
    log(f"oddmem sweep: {len(bad)} point(s) not done: "
        + ", ".join(f"{r['id']} ({r['status']})" for r in bad)
        + f"; index {sweep.index_base}.csv")
    return EXIT_FAILED_POINTS


def main(args):
    """Entry point of `oddmem sweep SWEEP [--scheduler ADDR] [--workers N]`."""
    check_workers(args.workers)
    sweep = load_sweep(args.sweep, workers=args.workers, scheduler=bool(args.scheduler))
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    return run_sweep(sweep, args, log)
