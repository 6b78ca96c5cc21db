"""The paper's results from finished sweeps (`oddmem paper fig2 | fig3 | table | theory |
cost`, docs/paper.md): Figs. 2-3, the exponent table, the SI theory figure and the cost.

Data sets. A SWEEP_DIR is an `oddmem sweep` output folder (NAME-index.json and the run
files it lists, oddmem/sweep.py). Runs are identified by their scenes, not by file names:
a data set is (kappa/kT, lam + 8 C2, mu, K_odd, A_odd) of the continuum moduli
(`Moduli.from_scene`, DESIGN 3.4), so a mesh run and a spectral run of the same continuum
sheet are one data set seen by two methods, and several seeds of one data set and
method are pooled. Figure 2 holds the K_odd data sets (A_odd = 0), Figure 3 the A_odd
ones (K_odd = 0). Unfinished points that hold samples are used and reported; points
without samples are listed as missing.

Non-dimensionalization (captions of paper Figs. 2, 3). Each spectrum is divided by its
harmonic value at q_th (`compare.plots.harmonic_scale`), which is exactly the captions'
unit: C_ff / (kT / (A kappa q_th^4)); C_u1u1 / (kT (2 K^2 + mu (lam + 3 mu)) / (A (lam +
3 mu)(K^2 + mu (lam + 2 mu)) q_th^2)) (Fig. 2; kT / (A (lam + 2 mu) q_th^2) in Fig. 3);
C_u1u2 / (kT K (lam + mu) / (A (lam + 3 mu)(K^2 + mu (lam + 2 mu)) q_th^2)) (Fig. 2) or
/ (kT A_odd / (A (lam + 3 mu)(lam + 2 mu) q_th^2)) (Fig. 3); A = the box area. In
oddmem's sign convention (DESIGN 3.2, divergence on the first index) the harmonic
C_u1u2 of K_odd is -K (lam + mu) / (...): the unit keeps that sign, so the harmonic
curve is +(q/q_th)^-2 in every panel. The runs' q and area are those of the box the
spectra were sampled in (`box_area`: mesh runs in the barostat's box).
"""
from __future__ import annotations

import glob
import json
import math
import os
import sys
from dataclasses import dataclass, field

import numpy as np

from oddmem.errors import InputError, OddmemError

from . import measure, rg
from .fit import N_BOOT, fit_master
from .loader import load_run, partial_note, run_box
from .plots import harmonic_scale
from .theory import Moduli, harmonic_curves, predicted_exponents, thermal

FIGURES = {"fig2": "K_odd", "fig3": "A_odd"}
EXPONENTS = ("eta", "eta_u", "u1u2")
PUBLISHED_ETA = {"Fourier Monte Carlo": (0.795, 0.010), "SCSA": (0.821, None),
                 "NPRG": (0.85, None)}
KEY_DIGITS = 6   # significant digits that identify a data set's moduli


# ------------------------------------------------------------------------ reading --
def index_files(sweep_dir):
    """The NAME-index.json files of one sweep output folder ([] if it has none)."""
    if not os.path.isdir(sweep_dir):
        raise InputError(sweep_dir, "not a folder (expected an `oddmem sweep` output "
                         "folder)")
    return sorted(glob.glob(os.path.join(glob.escape(sweep_dir), "*-index.json")))


def read_index(path):
    """The points of one sweep index: list of row dicts (oddmem.sweep.index_row)."""
    try:
        with open(path) as fh:
            return json.load(fh)["points"]
    except (OSError, ValueError, KeyError) as err:
        raise InputError(path, f"cannot read the sweep index ({err})") from None


def run_paths(sweep_dir):
    """[(path, status)] of one folder: the points of its sweep indexes, or, in a folder
    whose sweep has not written its index yet, every run file (*.h5) in it."""
    indexes = index_files(sweep_dir)
    if indexes:
        return [(os.path.join(os.path.dirname(ix), row["file"]), row.get("status", "?"))
                for ix in indexes for row in read_index(ix)]
    files = sorted(glob.glob(os.path.join(glob.escape(str(sweep_dir)), "*.h5")))
    if not files:
        raise InputError(sweep_dir, "holds no sweep index (NAME-index.json) and no run "
                         "file (*.h5): not an `oddmem sweep` output folder")
    return [(f, "no index") for f in files]


