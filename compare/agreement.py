"""Cross-method agreement of two run files (`oddmem compare A.h5 B.h5`): matched points,
z-scores, the verdict and its report (the runs are read by `compare.loader`).

What is compared. Each run's spectra are brought to area- and q-independent form,

    X_ff = area q^4 C_ff,   X_LL = area q^2 C_u1u1,  X_LT = area q^2 C_u1u2,
    X_TT = area q^2 C_u2u2          (frame e_L = q_hat, e_T = z x q_hat),

which is flat in q for a harmonic sheet (X_ff = kT L_f / (D_f kappa)) and removes the
different box areas of a square spectral grid (n a x n a) and a triangular lattice
(n_x x n_y sqrt3/2). Two sets of matched points:

* `axis`: the (q, 0) cut, points whose q agree to 1e-9 (relative): the paper's
  observables C_ff(q,0), C_u1u1(q,0), C_u1u2(q,0), C_u2u2(q,0).
* `bins`: common |q| bins. Log-spaced bins of relative width `bin_width` (default 3 %);
  each run's exact |q| shells inside a bin are averaged with their mode counts, and a bin
  is a point when both runs have modes in it. Since X is flat (harmonic) or a slow power
  (anharmonic, X ~ q^eta), the within-bin mismatch of mean q biases a point by at most
  eta * bin_width (2.4 % at eta = 0.8), far below the errors of the test runs.
  Only |q| up to each grid's isotropic limit (no corners of the Brillouin zone) is used.

Moduli. Both runs' continuum moduli come from `Moduli.from_scene`, i.e. the mesh's
lam + 8 C2 (DESIGN 3.4); the report states them. Runs whose moduli or [noise] differ,
and kT = 0 runs (no thermal spectra), are unusable input (InputError, exit 2).

Errors and z-scores. Per point and observable, z = (X_a - X_b) / sqrt(se_a^2 + se_b^2),
se from `compare.measure.mean_and_error` (block means, integrated-autocorrelation
corrected). Effective moduli (kappa^R = kT L_f / (D_f X_ff); lam^R, mu^R and the scene's
odd modulus by `compare.measure.effective_inplane`) get errors from a delete-one-group
jackknife over contiguous groups of blocks (at most 20 groups, so each group is longer
than the correlation time).

Lattice corrections of the mesh (the exclusion rule). The mesh's harmonic spectrum is
that of its exact lattice symbols (`compare.lattice` over `mesh.probe`: flexural symbol
S(q), dynamical matrix M_lat(q)); the continuum result differs by
delta_X(q) = X_lattice / X_continuum - 1 (O(q^2): ~ -2 % for C_ff at q = 0.5, tens of %
near the zone edge). For each mesh run
and each point, the predicted lattice bias is |delta_X| |X|; **a point of an observable
is excluded when that bias exceeds `lattice_tol` (default 0.5) times the combined
standard error**, i.e. when the known discretization shift alone would move its z-score
by more than 0.5. For X_LT, whose continuum value may vanish, the bias is measured
against sqrt(X_LL X_TT). The rule and the excluded points are reported.

Reasons and counts. A point of an observable is left out of the verdict by the lattice
rule ("lattice correction 14.6 % shifts X by 2.9 errors > 0.5") or for want of a finite
z-score (both errors zero or undefined); each cut carries the reason per point (`why`),
and each observable its points in total, excluded (by reason) and kept. An observable
with fewer than MIN_POINTS_PER_OBSERVABLE kept points is named in a warning: the verdict
then says little about it.

Verdict. Over the m retained z-scores of the four spectra (axis and bins together): the
runs agree at confidence c (default 0.99) when max |z| <= z*, the two-sided Sidak
threshold with per-test level alpha_1 = 1 - c^(1/m). Sidak's inequality makes this valid
(conservative) for the positively correlated z-scores of overlapping cuts, so a correct
pair of runs is called "disagree" with probability at most 1 - c. The chi-square of each
observable is reported but not used (its points are correlated between the two cuts).
The effective moduli are a one-to-one re-parameterization of the same spectra: their
z-scores are reported, with their own Sidak flag, but carry no independent evidence.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.special import chdtrc, ndtri

from oddmem.errors import InputError

from . import measure
from .lattice import axis_delta, mesh_corrections, shell_delta
from .loader import check_thermal, load_run, partial_note, run_box

SPECTRA = ("ff", "u1u1", "u1u2", "u2u2")
Q_POWER = {"ff": 4, "u1u1": 2, "u1u2": 2, "u2u2": 2}
DEFAULT_CONFIDENCE = 0.99
DEFAULT_BIN_WIDTH = 0.03
DEFAULT_LATTICE_TOL = 0.5
# the fewest kept points per observable for a verdict that says something about it: with
# three, a difference that varies with q still shows against the other points; with one
# or two, each point alone decides
MIN_POINTS_PER_OBSERVABLE = 3
MAX_JACKKNIFE_GROUPS = 20


# ------------------------------------------------------------------ matched points --
@dataclass
class Points:
    """Matched points of one run: q (np,), block values X (nb, np) per observable,
    and the lattice correction delta (np,) per observable (zero for a spectral run)."""
    cut: str
    q: np.ndarray
    blocks: dict
    delta: dict = field(default_factory=dict)

    def mean(self, name):
        return self.blocks[name].mean(0)


def normalized_blocks(spectrum, area):
    """X = area q^p C per block, for every observable of a measure.Spectrum."""
    return {k: spectrum.blocks[k] * area * spectrum.q ** Q_POWER[k] for k in SPECTRA}


def match_axis(qa, qb, rtol=1e-9):
    """Index pairs (ia, ib) of the (q, 0) points present in both runs."""
    ia, ib = [], []
    for i, q in enumerate(qa):
        j = int(np.argmin(np.abs(qb - q)))
        if abs(qb[j] - q) <= rtol * q:
            ia.append(i)
            ib.append(j)
    return np.array(ia, int), np.array(ib, int)


def log_bins(q_lo, q_hi, width):
    """Edges of log-spaced bins of relative width `width` covering [q_lo, q_hi]."""
    n = max(1, int(math.ceil(math.log(q_hi / q_lo) / math.log1p(width))) + 1)
    return q_lo / math.sqrt(1 + width) * (1 + width) ** np.arange(n + 1)


def bin_shells(q, counts, values, edges):
    """Mode-weighted average of shell values (nb, nshell) inside each bin.

    Returns (bin index of each occupied bin, mean q per occupied bin, (nb, nocc))."""
    which = np.digitize(q, edges) - 1
    occ = np.unique(which[(which >= 0) & (which < len(edges) - 1)])
    qbar = np.array([np.average(q[which == b], weights=counts[which == b]) for b in occ])
    vals = np.stack([np.average(values[:, which == b], axis=1, weights=counts[which == b])
                     for b in occ], -1)
    return occ, qbar, vals


# -------------------------------------------------------------------- statistics --
def combined_z(xa, sa, xb, sb):
    """(X_a - X_b) / sqrt(se_a^2 + se_b^2); NaN where both errors vanish."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return (xa - xb) / np.sqrt(sa ** 2 + sb ** 2)


