"""`oddmem` command line (DESIGN.md 4.3). Exit codes: 0 ok, 2 invalid input, 3 numerical
failure, 130/143 interrupted by SIGINT/SIGTERM after writing a checkpoint."""
from __future__ import annotations

import argparse
import os
import sys

from .scene import SceneError, load_scene

from .errors import EXIT_INPUT, EXIT_NUMERIC, EXIT_OK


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


def cmd_run(args):
    from .driver import Interrupted, NumericalFailure, run
    from .acceleration import run_notes as acceleration_notes
    from .limits import accuracy_note, dt_warning
    from .store import RunFileDamaged, RunLocked
    scene = load_scene(scene_path(args.scene)).with_run(steps=args.steps, seed=args.seed)
    out = args.out or os.path.splitext(os.path.basename(args.scene))[0] + ".h5"
    if args.resume and not (os.path.exists(out) or os.path.exists(out + ".prev")):
        raise SceneError("--resume", f"{out} does not exist")
    if not args.resume and os.path.exists(out) and not args.force:
        raise SceneError("--out", f"{out} exists; use --resume to continue it or --force "
                         "to overwrite")
    for line in (dt_warning(scene), accuracy_note(scene), *acceleration_notes(scene)):
        if line:
            print(f"oddmem: {line}", file=sys.stderr)
    solver = make_solver(scene)
    try:
        steps = run(solver, scene, out, resume=args.resume, progress=not args.quiet)
    except NumericalFailure as err:
        print(f"oddmem: {err}", file=sys.stderr)
        return EXIT_NUMERIC
    except Interrupted as err:
        print(f"oddmem: {err}", file=sys.stderr)
        return err.exit_code  # 130 SIGINT, 143 SIGTERM
    except (RunLocked, RunFileDamaged) as err:
        print(f"oddmem: {err}", file=sys.stderr)
        return EXIT_INPUT
    if not args.quiet:
        print(f"oddmem: {steps} steps written to {out}", file=sys.stderr)
    if args.show:
        from compare.commands import print_summary
        print_summary(out)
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