def collect(sweep_dirs):
    """(runs, notes): every run of the sweeps that holds samples (measure.Run), and one
    note per point that is missing, failed before its first block, or unfinished."""
    runs, notes = [], []
    for d in sweep_dirs:
        paths = run_paths(d)
        if paths and paths[0][1] == "no index":
            notes.append(f"{d}: no sweep index yet: reading its {len(paths)} run files "
                         "(points not started are not known)")
        for path, status in paths:
            try:
                run = load_run(path, need_blocks=2, purpose="a paper figure or table",
                               box="actual")
            except OddmemError as err:
                notes.append(f"{path}: not used ({status}): "
                             f"{str(err).split(': ', 1)[-1]}")
                continue
            note = partial_note(run)
            if note:
                notes.append(f"{path}: {note.removeprefix('note: ')}")
            runs.append(run)
    return runs, notes


# -------------------------------------------------------------------- data sets --
def _sig(x):
    return float(f"{x:.{KEY_DIGITS}g}")


def moduli_set(m):
    """The in-plane moduli of a data set: (lam + 8 C2, mu, K_odd, A_odd), rounded."""
    return tuple(_sig(v) for v in (m.lam, m.mu, m.K_odd, m.A_odd))


def moduli_label(m):
    """'K_odd = 285.6 (lam+8C2 = 43.04, mu = 20)': the continuum moduli of a data set."""
    odd = f"K_odd = {m.K_odd:.4g}" if m.K_odd else f"A_odd = {m.A_odd:.4g}"
    return f"{odd} (lam+8C2 = {m.lam:.4g}, mu = {m.mu:.4g})"


def dataset_key(m):
    """(kappa/kT, lam + 8 C2, mu, K_odd, A_odd): one data set, whichever method ran it."""
    return (_sig(m.kappa / m.kT),) + moduli_set(m)


def figure_of(m):
    """'fig2' (K_odd only), 'fig3' (A_odd only) or None."""
    if m.K_odd != 0.0 and m.A_odd == 0.0:
        return "fig2"
    if m.A_odd != 0.0 and m.K_odd == 0.0:
        return "fig3"
    return None


@dataclass
class DataSet:
    """The runs (seeds) of one data set and one method."""
    key: tuple
    method: str
    runs: list = field(default_factory=list)

    @property
    def moduli(self):
        return self.runs[0].moduli

    @property
    def kappa_over_kT(self):
        return self.key[0]

    @property
    def figure(self):
        return figure_of(self.moduli)

    def label(self):
        return f"kappa/kT = {self.kappa_over_kT:g}, {moduli_label(self.moduli)} " \
               f"({self.method})"


def group(runs):
    """DataSets sorted by (moduli set, kappa/kT, method)."""
    sets = {}
    for r in runs:
        k = (dataset_key(r.moduli), r.method)
        sets.setdefault(k, DataSet(k[0], r.method)).runs.append(r)
    return [sets[k] for k in sorted(sets, key=lambda k: (k[0][1:], k[0][0], k[1]))]


def of_figure(datasets, figure):
    return [d for d in datasets if d.figure == figure]


# ------------------------------------------------------------ geometry and units --
def box_area(run):
    """The area of the box the run's spectra were sampled in. Runs are loaded with
    box="actual" (compare.measure.load: a mesh run's q and area rescaled from its
    reference lattice to the barostat's mean box), so this is the area of
    compare.loader.run_box, and the run's q are those of that box."""
    lx, ly = run_box(run)
    return lx * ly


def caption_units(m, area, q_th):
    """The captions' units of Figs. 2-3 (this module's docstring): the harmonic C_ff,
    C_u1u1, C_u1u2 of moduli m in a box of `area`, at q = q_th."""
    return harmonic_scale(m, area, q_th)


@dataclass
class Curve:
    """A pooled, non-dimensional (q, 0) cut: x = q/q_th, per observable y and its se."""
    x: np.ndarray
    y: dict
    se: dict
    n_runs: int
    n_blocks: int


def nondimensional(run, q_th):
    """(x, y, se) of one run's (q, 0) cut in the captions' units."""
    sp = measure.axis_spectrum(run)
    unit = caption_units(run.moduli, box_area(run), q_th)
    y = {k: sp.mean[k] / unit[k] for k in unit if unit[k] != 0}
    se = {k: sp.se[k] / abs(unit[k]) for k in unit if unit[k] != 0}
    return sp.q / q_th, y, se