def sidak_threshold(m, confidence):
    """Two-sided |z| threshold so that max of m z-scores stays below it with probability
    `confidence` (Sidak: per-test alpha_1 = 1 - confidence^(1/m))."""
    if m <= 0:
        return float("nan")
    alpha1 = -math.expm1(math.log(confidence) / m)
    return float(-ndtri(alpha1 / 2))   # the normal's upper alpha1/2 quantile


def jackknife_groups(nb):
    """Contiguous groups of blocks for the delete-one-group jackknife."""
    n_groups = min(nb, MAX_JACKKNIFE_GROUPS)
    return np.array_split(np.arange(nb), n_groups)


def jackknife(blocks, estimator):
    """Estimate and jackknife error of estimator(dict of means) -> dict of arrays."""
    nb = next(iter(blocks.values())).shape[0]
    full = estimator({k: v.mean(0) for k, v in blocks.items()})
    groups = jackknife_groups(nb)
    if len(groups) < 2:
        return full, {k: np.full_like(v, np.nan) for k, v in full.items()}
    reps = []
    for g in groups:
        keep = np.setdiff1d(np.arange(nb), g)
        reps.append(estimator({k: v[keep].mean(0) for k, v in blocks.items()}))
    G = len(groups)
    err = {k: np.sqrt((G - 1) / G * np.sum([(r[k] - np.mean([s[k] for s in reps], 0)) ** 2
                                             for r in reps], 0)) for k in full}
    return full, err


