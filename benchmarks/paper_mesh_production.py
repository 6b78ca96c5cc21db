"""Run points of the shipped mesh paper sweeps in a priority order, serially, until a
deadline (issue 15; docs/validation/paper_mesh_runs.md).

    python benchmarks/paper_mesh_production.py RUNS DEADLINE_UTC SWEEP:ids [SWEEP:ids ...]
    e.g. ... /work/runs/paper/mesh 05:33 fig3:0,1 fig2:2,1 fig3:3,4,5,6

RUNS holds copies of fig2_mesh.toml / fig3_mesh.toml (copied from the package if
missing), so their points write RUNS/fig2/... and RUNS/fig3/... exactly as
`oddmem sweep RUNS/figN_mesh.toml --workers 0` would: the same point scenes, files and
indexes, so a later `oddmem sweep` of the same file resumes or skips them. At the
deadline the running point checkpoints ('interrupted', resumable) and the rest stay
pending.
"""
import datetime as dt
import shutil
import sys
from importlib.resources import files

from oddmem.driver import SignalFlag
from oddmem.sweep import (existing_rows, load_sweep, prepare_out_dir, record, run_point,
                          write_index)


def deadline_flag(hhmm, signals):
    now = dt.datetime.now(dt.timezone.utc)
    h, m = map(int, hhmm.split(":"))
    end = now.replace(hour=h, minute=m, second=0, microsecond=0)
    return lambda: signals.received or dt.datetime.now(dt.timezone.utc) >= end


def main(argv):
    runs, hhmm, order = argv[0], argv[1], argv[2:]
    sweeps = {}
    for item in order:
        name = item.split(":")[0]
        if name not in sweeps:
            path = f"{runs}/{name}_mesh.toml"
            try:
                open(path).close()
            except FileNotFoundError:
                shutil.copy(str(files("oddmem") / "sweeps" / "paper" / f"{name}_mesh.toml"),
                            path)
            sweep = load_sweep(path, workers=0)
            prepare_out_dir(sweep)
            rows, _ = existing_rows(sweep)
            write_index(sweep, rows)
            sweeps[name] = (sweep, rows)
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    with SignalFlag() as signals:
        stop = deadline_flag(hhmm, signals)
        for item in order:
            name, ids = item.split(":")
            sweep, rows = sweeps[name]
            for i in map(int, ids.split(",")):
                if stop():
                    log(f"paper_mesh_production: stopped before {name}:{i}")
                    return 0
                point = sweep.points[i]
                log(f"paper_mesh_production: {name}:{i} {point.params} start "
                    f"{dt.datetime.now(dt.timezone.utc):%H:%M:%S}")
                row = run_point(point, should_stop=stop)
                record(sweep, rows, point, row, log, len(sweep.points))
                write_index(sweep, rows)
                if row["status"] == "interrupted":  # a signal (the run's own handler
                    log("paper_mesh_production: stopped")  # took it) or the deadline
                    return 0
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