def pooled_curve(ds: DataSet):
    """The seeds of a data set pooled in the captions' units: weighted by their block
    counts, se combined as independent errors (sqrt(sum w_i^2 se_i^2))."""
    q_th = thermal(ds.moduli)["q_th"]
    parts = [nondimensional(r, q_th) for r in ds.runs]
    w = np.array([r.data.blocks["ff"].shape[0] for r in ds.runs], float)
    n = min(len(p[0]) for p in parts)
    w = w / w.sum()
    x = sum(wi * p[0][:n] for wi, p in zip(w, parts))
    keys = parts[0][1].keys()
    y = {k: sum(wi * p[1][k][:n] for wi, p in zip(w, parts)) for k in keys}
    se = {k: np.sqrt(sum((wi * p[2][k][:n]) ** 2 for wi, p in zip(w, parts))) for k in keys}
    n_blocks = int(sum(r.data.blocks["ff"].shape[0] for r in ds.runs))
    return Curve(x, y, se, len(ds.runs), n_blocks)


def theory_curves(ds: DataSet, x, with_rg=True):
    """Harmonic and (with_rg) RG (q, 0) curves of a data set at x = q/q_th in the
    captions' units. RG: compare.rg with the microscopic stress tuned to zero at the box
    (rg.scene_flow, as the paper does); None where the flow cannot be integrated."""
    run = ds.runs[0]
    m = ds.moduli
    q_th = thermal(m)["q_th"]
    area = box_area(run)
    unit = caption_units(m, area, q_th)
    q = np.asarray(x) * q_th
    harm = harmonic_curves(q, m, area)
    out = {"harmonic": {k: harm[k] / unit[k] for k in unit if unit[k] != 0}, "rg": None}
    if with_rg and m.fd and m.kT > 0:
        try:
            flow = rg.scene_flow(m, run.cutoff, math.sqrt(area))
            pred = rg.predicted_spectra(flow, q, area)
            out["rg"] = {k: pred[k] / unit[k] for k in unit if unit[k] != 0}
            out["sigma0"] = flow.moduli.sigma0
        except (FloatingPointError, ValueError):
            pass
    return out


# ------------------------------------------------------------------------- table --
def rg_values(figure):
    m_odd = {FIGURES[figure]: 1.0}
    return predicted_exponents(1, **m_odd)


def z_score(a, b):
    """(a - b) / sqrt(ea^2 + eb^2) of two {value, error, at_bound} dicts (b may be an
    exact number); NaN where either value ended at its fit bound (its error means
    nothing) or is missing."""
    if a.get("at_bound") or (isinstance(b, dict) and b.get("at_bound")):
        return float("nan")
    va, ea = a["value"], a["error"]
    vb, eb = (b["value"], b.get("error")) if isinstance(b, dict) else (b, None)
    var = ea ** 2 + (eb or 0.0) ** 2
    if not (math.isfinite(va) and math.isfinite(vb) and math.isfinite(var)) or var <= 0:
        return float("nan")
    return (va - vb) / math.sqrt(var)


def exponent_table(datasets, seed=0, window=None, n_boot=None):
    """Per figure and method: compare.fit.fit_master over all its runs (the master curve
    below q_th; window (x_lo, x_hi) in q/q_th, default fit_master's rule), beside the RG
    values, the published eta and the methods' z-scores. A figure and method without
    points in the window gets NaN exponents and a `note`. n_boot: bootstrap replicates
    (default fit_master's)."""
    n_boot = N_BOOT if n_boot is None else n_boot
    rows = []
    for figure in FIGURES:
        for method in ("mesh", "spectral"):
            runs = [r for d in of_figure(datasets, figure) if d.method == method
                    for r in d.runs]
            if not runs:
                continue
            try:
                res = fit_master(runs, window=window, seed=seed, tension="auto",
                                 n_boot=n_boot)
            except ValueError as err:   # no run has points in the window
                res = {k: {"value": float("nan"), "error": float("nan")}
                       for k in EXPONENTS}
                res.update(n_runs=len(runs), note=str(err))
            rg_v = rg_values(figure)
            row = {"figure": figure, "method": method, "n_datasets": len(
                {dataset_key(r.moduli) for r in runs}), **_fit_entries(res)}
            row["z_rg"] = {k: z_score(row[k], rg_v[k]) for k in EXPONENTS}
            rows.append(row)
    z_methods = {}
    for figure in FIGURES:
        pair = {r["method"]: r for r in rows if r["figure"] == figure}
        if len(pair) == 2:
            z_methods[figure] = {k: z_score(pair["mesh"][k], pair["spectral"][k])
                                 for k in EXPONENTS}
    return {"rows": rows, "rg": {f: rg_values(f) for f in FIGURES},
            "published_eta": {k: {"value": v, "error": e} for k, (v, e) in
                              PUBLISHED_ETA.items()},
            "z_methods": z_methods,
            "z_definition": "z = (a - b) / sqrt(err_a^2 + err_b^2); RG values exact; "
                            "null where a value ended at its fit bound"}


