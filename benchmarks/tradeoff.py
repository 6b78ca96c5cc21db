"""The measured speed/accuracy trade of the two methods (docs/validation/tradeoff.md).

    python benchmarks/tradeoff.py [--out DIR] [--scale 1.0] [--only harmonic|anharmonic]
    python benchmarks/tradeoff.py --replot DIR/tradeoff.json --out DIR2   # figure only

For two reference scenes (16 x 16 grid / lattice, barostat at zero pressure):

* harmonic:   lam = mu = 2, kappa = 1, kT = 0.01 (l_th ~ 55 >> box): error against the
              exact continuum harmonic result;
* anharmonic: lam = mu = 10, kappa = 1, kT = 0.2 (kappa/kT = 5, l_th ~ 5.6, q_th ~ 1.1;
              at kappa/kT = 2 the mesh folds even at dt = 0.004, exit 3):
              error against a long reference run of the same method (dt and length
              convergence) and, reported separately, spectral reference vs mesh reference;

each setting runs once; the error is evaluated on the first 1/8, 1/4, 1/2 and all of its
blocks, with the CPU seconds (time.process_time, one thread, equilibration included)
spent up to there. Error of an observable = rms over the exact |q| shells with
q <= Q_WINDOW of (X / X_ref - 1), X = area q^4 C_ff (ff) or area q^2 C (u1u1 and u2u2,
frame L/T, pooled as "uu"). `noise` is the same rms of se / X: an error well above it is
bias (lattice corrections, dt error), one near it is statistics. Prints a table, writes
DIR/tradeoff.json and DIR/tradeoff.png (error against CPU seconds).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

import numpy as np

from oddmem.scene import Scene
from oddmem.store import read_run

Q_WINDOW = 0.8          # |q| a <= 0.8: the long-wavelength (continuum) part of the zone
FRACTIONS = (0.125, 0.25, 0.5, 1.0)

SCENE = Scene.from_toml("""
[model]
lam = 1.0
mu = 1.0
kappa = 1.0
[noise]
kT = 1.0
[domain]
n = [16, 16]
[run]
dt = 0.01
steps = 1
seed = 7
[barostat]
tau = 10.0
""")

REFERENCE = {"harmonic": dict(lam=2.0, mu=2.0, kT=0.01, time=12000.0, equil_time=400.0),
             "anharmonic": dict(lam=10.0, mu=10.0, kT=0.2, time=3000.0, equil_time=300.0)}

# (label, method, dt, extra): extra = spectral {n, spacing, dealias, order} or mesh keys
SETTINGS = {
    "harmonic": [
        ("spectral dt=0.1", "spectral", 0.1, {}),
        ("spectral dt=0.4", "spectral", 0.4, {}),
        ("spectral dt=1.6", "spectral", 1.6, {}),
        ("spectral dt=0.4 order=1", "spectral", 0.4, {"order": 1}),
        ("spectral dt=0.4 dealias=none", "spectral", 0.4, {"dealias": "none"}),
        ("spectral dt=0.4 N=32 (h=0.5)", "spectral", 0.4, {"n": 32, "spacing": 0.5}),
        ("mesh dt=0.01", "mesh", 0.01, {}),
        ("mesh dt=0.02", "mesh", 0.02, {}),
        ("mesh dt=0.04", "mesh", 0.04, {}),
        ("mesh dt=0.02 euler", "mesh", 0.02, {"integrator": "euler"}),
        ("mesh dt=0.04 euler", "mesh", 0.04, {"integrator": "euler"}),
        ("mesh dt=0.02 paper force", "mesh", 0.02, {"force": "paper"}),
    ],
    "anharmonic": [
        ("spectral reference dt=0.01", "spectral", 0.01, {"reference": True}),
        ("spectral dt=0.03", "spectral", 0.03, {}),
        ("spectral dt=0.1", "spectral", 0.1, {}),
        ("spectral dt=0.3", "spectral", 0.3, {}),
        ("spectral dt=0.1 order=1", "spectral", 0.1, {"order": 1}),
        ("spectral dt=0.1 dealias=3/2", "spectral", 0.1, {"dealias": "3/2"}),
        ("spectral dt=0.1 dealias=none", "spectral", 0.1, {"dealias": "none"}),
        ("mesh reference dt=0.004", "mesh", 0.004, {"reference": True}),
        ("mesh dt=0.005", "mesh", 0.005, {}),
        ("mesh dt=0.01", "mesh", 0.01, {}),
        ("mesh dt=0.01 euler", "mesh", 0.01, {"integrator": "euler"}),
        ("mesh dt=0.01 paper force", "mesh", 0.01, {"force": "paper"}),
    ],
}

N_BLOCKS = 64


def setting_scene(regime, method, dt, extra, scale):
    """Scene of one setting (SCENE with .replace): run time and block layout fixed in
    physical time."""
    ref = REFERENCE[regime]
    t_run = ref["time"] * scale * (2.0 if extra.get("reference") else 1.0)
    steps_total = int(round(t_run / dt))
    sample_every = max(1, int(round(0.5 / dt)))       # a sample every 0.5 time units
    n_samples = steps_total // sample_every
    block = max(1, n_samples // N_BLOCKS)
    steps = block * N_BLOCKS * sample_every
    if method == "spectral":
        method_keys = {"spectral.dealias": extra.get("dealias", "2x"),
                       "spectral.order": extra.get("order", 2), "run.initial": "harmonic"}
    else:
        method_keys = {"mesh.force": extra.get("force", "conservative"),
                       "mesh.integrator": extra.get("integrator", "baoab")}
    n = extra.get("n", 16)
    return SCENE.replace({
        "model.lam": ref["lam"], "model.mu": ref["mu"], "noise.kT": ref["kT"],
        "domain.n": [n, n], "domain.spacing": extra.get("spacing", 1.0),
        "run.method": method, "run.dt": dt, "run.steps": steps,
        "run.equilibrate": int(round(ref["equil_time"] / dt)),
        "run.sample_every": sample_every, "run.block_samples": block, **method_keys})


def run_setting(scene, path):
    """Run one scene in-process; (CPU seconds of equilibration, of production) or None
    when it failed (exit 2/3 equivalent)."""
    from oddmem.solvers import build as make_solver
    from oddmem.driver import NumericalFailure, run
    from oddmem.scene import SceneError
    t0 = time.process_time()
    try:
        solver = make_solver(scene)
        run(solver, scene, path, progress=False)
    except (NumericalFailure, SceneError) as err:
        return None, str(err)
    total = time.process_time() - t0
    frac_eq = scene.run.equilibrate / (scene.run.equilibrate + scene.run.steps)
    return (total * frac_eq, total * (1 - frac_eq)), None


def normalized_radial(path, n_blocks=None):
    """q (shells <= Q_WINDOW) and {ff, uu} -> (X (nq,) or (2, nq), se) of a run file,
    using only its first n_blocks blocks."""
    from compare import measure
    run = measure.load(path)
    if n_blocks is not None:
        d = run.data
        run = dataclasses.replace(run, data=dataclasses.replace(
            d, blocks={k: v[:n_blocks] for k, v in d.blocks.items()}))
    sp = measure.radial_spectrum(run)
    keep = sp.q <= Q_WINDOW * (1 + 1e-9)
    q = sp.q[keep]
    X = {k: sp.mean[k][keep] * run.area * q ** (4 if k == "ff" else 2)
         for k in ("ff", "u1u1", "u2u2")}
    S = {k: sp.se[k][keep] * run.area * q ** (4 if k == "ff" else 2) for k in X}
    return run, q, X, S


def harmonic_reference(run, q):
    from compare.theory import inplane_frame_covariance
    m = run.moduli
    ll, _, tt = inplane_frame_covariance(q, m.lam, m.mu, m.K_odd, m.A_odd, m.kT, m.D, m.L)
    return {"ff": np.full(q.shape, m.kT * m.L_f / (m.D_f * m.kappa)),
            "u1u1": ll * q ** 2, "u2u2": tt * q ** 2}


def errors(X, S, ref, q, q_ref=None):
    """rms relative error and noise for ff and pooled uu at the shells common with ref."""
    if q_ref is not None:
        idx = [int(np.argmin(np.abs(q_ref - x))) for x in q]
        ok = np.array([abs(q_ref[i] - x) < 1e-9 * x for i, x in zip(idx, q)])
        ref = {k: np.asarray(v)[np.array(idx)] for k, v in ref.items()}
    else:
        ok = np.ones(q.shape, bool)
    rel = {k: (X[k] / ref[k] - 1)[ok] for k in X}
    noise = {k: (S[k] / ref[k])[ok] for k in X}
    rms = lambda a: float(np.sqrt(np.mean(np.square(a))))
    return {"ff": rms(rel["ff"]), "uu": rms(np.concatenate([rel["u1u1"], rel["u2u2"]])),
            "ff_noise": rms(noise["ff"]),
            "uu_noise": rms(np.concatenate([noise["u1u1"], noise["u2u2"]])),
            "n_shells": int(ok.sum())}


def evaluate(path, cpu, ref_of):
    """Errors at each prefix fraction of the blocks, with the CPU seconds spent."""
    nb = read_run(path).blocks["ff"].shape[0]
    rows = []
    for f in FRACTIONS:
        k = max(2, int(round(f * nb)))
        run, q, X, S = normalized_radial(path, k)
        ref, q_ref = ref_of(run, q)
        e = errors(X, S, ref, q, q_ref)
        e.update(fraction=f, cpu_s=cpu[0] + cpu[1] * k / nb)
        rows.append(e)
    return rows


def warm_up(outdir):
    """Compile the numba kernels of both solvers before timing anything."""
    for method, dt in (("spectral", 0.1), ("mesh", 0.01)):
        run_setting(setting_scene("harmonic", method, dt, {}, 1e-3),
                    os.path.join(outdir, f"warm_{method}.h5"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="/tmp/oddmem_tradeoff")
    ap.add_argument("--scale", type=float, default=1.0, help="run-length factor")
    ap.add_argument("--only", choices=("harmonic", "anharmonic"))
    ap.add_argument("--replot", metavar="JSON",
                    help="redraw the figure from a tradeoff.json (no runs) into DIR")
    args = ap.parse_args()
    if args.replot:
        with open(args.replot) as fh:
            results = json.load(fh)
        os.makedirs(args.out, exist_ok=True)
        plot(results, os.path.join(args.out, "tradeoff.png"))
        return
    os.makedirs(args.out, exist_ok=True)
    warm_up(args.out)
    results = {}
    for regime in ("harmonic", "anharmonic"):
        if args.only and regime != args.only:
            continue
        results[regime] = run_regime(regime, args.out, args.scale)
    with open(os.path.join(args.out, "tradeoff.json"), "w") as fh:
        json.dump(results, fh, indent=1)
    print_table(results)
    plot(results, os.path.join(args.out, "tradeoff.png"))


def run_regime(regime, outdir, scale):
    """Run every setting of a regime; anharmonic errors against the method's reference."""
    out, refs = [], {}
    settings = sorted(SETTINGS[regime], key=lambda s: not s[3].get("reference"))
    for label, method, dt, extra in settings:
        path = os.path.join(outdir, f"{regime}_{label.replace(' ', '_').replace('/', '')}.h5")
        cpu, failure = run_setting(setting_scene(regime, method, dt, extra, scale), path)
        entry = {"label": label, "method": method, "dt": dt, "extra": extra}
        if failure:
            entry["failed"] = failure
            out.append(entry)
            print(f"{regime:10s} {label:32s} FAILED: {failure}", flush=True)
            continue
        if extra.get("reference"):
            refs[method] = path
        if regime == "harmonic":
            ref_of = lambda run, q: (harmonic_reference(run, q), None)
        else:
            ref_of = reference_lookup(refs[method])
        entry["rows"] = evaluate(path, cpu, ref_of)
        entry["cpu_per_time_unit"] = cpu[1] / (REFERENCE[regime]["time"] * scale *
                                               (2.0 if extra.get("reference") else 1.0))
        out.append(entry)
        last = entry["rows"][-1]
        print(f"{regime:10s} {label:32s} cpu {last['cpu_s']:7.1f} s  err ff {last['ff']:.4f} "
              f"(noise {last['ff_noise']:.4f})  uu {last['uu']:.4f} "
              f"(noise {last['uu_noise']:.4f})", flush=True)
    if regime == "anharmonic" and len(refs) == 2:
        _, q, X, S = normalized_radial(refs["mesh"])
        _, q_s, X_s, _ = normalized_radial(refs["spectral"])
        cross = errors(X, S, X_s, q, q_s)
        out.append({"label": "mesh reference vs spectral reference", "cross": cross})
        print(f"anharmonic mesh ref vs spectral ref: ff {cross['ff']:.4f} "
              f"uu {cross['uu']:.4f} (shells {cross['n_shells']})", flush=True)
    return out


