"""`oddmem` command line (DESIGN.md 4.3): a thin layer over the Python API (`oddmem.api`).
Exit codes (oddmem/errors.py): 0 ok, 2 invalid input, 3 numerical failure, 4 output not
written, 130/143 interrupted by SIGINT/SIGTERM after writing a checkpoint."""
from __future__ import annotations

import argparse
import os
import sys
import warnings

from compare import commands
from compare.paper_commands import add_parser as add_paper_parser

from . import __version__, api, export, sweep
from .errors import EXIT_OK, InputError, OddmemError, exit_code_for
from .methods import method_of
from .store import check_output_path, run_file_path


def _one_line_warnings(format_warning):
    """oddmem's own warnings (their text starts with 'oddmem: ') as that one line."""
    def fmt(message, category, filename, lineno, line=None):
        text = str(message)
        if text.startswith("oddmem: "):
            return text + "\n"
        return format_warning(message, category, filename, lineno, line)
    return fmt


def cmd_run(args):
    out = args.out or os.path.splitext(os.path.basename(args.scene))[0] + ".h5"
    real = run_file_path(out)  # a link: the file it leads to, its .prev beside it
    check_output_path(real, exists_ok=True)
    if args.resume and not (os.path.exists(real) or os.path.exists(real + ".prev")):
        raise InputError("--resume", f"{out} does not exist")
    if not args.resume and os.path.exists(real) and not args.force:
        raise InputError("--out", f"{out} exists; use --resume to continue it or --force "
                         "to overwrite")
    result = api.run(args.scene, out, steps=args.steps, seed=args.seed, resume=args.resume,
                 progress=not args.quiet, overwrite=True)
    if not args.quiet:
        print(f"oddmem: {result.steps_done} steps written to {out}", file=sys.stderr)
        line = method_of(result.scene).run_summary(out)  # mesh: its thermal folds
        if line:
            print(f"oddmem: {line}", file=sys.stderr)
    if args.show:
        commands.print_summary(out)
    return EXIT_OK


def cmd_export(args):
    n = export.export(args.run, args.out, force=args.force)
    print(f"oddmem: {n} snapshots written to {args.out}", file=sys.stderr)
    return EXIT_OK


def _compare_cmd(name):
    def call(args):
        return getattr(commands, name)(args)
    return call


def build_parser():
    p = argparse.ArgumentParser(prog="oddmem", description=__doc__)
    p.add_argument("--version", action="version", version=f"oddmem {__version__}")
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
    t.add_argument("scene", help="scene TOML file, or the name of a shipped scene (default)")
    t.add_argument("--json", action="store_true")
    t.set_defaults(func=_compare_cmd("theory"))

    f = sub.add_parser("fit", help="effective moduli and exponents of a run file")
    f.add_argument("file", nargs="+", help="run file (several with --asymptotic)")
    f.add_argument("--asymptotic", action="store_true",
                   help="the asymptotic eta (and eta_u) of several runs of one sheet (box "
                        "sizes, seeds): one power law fitted to all of them below q_th")
    f.add_argument("--x-max", type=float, default=0.15, metavar="X",
                   help="with --asymptotic: fit the bins at q / q_th <= X (default 0.15)")
    f.add_argument("--json", action="store_true")
    f.add_argument("--window", nargs=2, type=float, metavar=("QMIN", "QMAX"),
                   help="fit window in q (default: automatic, below q_th)")
    f.add_argument("--tension", default="auto", metavar="auto|free|SIGMA",
                   help="tension term of C_ff: auto (fixed at the measured -P where a "
                        "barostat holds the pressure, free otherwise), free, or a value")
    f.set_defaults(func=_compare_cmd("fit"))

    c = sub.add_parser("compare", help="agreement of two run files")
    c.add_argument("a")
    c.add_argument("b")
    c.add_argument("--json", action="store_true")
    c.add_argument("--plot", metavar="OUT.png")
    c.add_argument("--confidence", type=float, metavar="C",
                   help="confidence of the verdict, 0 < C < 1 (default 0.99: equal runs "
                        "are called different with probability at most 1 - C)")
    c.set_defaults(func=_compare_cmd("compare"))

    pl = sub.add_parser("plot", help="paper Fig. 2/3 style panels")
    pl.add_argument("files", nargs="+")
    pl.add_argument("-o", "--output", required=True)
    pl.add_argument("--style", choices=("raw", "compensated"), default="raw",
                    help="raw spectra, or compensated: C_ff x^4 and C_uu x^2 against "
                         "x = q/q_th, the harmonic line flat (default raw)")
    pl.set_defaults(func=_compare_cmd("plot"))

    s = sub.add_parser("sweep", help="run a parameter sweep on Dask")
    s.add_argument("sweep")
    s.add_argument("--scheduler", help="address of a running Dask scheduler")
    s.add_argument("--workers", type=int, help="local cluster workers (default: cores)")
    s.set_defaults(func=lambda a: sweep.main(a))

    add_paper_parser(sub)
    return p


def main(argv=None):
    """Run one subcommand; every `OddmemError` (a user's error or a detected failure)
    becomes one line `oddmem: <subject>: <what is wrong>` on stderr and the exit code of
    `oddmem.errors.exit_code_for` (the one mapping). Anything else is a bug and raises."""
    args = build_parser().parse_args(argv)
    if not getattr(warnings.formatwarning, "oddmem", False):
        warnings.formatwarning = _one_line_warnings(warnings.formatwarning)
        warnings.formatwarning.oddmem = True
    try:
        return args.func(args)
    except OddmemError as err:
        print(f"oddmem: {one_line(err)}", file=sys.stderr)
        return exit_code_for(err)


def one_line(err):
    """The message of an error on one line (multi-line library texts joined)."""
    return " ".join(str(err).split())


if __name__ == "__main__":
    sys.exit(main())