def effective_moduli_estimator(m):
    """X (means) -> effective moduli: kappa^R = kT L_f / (D_f X_ff) and in-plane inversion."""
    def estimate(X):
        out = {"kappa": m.kT * m.L_f / (m.D_f * X["ff"])}
        ones = np.ones_like(X["ff"])
        with warnings.catch_warnings():  # fsolve's progress warnings on noisy replicas
            warnings.simplefilter("ignore", RuntimeWarning)
            inpl = measure.effective_inplane(ones, X["u1u1"], X["u1u2"], X["u2u2"], m, 1.0)
        odd = "K_odd" if (m.K_odd != 0.0 and m.A_odd == 0.0) else "A_odd"
        out.update(lam=inpl["lam"], mu=inpl["mu"], **{odd: inpl[odd]})
        return out
    return estimate


# ------------------------------------------------------------------------ report --
def moduli_summary(m):
    return {"lam": m.lam, "mu": m.mu, "kappa": m.kappa, "K_odd": m.K_odd, "A_odd": m.A_odd,
            "kT": m.kT, "D": m.D, "D_f": m.D_f, "L": m.L, "L_f": m.L_f}


def moduli_differences(ma, mb, rtol=1e-9):
    """The keys of moduli_summary (the [model] moduli and the [noise] section) in which
    two runs differ beyond rtol, in moduli_summary's order."""
    a, b = moduli_summary(ma), moduli_summary(mb)
    return [k for k in a if abs(a[k] - b[k]) > rtol * max(abs(a[k]), abs(b[k]), 1e-300)]


def moduli_match(ma, mb, rtol=1e-9):
    return not moduli_differences(ma, mb, rtol)


def check_same_physics(runs):
    """InputError naming both files where the runs' moduli or noise differ: compare
    asks whether two runs of one physics measure the same spectra (docs/cli.md, exit 2);
    different physics is no disagreement of methods."""
    a, b = (moduli_summary(r.moduli) for r in runs)
    keys = moduli_differences(runs[0].moduli, runs[1].moduli)
    if keys:
        raise InputError(f"{runs[0].path}, {runs[1].path}", "different moduli or noise ("
                         + ", ".join(f"{k}={a[k]:g} vs {k}={b[k]:g}" for k in keys)
                         + "): compare needs two runs of the same physics")


def _points_of_run(run, cut):
    sp = measure.axis_spectrum(run) if cut == "axis" else measure.radial_spectrum(run)
    return sp, normalized_blocks(sp, run.area)


