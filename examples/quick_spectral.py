"""A quick spectral run of an odd membrane in the harmonic regime, against exact theory.

The shipped default membrane (lam = mu = 20, kappa = 2, odd modulus A_odd = 5) cooled to
kT = 1e-4 on a 32 x 32 grid of spacing 1: its thermal length (~350) is ten times the
box, so harmonic theory is exact at every q and the run must reproduce it, including
the odd cross-correlation C_u1u2(q, 0), which an even membrane does not have. The
fitted exponents must be the harmonic ones (eta = eta_u = 0, C_u1u2 ~ q^-2), not the
anharmonic predictions of `oddmem.theory`, which hold only for q << q_th.

    python examples/quick_spectral.py            # 32 x 32, 20 000 time units
    python examples/quick_spectral.py --quick    # 16 x 16, 2 000 time units (CI)

Writes OUT/quick_spectral.h5 (the run file), OUT/spectra.png (the (q, 0) cuts with
harmonic theory) and OUT/summary.json (the printed table and fits); OUT defaults to
./quick_spectral_output.
"""
import argparse
import json
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import oddmem  # noqa: E402

HARMONIC_EXPONENTS = {"eta": 0.0, "eta_u": 0.0, "u1u2": 2.0}  # C_ff ~ q^-4, C_uu ~ q^-2
CUTS = {"ff": lambda b: b["ff"], "u1u1": lambda b: b["uu"][..., 0, 0].real,
        "u1u2": lambda b: b["uu"][..., 0, 1].real}


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="16 x 16 grid, 2 000 time units")
    p.add_argument("--out", default="quick_spectral_output", help="output folder")
    return p.parse_args()


def harmonic_scene(n, time):
    """The default membrane at kT = 1e-4 on n x n (spacing 1), `time` units long, in
    blocks of 3 relaxation times of its slowest bending mode, 1 / (D_f kappa q_min^4)
    (paper Eq. 4 without the nonlinear terms), so that the block means are independent."""
    dt, every = 0.2, 5  # the linear terms are integrated exactly; dt only limits accuracy
    scene = oddmem.Scene.default().replace({
        "noise.kT": 1e-4, "domain.n": [n, n], "domain.spacing": 1.0,
        "run.dt": dt, "run.sample_every": every,
        "run.initial": "harmonic", "run.equilibrate": 0})  # starts in equilibrium
    q_min = 2 * math.pi / n
    block_time = 3 / (scene.noise.D_f * scene.model.kappa * q_min ** 4)
    per_block = math.ceil(block_time / (dt * every))
    blocks = max(round(time / (per_block * dt * every)), 2)
    return scene.replace({"run.block_samples": per_block,
                          "run.steps": blocks * per_block * every})


def axis_cut(result, name):
    """(q, block mean, standard error) of one spectrum along (q > 0, 0)."""
    k = slice(1, len(result.qx) // 2)
    cut = CUTS[name](result.blocks)[:, 0, k]
    return result.qx[k], cut.mean(0), cut.std(0, ddof=1) / math.sqrt(len(cut))


def spectra_table(result, harmonic):
    """{name: {q, mean, error, harmonic}} of the (q, 0) cuts, printed as ratios."""
    table = {}
    for name in CUTS:
        q, mean, err = axis_cut(result, name)
        table[name] = {"q": q.tolist(), "mean": mean.tolist(), "error": err.tolist(),
                       "harmonic": harmonic[name].tolist()}
    print("  q     " + "".join(f"{name + ' / harmonic':>22s}" for name in CUTS))
    for i, qi in enumerate(q):
        print(f"{qi:6.3f}" + "".join(
            f"{t['mean'][i] / t['harmonic'][i]:14.3f} +- {t['error'][i] / t['harmonic'][i]:5.3f}"
            for t in table.values()))
    return table


def fitted_exponents(result, theory):
    """`oddmem.fit`'s exponents next to the harmonic and the anharmonic predictions."""
    fit = oddmem.fit(result)
    print(f"fit window q = {fit['window'][0]:.3f} .. {fit['window'][1]:.3f}")
    exponents = {}
    for k, harmonic in HARMONIC_EXPONENTS.items():
        e = exponents[k] = {"value": fit[k]["value"], "error": fit[k]["error"],
                            "harmonic": harmonic, "anharmonic": theory["exponents"][k]}
        print(f"{k:>6s} = {e['value']:6.3f} +- {e['error']:.3f}   harmonic {harmonic:g}"
              f"   (anharmonic, q << q_th: {e['anharmonic']:g})")
    return exponents


def plot(table, path):
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    for ax, (name, t) in zip(axes, table.items()):
        ax.errorbar(t["q"], t["mean"], t["error"], fmt="o", mfc="none", capsize=2,
                    label="spectral run")
        ax.plot(t["q"], t["harmonic"], "k-", label="harmonic theory")
        ax.set(xscale="log", yscale="linear" if name == "u1u2" else "log", xlabel="q",
               title=f"C_{name}(q, 0)")
    axes[0].legend()
    fig.savefig(path, dpi=120)


def main():
    args = parse_args()
    n, time = (16, 2000.0) if args.quick else (32, 20000.0)
    os.makedirs(args.out, exist_ok=True)
    scene = harmonic_scene(n, time)
    theory = oddmem.theory(scene)
    print(f"l_th = {theory['l_th']:.0f}, box {n}: harmonic regime")
    result = oddmem.run(scene, f"{args.out}/quick_spectral.h5", overwrite=True,
                        progress=False)
    table = spectra_table(result, theory["harmonic"])
    exponents = fitted_exponents(result, theory)
    plot(table, f"{args.out}/spectra.png")
    summary = {"file": result.path, "figure": f"{args.out}/spectra.png",
               "l_th": theory["l_th"], "spectra": table, "exponents": exponents}
    with open(f"{args.out}/summary.json", "w") as fh:
        json.dump(summary, fh, indent=1)


if __name__ == "__main__":
    main()
