"""`oddmem paper fig2 | fig3 | table | theory | cost` (docs/paper.md): the printing layer
over compare.paper. Each command returns an exit code; `--json` prints one JSON object."""
from __future__ import annotations

import argparse

from oddmem.errors import EXIT_OK, InputError
from oddmem.jsonsafe import dumps
from oddmem.paths import check_figure_path

from . import paper
from .commands import write_figure
from .paper_plots import figure as draw
from .plots import rg_flow_figure

FIGURE_HELP = {"fig2": "paper Fig. 2: the K_odd data sets (A_odd = 0)",
               "fig3": "paper Fig. 3: the A_odd data sets (K_odd = 0)"}


def _datasets(args, figure=None):
    runs, notes = paper.collect(args.sweep_dirs)
    for n in notes:
        paper.say(f"note: {n}")
    sets = paper.group(runs)
    if figure is not None:
        sets = paper.of_figure(sets, figure)
    if not sets:
        what = f"no {paper.FIGURES[figure]} data set of {figure}" if figure else "no run"
        raise InputError(args.sweep_dirs[0], f"{what} with samples in "
                         f"{' '.join(args.sweep_dirs)}")
    return sets, notes


def figure(args):
    check_figure_path(args.output, "-o")
    sets, notes = _datasets(args, args.which)
    missing = f"; {len(notes)} point(s) missing or partial (see notes)" if notes else ""
    title = (f"{args.which}: {len(sets)} data set/method pairs, "
             f"{sum(len(d.runs) for d in sets)} runs{missing}")
    write_figure(draw, sets, args.which, args.output, title=title,
                 style=getattr(args, "style", "raw"))
    paper.say(f"wrote {args.output} ({len(sets)} data set/method pairs)")
    return EXIT_OK


def table(args):
    sets, _ = _datasets(args)
    if args.window is not None and not 0 < args.window[0] < args.window[1]:
        raise InputError("--window", f"needs 0 < XLO < XHI (got {args.window[0]:g} "
                         f"{args.window[1]:g})")
    tab = paper.exponent_table(sets, seed=args.seed, window=args.window,
                               n_boot=args.bootstrap)
    for r in tab["rows"]:
        if "note" in r:
            paper.say(f"note: {r['figure']} {r['method']}: {r['note']}")
    print(dumps(tab) if args.json else paper.table_markdown(tab))
    return EXIT_OK


def cost(args):
    sets, _ = _datasets(args)
    rows = paper.cost_table(sets)
    print(dumps({"rows": rows}) if args.json else paper.cost_markdown(rows))
    return EXIT_OK


def theory(args):
    check_figure_path(args.output, "-o")
    flows = paper.theory_flows(rate_ratio=args.rate_ratio)
    stresses = paper.tuned_stresses(flows)
    labelled = [(f"{odd} = mu/10, tau = {args.rate_ratio:g}", f, l) for odd, f, l in flows]
    write_figure(rg_flow_figure, labelled, args.output)
    paper_flows = paper.theory_flows(rate_ratio=paper.PAPER_RATE_RATIO)
    at_paper = paper.tuned_stresses(paper_flows)
    out = {"tuned_stress": stresses, "rate_ratio": args.rate_ratio,
           "units": "sigma0 kappa / (kT mu^o), at L/l_th = 1e-4 (the cutoff)",
           "paper": paper.PAPER_STRESS,
           "at_paper_rate_ratio": {"rate_ratio": paper.PAPER_RATE_RATIO,
                                   "tuned_stress": at_paper}}
    if args.json:
        print(dumps(out))
    else:
        print("tuned microscopic stress sigma0 (units kT mu^o / kappa, at L/l_th = 1e-4, "
              "sigma^R(L/l_th = 1e4) = 0); tau = D kappa / (D_f kT)")
        print(f"{'':8s} {'tau = ' + format(args.rate_ratio, 'g'):>14s} "
              f"{'tau = ' + format(paper.PAPER_RATE_RATIO, 'g'):>14s} {'paper':>10s}")
        for odd in paper.PAPER_STRESS:
            print(f"{odd:8s} {stresses[odd]:14.4g} {at_paper[odd]:14.4g} "
                  f"{paper.PAPER_STRESS[odd]:10.3g}")
    paper.say(f"wrote {args.output}")
    return EXIT_OK


def add_parser(sub):
    """The `paper` subcommand and its five commands on the top-level subparsers."""
    p = sub.add_parser("paper", help="the paper's Figs. 2-3, exponent table, RG theory "
                       "figure and cost, from finished sweeps (docs/paper.md)")
    cmds = p.add_subparsers(dest="paper_command", required=True)
    for which, text in FIGURE_HELP.items():
        f = cmds.add_parser(which, help=text)
        f.add_argument("sweep_dirs", nargs="+", metavar="SWEEP_DIR")
        f.add_argument("-o", "--output", required=True, metavar="OUT.png")
        f.add_argument("--style", choices=("raw", "compensated"), default="raw",
                       help="raw spectra, or compensated: C_ff x^4 and C_uu x^2 against "
                       "x = q/q_th with the master fits (default raw)")
        f.set_defaults(func=figure, which=which)
    t = cmds.add_parser("table", help="eta, eta_u, C_u1u2 exponent per figure and method "
                        "(master-curve fit), beside the RG and published values")
    t.add_argument("sweep_dirs", nargs="+", metavar="SWEEP_DIR")
    t.add_argument("--json", action="store_true")
    t.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    t.add_argument("--bootstrap", type=_positive_int, metavar="N",
                   help="bootstrap replicates of the errors (default: compare.fit's)")
    t.add_argument("--window", nargs=2, type=float, metavar=("XLO", "XHI"),
                   help="fit window in q/q_th (default: compare.fit.fit_master's rule, "
                   "below q_th)")
    t.set_defaults(func=table)
    c = cmds.add_parser("cost", help="CPU s, steps, simulated time, relaxation times and "
                        "error reached, per data set and method")
    c.add_argument("sweep_dirs", nargs="+", metavar="SWEEP_DIR")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cost)
    th = cmds.add_parser("theory", help="the SI RG theory figure and its tuned stresses")
    th.add_argument("-o", "--output", required=True, metavar="OUT.png")
    th.add_argument("--json", action="store_true")
    th.add_argument("--rate-ratio", type=_positive, default=1.0, metavar="TAU",
                    help="tau = D kappa / (D_f kT) of the figure (default 1: D = D_f, "
                    "kappa = kT; the paper's quoted stresses appear at tau = 4)")
    th.set_defaults(func=theory)
    return p


def _bounded(cast, kind, accept, bound):
    """An argparse type: `cast` of the text, refused unless `accept(value)`."""
    def parse(text):
        try:
            v = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {kind}: {text!r}") from None
        if not accept(v):
            raise argparse.ArgumentTypeError(f"must be {bound} (got {text})")
        return v
    return parse


_positive = _bounded(float, "a number", lambda v: v > 0, "> 0")
_positive_int = _bounded(int, "an integer", lambda v: v >= 2, ">= 2")