def matched_points(run_a, run_b, bin_width, corrections):
    """Points (axis and bins) of both runs at common q, with lattice corrections."""
    out = {}
    spa, Xa = _points_of_run(run_a, "axis")
    spb, Xb = _points_of_run(run_b, "axis")
    ia, ib = match_axis(spa.q, spb.q)
    if len(ia):
        pa = Points("axis", spa.q[ia], {k: v[:, ia] for k, v in Xa.items()})
        pb = Points("axis", spb.q[ib], {k: v[:, ib] for k, v in Xb.items()})
        for p, sp, idx, corr in ((pa, spa, ia, corrections[0]), (pb, spb, ib, corrections[1])):
            d = axis_delta(corr, sp.q[idx])
            p.delta = dict(zip(SPECTRA, d))
        out["axis"] = (pa, pb)
    rsa, Ra = _points_of_run(run_a, "radial")
    rsb, Rb = _points_of_run(run_b, "radial")
    q_lo, q_hi = min(rsa.q.min(), rsb.q.min()), min(rsa.q.max(), rsb.q.max())
    edges = log_bins(q_lo, q_hi, bin_width)
    per_run = []
    for sp, R, corr in ((rsa, Ra, corrections[0]), (rsb, Rb, corrections[1])):
        keep = sp.q <= q_hi * (1 + 1e-12)
        q, counts = sp.q[keep], sp.counts[keep]
        d = shell_delta(corr, q)
        occ, qbar, _ = bin_shells(q, counts, R["ff"][:, keep], edges)
        vals = {k: bin_shells(q, counts, R[k][:, keep], edges)[2] for k in SPECTRA}
        dl = bin_shells(q, counts, d, edges)[2]
        per_run.append((occ, qbar, vals, dl))
    common = np.intersect1d(per_run[0][0], per_run[1][0])
    if len(common):
        pts = []
        for occ, qbar, vals, dl in per_run:
            sel = np.searchsorted(occ, common)
            pts.append(Points("bins", qbar[sel], {k: v[:, sel] for k, v in vals.items()},
                              dict(zip(SPECTRA, dl[:, sel]))))
        out["bins"] = tuple(pts)
    return out


def compare_points(pa, pb, lattice_tol):
    """Per-observable z-scores and exclusion flags of one cut."""
    res = {"q": 0.5 * (pa.q + pb.q), "q_a": pa.q, "q_b": pb.q}
    for k in SPECTRA:
        xa, sa, _ = measure.mean_and_error(pa.blocks[k])
        xb, sb, _ = measure.mean_and_error(pb.blocks[k])
        se = np.sqrt(sa ** 2 + sb ** 2)
        if k == "u1u2":
            ref_a = np.sqrt(np.abs(pa.mean("u1u1") * pa.mean("u2u2")))
            ref_b = np.sqrt(np.abs(pb.mean("u1u1") * pb.mean("u2u2")))
        else:
            ref_a, ref_b = np.abs(xa), np.abs(xb)
        bias = np.abs(pa.delta[k]) * ref_a + np.abs(pb.delta[k]) * ref_b
        with np.errstate(invalid="ignore"):
            excluded = ~(bias <= lattice_tol * se)
        z = combined_z(xa, sa, xb, sb)
        res[k] = {"a": xa, "se_a": sa, "b": xb, "se_b": sb, "z": z,
                  "lattice_bias": bias, "excluded": excluded,
                  "delta_a": pa.delta[k], "delta_b": pb.delta[k],
                  "why": exclusion_reasons(pa.delta[k], pb.delta[k], bias, se, z, excluded,
                                           lattice_tol)}
    return res


WHY_LATTICE = "lattice correction"
WHY_NO_Z = "no finite z-score"


def exclusion_reasons(delta_a, delta_b, bias, se, z, excluded, lattice_tol):
    """Why each point of one observable of a cut is left out of the verdict, "" where it
    is kept (kept = not excluded by the lattice rule and a finite z-score, as
    build_report counts): no finite z-score (both errors zero or undefined), else the
    lattice rule, stated as the mesh's relative correction max |delta| and the shift
    |delta| |X| it predicts in combined errors."""
    why = []
    for da, db, b, s, zi, ex in zip(delta_a, delta_b, bias, se, z, excluded):
        if not np.isfinite(zi):
            why.append(f"{WHY_NO_Z} (errors zero or undefined)")
        elif not ex:
            why.append("")
        elif np.isfinite(b):
            why.append(f"{WHY_LATTICE} {100 * max(abs(da), abs(db)):.3g} % shifts X by "
                       f"{b / s:.3g} errors > {lattice_tol:g}")
        else:
            why.append(f"{WHY_LATTICE} undefined")
    return why