def _fit_entries(res):
    out = {k: {"value": float(res[k]["value"]), "error": float(res[k]["error"]),
               "at_bound": bool(res[k].get("at_bound", False))} for k in EXPONENTS}
    for k in EXPONENTS:
        out[k]["chi2_dof"] = float(res[k].get("chi2_dof", float("nan")))
        out[k]["n_points"] = int(res[k].get("n_points", 0))
    for k in ("window", "n_runs", "n_points", "error_method", "error_kind", "model",
              "tension", "note"):
        if k in res:
            out[k] = res[k]
    return out


def _pm(v):
    if not math.isfinite(v["value"]):
        return "-"
    err = "" if v.get("error") is None or not math.isfinite(v["error"]) else \
        f" ± {v['error']:.2g}"
    return f"{v['value']:.3g}{err}" + (" (at bound)" if v.get("at_bound") else "")


def _z_list(z):
    return ", ".join(f"{k} {v:+.2f}" if math.isfinite(v) else f"{k} -"
                     for k, v in z.items())


def table_markdown(table):
    """The exponent table as markdown (docs/paper.md)."""
    lines = ["| figure | method | eta | eta_u | C_u1u2 exponent | window q/q_th | runs | "
             "chi2/dof (eta, eta_u, C_u1u2) |", "|---|---|---|---|---|---|---|---|"]
    for r in table["rows"]:
        w = r.get("window")
        win = f"[{w[0]:.3g}, {w[1]:.3g}]" if w else "-"
        chi2 = ", ".join(f"{r[k]['chi2_dof']:.3g}" for k in EXPONENTS)
        lines.append(f"| {r['figure']} | {r['method']} | {_pm(r['eta'])} | "
                     f"{_pm(r['eta_u'])} | {_pm(r['u1u2'])} | {win} | "
                     f"{r.get('n_runs', '-')} | {chi2} |")
    for f, v in table["rg"].items():
        lines.append(f"| {f} | RG (one loop, d_c = 1) | {v['eta']:g} | {v['eta_u']:g} | "
                     f"{v['u1u2']:g} | | | |")
    pub = "; ".join(f"{k} {v['value']:g}" + (f"({round(v['error'] * 1000):d})"
                                            if v["error"] else "")
                    for k, v in table["published_eta"].items())
    lines += ["", f"Published eta: {pub}."]
    for f, z in table["z_methods"].items():
        lines.append(f"Mesh vs spectral ({f}), z-scores: " + _z_list(z) + ".")
    for r in table["rows"]:
        lines.append(f"{r['figure']} {r['method']} vs RG, z-scores: " + _z_list(r["z_rg"])
                     + ".")
    lines.append("(z = (a - b) / sqrt(err_a^2 + err_b^2); '-' where a value is at its fit "
                 "bound or missing.)")
    return "\n".join(lines)


# -------------------------------------------------------------------------- cost --
def relaxation_time(ds: DataSet):
    """(tau_f, source, measured, model) of |f_q|^2 at q_min along (q, 0), averaged over
    the seeds (compare.measure.flexural_relaxation_time: measured from the block means
    where they resolve it, model 1 / (a_f D_f kappa^R q_min^4)). tau_f is the measured
    value where every seed has one, else the model."""
    times = [measure.flexural_relaxation_time(r, measure.axis_spectrum(r)) for r in ds.runs]
    t_meas = float(np.mean([t[0] for t in times]))
    t_model = float(np.mean([t[1] for t in times]))
    if math.isfinite(t_meas):
        return t_meas, "measured tau_int of C_ff(q_min) block means", t_meas, t_model
    return t_model, "1/(a_f D_f kappa^R q_min^4)", t_meas, t_model


