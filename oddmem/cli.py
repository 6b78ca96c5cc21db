"""`oddmem` command line (DESIGN.md 4.3). Exit codes: 0 ok, 2 invalid input, 3 numerical
failure, 4 the run file could not be written (disk full, file-size limit), 130/143
interrupted by SIGINT/SIGTERM after writing a checkpoint (oddmem.errors)."""
from __future__ import annotations

import argparse
import os
import sys

from .scene import SceneError, load_scene

from .errors import EXIT_INPUT, EXIT_OK


def make_solver(scene):
    """The solver object for scene.run.method (imported lazily: neither imports the other)."""
    if scene.run.method == "spectral":
        from spectral.solver import SpectralSolver
        return SpectralSolver(scene)
    from mesh.solver import MeshSolver
    return MeshSolver(scene)


def scene_path(name):
    """A scene file, or the name of a scene shipped with oddmem (oddmem/scenes/NAME.toml)."""
    if os.path.exists(name):
        return name
    bundled = os.path.join(os.path.dirname(__file__), "scenes", f"{name}.toml")
    return bundled if os.path.exists(bundled) else name


def _one_line_warnings(format_warning):
    """oddmem's own warnings (their text starts with 'oddmem: ') as that one line."""
    def fmt(message, category, filename, lineno, line=None):
        text = str(message)
        if text.startswith("oddmem: "):
            return text + "\n"
        return format_warning(message, category, filename, lineno, line)
    return fmt


def _report(command):
    """Run `command(args)`; an OddmemError becomes its one line on stderr and its exit
    code (2 input, 3 blow-up, 4 storage, 130/143 interrupted)."""
    def call(args):
        import warnings
        from .errors import OddmemError, exit_code_for
        if not getattr(warnings.formatwarning, "oddmem", False):
            warnings.formatwarning = _one_line_warnings(warnings.formatwarning)
            warnings.formatwarning.oddmem = True
        try:
            return command(args)
        except OddmemError as err:
            print(f"oddmem: {err}", file=sys.stderr)
            return exit_code_for(err)
    return call


@_report
def cmd_run(args):
    from .driver import run, sampling_warning
    from .limits import accuracy_note, dt_warning
    from .store import check_output_path, check_storable
    scene = load_scene(scene_path(args.scene)).with_run(steps=args.steps, seed=args.seed)
    out = args.out or os.path.splitext(os.path.basename(args.scene))[0] + ".h5"
    check_output_path(out, exists_ok=True)
    if args.resume and not (os.path.exists(out) or os.path.exists(out + ".prev")):
        raise SceneError("--resume", f"{out} does not exist")
    if not args.resume and os.path.exists(out) and not args.force:
        raise SceneError("--out", f"{out} exists; use --resume to continue it or --force "
                         "to overwrite")
    check_storable(scene)
    if not args.resume:
        sampling_warning(scene)  # refuses a run without samples before the solver is built
    for line in (dt_warning(scene), accuracy_note(scene)):
        if line:
            print(f"oddmem: {line}", file=sys.stderr)
    solver = make_solver(scene)
    steps = run(solver, scene, out, resume=args.resume, progress=not args.quiet)
    if not args.quiet:
        print(f"oddmem: {steps} steps written to {out}", file=sys.stderr)
    if args.show:
        from compare.commands import print_summary
        print_summary(out)
    return EXIT_OK


@_report
def cmd_export(args):
    from .export import export
    n = export(args.run, args.out, force=args.force)
    print(f"oddmem: {n} snapshots written to {args.out}", file=sys.stderr)
    return EXIT_OK


def _compare_cmd(name):
    def call(args):
        from compare import commands
        return getattr(commands, name)(args)
    return call


def build_parser():
    p = argparse.ArgumentParser(prog="oddmem", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scene (spectral or mesh) and write its HDF5 file")
    r.add_argument("scene", help="scene TOML file, or the name of a shipped scene "
                   "(default)")
    r.add_argument("--out", help="output HDF5 file (default: SCENE.h5 in the cwd)")
    r.add_argument("--steps", type=int, help="override [run] steps (production steps)")
    r.add_argument("--seed", type=int, help="override [run] seed")
    r.add_argument("--resume", action="store_true", help="continue OUT from its checkpoint")
    r.add_argument("--force", action="store_true", help="overwrite an existing OUT")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--show", action="store_true", help="print a spectra summary at the end")
    r.set_defaults(func=cmd_run)

    e = sub.add_parser("export", help="a run file's snapshots as a ParaView time series",
                       description="Write the field snapshots of RUN.h5 as OUT.pvd (a "
                       "ParaView/VTK collection with physical time) and OUT-NNNNNN.vtu "
                       "frames in OUT's folder; each frame's geometry has the height as "
                       "z. Mesh runs: the triangulated sheet; spectral runs: the grid "
                       "surface (x, y, f) with u and f as point data. Only .pvd is "
                       "supported. RUN.h5 is only read.")
    e.add_argument("run", metavar="RUN.h5", help="run file with [run] snapshot_every > 0")
    e.add_argument("out", metavar="OUT.pvd", help="output collection (.pvd)")
    e.add_argument("--force", action="store_true", help="overwrite existing OUT files")
    e.set_defaults(func=cmd_export)

    t = sub.add_parser("theory", help="harmonic curves, thermal length, RG exponents")
    t.add_argument("scene")
    t.add_argument("--json", action="store_true")
    t.set_defaults(func=_compare_cmd("theory"))

    f = sub.add_parser("fit", help="effective moduli and exponents of a run file")
    f.add_argument("file")
    f.add_argument("--json", action="store_true")
    f.add_argument("--window", nargs=2, type=float, metavar=("QMIN", "QMAX"),
                   help="fit window in q (default: automatic, below q_th)")
    f.set_defaults(func=_compare_cmd("fit"))

    c = sub.add_parser("compare", help="agreement of two run files")
    c.add_argument("a")
    c.add_argument("b")
    c.add_argument("--json", action="store_true")
    c.add_argument("--plot", metavar="OUT.png")
    c.set_defaults(func=_compare_cmd("compare"))

    pl = sub.add_parser("plot", help="paper Fig. 2/3 style panels")
    pl.add_argument("files", nargs="+")
    pl.add_argument("-o", "--output", required=True)
    pl.set_defaults(func=_compare_cmd("plot"))

    s = sub.add_parser("sweep", help="run a parameter sweep on Dask")
    s.add_argument("sweep")
    s.add_argument("--scheduler", help="address of a running Dask scheduler")
    s.add_argument("--workers", type=int, help="local cluster workers (default: cores)")
    s.set_defaults(func=lambda a: __import__("oddmem.sweep", fromlist=["main"]).main(a))
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except SceneError as err:
        print(f"oddmem: {err}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":
    sys.exit(main())