def moduli_z(pa, pb, ma, mb, spectra_result):
    """Effective moduli of both runs per point with jackknife errors and z-scores; a
    modulus is excluded where a spectrum it is computed from is (kappa^R: C_ff; the
    in-plane moduli: any of C_u1u1, C_u1u2, C_u2u2)."""
    ea, sa = jackknife(pa.blocks, effective_moduli_estimator(ma))
    eb, sb = jackknife(pb.blocks, effective_moduli_estimator(mb))
    ex = spectra_result
    inplane_ex = ex["u1u1"]["excluded"] | ex["u1u2"]["excluded"] | ex["u2u2"]["excluded"]
    return {k: {"a": ea[k], "se_a": sa[k], "b": eb[k], "se_b": sb[k],
                "z": combined_z(ea[k], sa[k], eb[k], sb[k]),
                "excluded": ex["ff"]["excluded"] if k == "kappa" else inplane_ex}
            for k in ea if k in eb}


def summarize(values):
    """n, max |z|, chi^2, dof and p-value of a 1-D array of z-scores (NaN dropped)."""
    z = np.asarray(values, float)
    z = z[np.isfinite(z)]
    if not len(z):
        return {"n": 0, "max_abs_z": None, "chi2": None, "dof": 0, "p_value": None}
    c2 = float(np.sum(z ** 2))
    return {"n": int(len(z)), "max_abs_z": float(np.max(np.abs(z))), "chi2": c2,
            "dof": int(len(z)), "p_value": float(chdtrc(len(z), c2))}


def agreement(path_a, path_b, confidence=DEFAULT_CONFIDENCE, bin_width=DEFAULT_BIN_WIDTH,
              lattice_tol=DEFAULT_LATTICE_TOL):
    """The full comparison of two run files as a dict (the `compare --json` object)."""
    runs = [load_run(p, need_blocks=2, purpose="compare (errors from block means)")
            for p in (path_a, path_b)]
    for r in runs:
        check_thermal(r, "compare")
    check_same_physics(runs)
    q_keep = min(float(np.min([np.abs(r.data.qx).max(), np.abs(r.data.qy).max()]))
                 for r in runs)
    corrections = [mesh_corrections(r, q_keep) for r in runs]
    points = matched_points(runs[0], runs[1], bin_width, corrections)
    if not points:
        raise InputError(f"{path_a}, {path_b}",
                         "the two runs have no common q (axis or |q| bins)")
    cuts = {cut: compare_points(pa, pb, lattice_tol) for cut, (pa, pb) in points.items()}
    moduli = {cut: moduli_z(pa, pb, runs[0].moduli, runs[1].moduli, cuts[cut])
              for cut, (pa, pb) in points.items()}
    return build_report(runs, cuts, moduli, confidence, bin_width, lattice_tol)


# boxes equal to this relative tolerance are the same box: a scene's [domain] length
# carries the 6-7 digits a user types (a mesh's ny sqrt(3)/2 written as 31.176915)
BOX_RTOL = 1e-6


def boxes_match(ba, bb):
    """Whether two boxes' edge lengths agree to BOX_RTOL."""
    return bool(np.allclose(ba, bb, rtol=BOX_RTOL, atol=0))


def box_warning(runs):
    """The warning for runs in different boxes, or None."""
    (ba, bb) = (run_box(r) for r in runs)
    if boxes_match(ba, bb):
        return None
    return ("the boxes differ (A: {}, B: {}): harmonic spectra per q do not depend on the "
            "box, anharmonic ones do (the box sets which modes renormalize kappa), so "
            "'agree' only holds for the harmonic part; for a mesh comparison give the "
            "spectral scene [domain] length = the mesh's box".format(
                " x ".join(f"{v:.4g}" for v in ba), " x ".join(f"{v:.4g}" for v in bb)))