def cost_table(datasets):
    """Per data set and method: CPU seconds, steps, simulated time (sampled), the number
    of relaxation times sampled and the relative error reached on C_ff(q_min)."""
    rows = []
    for ds in datasets:
        cpu = sum(float(r.data.provenance.get("cpu_seconds", float("nan"))) for r in ds.runs)
        steps = sum(int(r.data.provenance.get("steps_done", 0)) for r in ds.runs)
        sampled = sum(measure.sampled_time(r) for r in ds.runs)
        curve = pooled_curve(ds)
        tau_f, source, t_meas, t_model = relaxation_time(ds)
        rows.append({"dataset": ds.label(), "figure": ds.figure, "method": ds.method,
                     "kappa_over_kT": ds.kappa_over_kT, "n_runs": len(ds.runs),
                     "cpu_seconds": cpu, "steps": steps, "simulated_time": sampled,
                     "tau_f": tau_f, "tau_f_source": source,
                     "tau_f_measured": t_meas, "tau_f_model": t_model,
                     "relaxation_times": sampled / tau_f if tau_f > 0 else float("nan"),
                     "rel_error_ff_qmin": float(curve.se["ff"][0] / abs(curve.y["ff"][0])),
                     "status": sorted({str(r.data.provenance.get("status", "?"))
                                       for r in ds.runs})})
    return rows


def cost_markdown(rows):
    lines = ["| data set | runs | CPU s | steps | sampled time T | tau_f measured | tau_f "
             "model | T/tau_f | rel. error C_ff(q_min) | status |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        meas = f"{r['tau_f_measured']:.3g}" if math.isfinite(r["tau_f_measured"]) else "-"
        lines.append(f"| {r['dataset']} | {r['n_runs']} | {r['cpu_seconds']:.4g} | "
                     f"{r['steps']:d} | {r['simulated_time']:.4g} | {meas} | "
                     f"{r['tau_f_model']:.3g} | {r['relaxation_times']:.3g} | "
                     f"{r['rel_error_ff_qmin']:.2g} | {', '.join(r['status'])} |")
    total = sum(r["cpu_seconds"] for r in rows)
    lines += ["", f"Total: {total:.0f} CPU s ({total / 3600:.2f} CPU hours). T/tau_f uses "
              "the measured tau_f where every seed resolves it, else the model "
              "1/(a_f D_f kappa^R q_min^4) (a_f: the Fourier-acceleration factor of the mode, 1 "
              "when plain; with flexural-only acceleration the slowest mode of a run is "
              "then an in-plane one); '-': not resolved by the blocks."]
    return "\n".join(lines)


# ------------------------------------------------------------------ theory figure --
PAPER_STRESS = {"K_odd": 5.94e-3, "A_odd": -1.58e-3}
PAPER_RATE_RATIO = 4.0   # tau = D kappa / (D_f kT) at which the paper's stresses appear


def theory_flows(rate_ratio=1.0, lam=1.0, mu=1.0, kappa=1.0, kT=1.0):
    """The SI theory figure's two flows (odd moduli a tenth of lam = mu, cutoff at
    L/l_th = 1e-4, stress tuned to vanish at L/l_th = 1e4; rg.theory_figure_flow), with
    D = rate_ratio D_f kT / kappa. Returns [(odd name, Flow, l_th)]."""
    out = []
    for odd in FIGURES.values():
        m = Moduli(lam, mu, kappa, kT=kT, D=rate_ratio * kT / kappa, D_f=1.0,
                   **{odd: 0.1 * mu})
        flow, l_th = rg.theory_figure_flow(m)
        out.append((odd, flow, l_th))
    return out


def tuned_stresses(flows):
    """{odd: sigma0 in units of kT mu / kappa} (the flow is linear in the small bare
    couplings at the cutoff, so sigma0 kappa / (kT mu) depends only on lam/mu, the odd
    ratio and the rate ratio tau = D kappa / (D_f kT))."""
    return {odd: flow.moduli.sigma0 * flow.moduli.kappa / (flow.moduli.kT * flow.moduli.mu)
            for odd, flow, _ in flows}


def say(line):
    print(f"oddmem: {line}", file=sys.stderr)