def reference_lookup(ref_path):
    _, q_ref, X_ref, _ = normalized_radial(ref_path)
    return lambda run, q: (X_ref, q_ref)


def print_table(results):
    print(f"\n{'regime':10s} {'setting':32s} {'fraction':>8s} {'CPU s':>8s} {'err ff':>8s} "
          f"{'noise':>7s} {'err uu':>8s} {'noise':>7s}")
    for regime, entries in results.items():
        for e in entries:
            if "rows" not in e:
                continue
            for r in e["rows"]:
                print(f"{regime:10s} {e['label']:32s} {r['fraction']:8.3f} {r['cpu_s']:8.1f} "
                      f"{r['ff']:8.4f} {r['ff_noise']:7.4f} {r['uu']:8.4f} "
                      f"{r['uu_noise']:7.4f}")


def plot(results, path):
    """Error against CPU seconds, one panel per (regime, observable) that has data: a
    panel with no runs is not drawn (an `--only` run gives two panels, not four with two
    empty)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    regimes = [r for r in ("harmonic", "anharmonic")
               if any("rows" in e for e in results.get(r, []))]
    if not regimes:
        return
    fig, axes = plt.subplots(1, 2 * len(regimes), figsize=(4.8 * 2 * len(regimes), 4.2),
                             constrained_layout=True, squeeze=False)
    for col, regime in enumerate(regimes):
        for j, obs in enumerate(("ff", "uu")):
            ax = axes[0, 2 * col + j]
            for i, e in enumerate(results[regime]):
                if "rows" not in e or e["extra"].get("reference"):
                    continue
                cpu = [r["cpu_s"] for r in e["rows"]]
                err = [r[obs] for r in e["rows"]]
                ls = "-" if e["method"] == "spectral" else "--"
                ax.loglog(cpu, err, ls, marker="o", ms=3, color=plt.cm.tab20(i % 20),
                          label=e["label"])
            ax.axhline(0.05, color="k", lw=0.7, ls=":", label="5 % error")
            ax.set_xlabel("CPU seconds (one core; 1/8, 1/4, 1/2, all of each run)")
            name = "C_ff" if obs == "ff" else "C_uu (u1u1, u2u2 pooled)"
            ax.set_ylabel(f"rms relative error of {name}")
            ax.set_title(f"{regime}: {name}, q <= {Q_WINDOW}\n"
                         "solid: spectral, dashed: mesh", fontsize=9)
            ax.legend(fontsize=6)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