def run_warnings(runs):
    """Warnings of a comparison (text and JSON `warnings`): different boxes, partial
    (unfinished) run files."""
    found = [box_warning(runs)] + [partial_note(r) for r in runs]
    return [w.removeprefix("note: ") for w in found if w]


def exclusion_counts(cuts, k):
    """Points of observable k over all cuts: in total, kept, excluded (by the lattice
    rule, without a finite z-score) and each excluded point's reason ("cut q = ...:
    why", from exclusion_reasons)."""
    why = [(cut, q, w) for cut, c in cuts.items() for q, w in zip(c["q"], c[k]["why"])]
    lattice = sum(w.startswith(WHY_LATTICE) for _, _, w in why)
    no_z = sum(w.startswith(WHY_NO_Z) for _, _, w in why)
    return {"n_total": len(why), "n_kept": sum(not w for _, _, w in why),
            "n_excluded": lattice + no_z, "n_excluded_lattice": lattice,
            "n_excluded_no_z": no_z,
            "excluded_why": [f"{cut} q = {q:.4g}: {w}" for cut, q, w in why if w]}


def few_points(per_obs):
    """The observables with fewer than MIN_POINTS_PER_OBSERVABLE kept points."""
    return [k for k, s in per_obs.items() if s["n_kept"] < MIN_POINTS_PER_OBSERVABLE]


def few_points_warning(per_obs):
    """One sentence naming the observables the verdict says little about, or None."""
    few = few_points(per_obs)
    if not few:
        return None
    parts = []
    for i, k in enumerate(few):
        s = per_obs[k]
        why = ", ".join(f"{n} {what}" for n, what in (
            (s["n_excluded_lattice"], "excluded by the lattice rule"),
            (s["n_excluded_no_z"], "without a finite z-score")) if n)
        parts.append(f"on {LABELS[k]}{' rests' if i == 0 else ''} on {s['n_kept']} of "
                     f"{s['n_total']} points" + (f" ({why})" if why else ""))
    listed = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
    return (f"the verdict {listed}: fewer than {MIN_POINTS_PER_OBSERVABLE}, too few for "
            f"it to say much about {'that observable' if len(few) == 1 else 'them'}")


def build_report(runs, cuts, moduli, confidence, bin_width, lattice_tol):
    kept = {k: np.concatenate([c[k]["z"][~c[k]["excluded"]] for c in cuts.values()])
            for k in SPECTRA}
    per_obs = {k: summarize(v) | exclusion_counts(cuts, k) for k, v in kept.items()}
    few_warning = few_points_warning(per_obs)
    m_tests = sum(s["n"] for s in per_obs.values())
    if not m_tests:
        raise InputError(", ".join(r.path for r in runs), "no point with a finite z-score "
                         "survives the lattice rule: nothing to compare")
    z_star = sidak_threshold(m_tests, confidence)
    max_z = max((s["max_abs_z"] or 0.0) for s in per_obs.values())
    agree = bool(max_z <= z_star)
    mod_all = {k: np.concatenate([mz[k]["z"][~mz[k]["excluded"]] for mz in moduli.values()
                                  if k in mz])
               for k in next(iter(moduli.values()))}
    mod_summary = {k: summarize(v) for k, v in mod_all.items()}
    m_mod = sum(s["n"] for s in mod_summary.values())
    z_mod = sidak_threshold(m_mod, confidence)
    ma, mb = runs[0].moduli, runs[1].moduli
    return {
        "agree": agree, "confidence": confidence,
        "rule": ("max |z| over the retained points of C_ff, C_u1u1, C_u1u2, C_u2u2 "
                 "(axis and |q| bins) <= Sidak threshold z* for m tests: "
                 "alpha_1 = 1 - confidence^(1/m), two-sided"),
        "n_tests": m_tests, "z_threshold": z_star, "max_abs_z": max_z,
        "observables": per_obs,
        "moduli": {"summary": mod_summary, "z_threshold": z_mod,
                   "agree": bool(m_mod > 0 and all((s["max_abs_z"] or 0) <= z_mod
                                                   for s in mod_summary.values())),
                   "cuts": moduli},
        "cuts": cuts,
        "lattice_rule": (f"a point is excluded when the mesh's exact harmonic lattice "
                         f"correction |delta| |X| exceeds {lattice_tol} x the combined "
                         "standard error"),
        "bin_width": bin_width, "lattice_tol": lattice_tol,
        "runs": [{"file": r.path, "method": r.method, "n_samples": r.data.n_samples,
                  "n_blocks": int(r.data.blocks["ff"].shape[0]), "area": r.area,
                  "box": run_box(r),
                  "continuum_moduli": moduli_summary(r.moduli),
                  "C2": float(r.scene.mesh.C2) if r.method == "mesh" else None}
                 for r in runs],
        "moduli_match": moduli_match(ma, mb),
        "box_match": boxes_match(run_box(runs[0]), run_box(runs[1])),
        "warnings": run_warnings(runs) + ([few_warning] if few_warning else []),
        "min_points": MIN_POINTS_PER_OBSERVABLE, "few_points": few_points(per_obs),
        "few_points_warning": few_warning,
        "moduli_mapping": "continuum lam of a mesh scene = lam + 8 C2 (DESIGN 3.4)",
    }


# -------------------------------------------------------------------------- text --
LABELS = {"ff": "C_ff", "u1u1": "C_u1u1", "u1u2": "C_u1u2", "u2u2": "C_u2u2"}


def report_lines(rep):
    """Human-readable table of a report (the default `oddmem compare` output)."""
    ra, rb = rep["runs"]
    out = [f"A: {ra['file']} ({ra['method']}, {ra['n_samples']} samples, {ra['n_blocks']} "
           f"blocks)", f"B: {rb['file']} ({rb['method']}, {rb['n_samples']} samples, "
           f"{rb['n_blocks']} blocks)"]
    mods = ra["continuum_moduli"]
    out.append("continuum moduli (" + rep["moduli_mapping"] + "): "
               + " ".join(f"{k}={v:g}" for k, v in mods.items()))
    out += [f"** warning: {w}" for w in rep["warnings"] if w != rep["few_points_warning"]]
    out.append("X = area q^4 C_ff, area q^2 C_uu; z = (X_A - X_B)/sqrt(se_A^2 + se_B^2); "
               "'x' = excluded by the lattice rule")
    for cut, c in rep["cuts"].items():
        out.append(f"[{cut}]" + ("  (q,0) points with equal q" if cut == "axis" else
                                 f"  common |q| bins, relative width {rep['bin_width']:g}"))
        out.append(f"{'q':>8s} " + " ".join(f"{LABELS[k] + ' A':>11s} {'B':>10s} {'z':>6s} "
                                            for k in SPECTRA))
        for i, q in enumerate(c["q"]):
            row = f"{q:8.4f} "
            for k in SPECTRA:
                o = c[k]
                row += (f"{o['a'][i]:11.4e} {o['b'][i]:10.4e} {o['z'][i]:+6.2f}"
                        f"{'x' if o['excluded'][i] else ' '}")
            out.append(row)
    out.append("effective moduli (jackknife errors; same data, reported only):")
    for k, s in rep["moduli"]["summary"].items():
        out.append(f"  {k:>6s}: n = {s['n']:3d}, max |z| = {_fmt(s['max_abs_z'])}")
    out += observable_table(rep["observables"])
    out.append(f"rule: {rep['rule']}; {rep['lattice_rule']}")
    verdict = "AGREE" if rep["agree"] else "DISAGREE"
    out.append(f"verdict: {verdict} at confidence {rep['confidence']:g}: max |z| = "
               f"{_fmt(rep['max_abs_z'])} vs z* = {_fmt(rep['z_threshold'])} "
               f"(m = {rep['n_tests']} tests, Sidak)")
    if rep["few_points_warning"]:
        out.append(f"** warning: {rep['few_points_warning']}")
    return out


TABLE_COLUMNS = ("observable", "total", "excl. lattice", "excl. no z", "kept", "chi2/dof",
                 "max|z|")


def observable_table(per_obs):
    """Per observable (axis and |q| bins together): points in total, excluded by the
    lattice rule, excluded for want of a finite z-score, kept (the verdict's points),
    chi2/dof and max |z| of the kept ones."""
    out = ["per observable (points of both cuts; kept = tested, fewer than "
           f"{MIN_POINTS_PER_OBSERVABLE} flagged '!'):",
           "  " + " ".join(f"{c:>{max(len(c), 6)}s}" for c in TABLE_COLUMNS)]
    w = [max(len(c), 6) for c in TABLE_COLUMNS]
    for k, s in per_obs.items():
        cells = (LABELS[k], str(s["n_total"]), str(s["n_excluded_lattice"]),
                 str(s["n_excluded_no_z"]),
                 str(s["n_kept"]) + ("!" if s["n_kept"] < MIN_POINTS_PER_OBSERVABLE else ""),
                 _fmt(s["chi2"] / s["dof"] if s["dof"] else None), _fmt(s["max_abs_z"]))
        out.append("  " + " ".join(f"{c:>{n}s}" for c, n in zip(cells, w)))
    return out


def _fmt(v):
    return "-" if v is None or not np.isfinite(v) else f"{v:.3g}"


# ------------------------------------------------------------------------- figure --
def agreement_figure(rep, out_path):
    """X of both runs per observable with error bars (excluded points hollow) and the
    z-scores against the Sidak threshold."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 5, figsize=(21, 3.8), constrained_layout=True)
    names = [r["method"] + ": " + r["file"].rsplit("/", 1)[-1] for r in rep["runs"]]
    marks = {"axis": "o", "bins": "s"}
    for ax, k in zip(axes[:4], SPECTRA):
        for cut, c in rep["cuts"].items():
            o = c[k]
            for side, col, name in (("a", "C0", names[0]), ("b", "C3", names[1])):
                keep = ~o["excluded"]
                q = c["q_" + side]
                ax.errorbar(q[keep], o[side][keep], o["se_" + side][keep], fmt=marks[cut],
                            color=col, ms=4, label=f"{name} ({cut})")
                ax.errorbar(q[~keep], o[side][~keep], o["se_" + side][~keep],
                            fmt=marks[cut], color=col, ms=4, mfc="none", alpha=0.5)
        ax.set_xscale("log")
        ax.set_xlabel("q")
        s = rep["observables"][k]
        ax.set_title(("area q^4 " if k == "ff" else "area q^2 ") + LABELS[k]
                     + f" ({s['n_kept']} of {s['n_total']} points kept)")
    axes[0].legend(fontsize=7)
    ax = axes[4]
    for j, k in enumerate(SPECTRA):
        for cut, c in rep["cuts"].items():
            keep = ~c[k]["excluded"]
            ax.plot(c["q"][keep], c[k]["z"][keep], marks[cut], color=f"C{j}", ms=4,
                    label=f"{LABELS[k]} ({cut})")
    z = rep["z_threshold"]
    if z is not None and np.isfinite(z):
        ax.axhline(z, color="k", ls="--", lw=0.8)
        ax.axhline(-z, color="k", ls="--", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("q")
    ax.set_title(f"z (retained); Sidak z* = {_fmt(z)}; "
                 + ("agree" if rep["agree"] else "disagree"))
    ax.legend(fontsize=6, ncol=2)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
