"""The odd-claim production scenes (docs/validation/odd_claim.md): kappa = 4, kT = 1,
continuum lam = mu = 20 (mesh: lam = 12 with C2 = 1, which adds 8 C2), K_odd = 6 or
A_odd = 6 (a tenth of lam + 2 mu) or the even sheet, plain dynamics, zero pressure, both
methods at boxes 32 and 48 (spectral also 64), three seeds per set (spectral 48: six
of the odd sets). Run lengths scale with the slowest flexural relaxation time (~ L^4).

    python docs/validation/odd_claim/make_scenes.py OUT_DIR [TRADE_DIR]

writes NAME.toml per run and production.queue (the names, cheapest first). The 64-box
spectral scenes with seeds 2-3 are the committed claim_*.toml (seed 1: the pilots).
It also writes the trade-off runs (docs/validation/tradeoff.md, "The trade on the
science") and tradeoff.queue into TRADE_DIR (default OUT_DIR): the 32-box K_odd and A_odd sheets, one independent run per
setting (seed 11), each method's settings varied one at a time from the production
ones (the A_odd sheets: A_ODD_TRADES), and the common reference: the spectral sheet at dt = 0.005, three seeds (21-23).
"""
import math
import sys
from pathlib import Path

SCENE = """[model]
lam = {lam}
mu = 20.0
kappa = 4.0
{odd}[noise]
kT = 1.0
[domain]
n = [{nx}, {ny}]
{spacing}[run]
method = "{method}"
dt = {dt}
steps = {steps}
equilibrate = {eq}
sample_every = {every}
block_samples = {bs}
seed = {seed}
threads = 1
checkpoint_seconds = 120.0
{mesh}[barostat]
target = 0.0
tau = {tau}
"""
SETS = {"K_odd": "K_odd = 6.0\n", "A_odd": "A_odd = 6.0\n", "even": ""}
# box: (spectral n (spacing about 2, the box the mesh's, as `oddmem compare` asks),
# mesh (nx, ny) at a = 1, equilibration and production time)
BOXES = {32: (16, (32, 36), 1000.0, 9000.0),
         48: (24, (48, 56), 2000.0, 8000.0)}
SPEC = dict(lam=20.0, method="spectral", dt=0.02, tau=10.0, mesh="")
MESH = dict(lam=12.0, method="mesh", dt=0.004, tau=1.0, mesh="[mesh]\nC2 = 1.0\n",
            spacing="")


def scene(params, nx, ny, odd, seed, eq_time, run_time, sample_time=0.1):
    """The scene text: a sample every sample_time time units, 20 blocks."""
    dt = params["dt"]
    every = round(sample_time / dt)
    steps = round(run_time / dt)
    return SCENE.format(**params, nx=nx, ny=ny, odd=SETS[odd], seed=seed, every=every,
                        steps=steps, eq=round(eq_time / dt), bs=steps // every // 20)


def main(out, trade_out):
    out.mkdir(parents=True, exist_ok=True)
    trade_out.mkdir(parents=True, exist_ok=True)
    names = []
    for method in ("spectral", "mesh"):
        for box, (n_spec, n_mesh, eq_time, run_time) in BOXES.items():
            if method == "spectral":
                length = f"length = [{n_mesh[0]:.1f}, {n_mesh[1] * math.sqrt(3) / 2:.6f}]\n"
                params, (nx, ny), tag = dict(SPEC, spacing=length), (n_spec, n_spec), f"spec_L{box}"
            else:
                params, (nx, ny), tag = MESH, n_mesh, f"mesh_L{box}"
            for seed in (1, 2, 3):
                for odd in SETS:
                    name = f"{tag}_{odd}_s{seed}"
                    (out / f"{name}.toml").write_text(
                        scene(params, nx, ny, odd, seed, eq_time, run_time))
                    names.append(name)
    # the 48 box, spectral: three more seeds of the odd sets, 2.5 times longer (the odd
    # ratios' errors set by the in-plane statistics, which grow with the run time)
    n_spec, n_mesh, eq_time, _ = BOXES[48]
    length = f"length = [{n_mesh[0]:.1f}, {n_mesh[1] * math.sqrt(3) / 2:.6f}]\n"
    for seed in (4, 5, 6):
        for odd in ("K_odd", "A_odd"):
            name = f"spec_L48_{odd}_s{seed}"
            (out / f"{name}.toml").write_text(scene(dict(SPEC, spacing=length), n_spec,
                                                    n_spec, odd, seed, eq_time, 20000.0))
            names.append(name)
    # the 64 box (spectral 32^2 at spacing 2): the even sheet's seeds 2 and 3
    for seed in (2, 3):
        (out / f"claim_even_s{seed}.toml").write_text(
            scene(dict(SPEC, spacing="spacing = 2.0\n"), 32, 32, "even", seed, 4000.0,
                  36000.0, sample_time=0.4))
        names.append(f"claim_even_s{seed}")
    # cheapest first; the 48-box mesh sheets last, its even reference after its odd sets
    order = ("spec_L", "claim_", "mesh_L32", "mesh_L48_K", "mesh_L48_A", "mesh_L48_e")
    names.sort(key=lambda name: next(i for i, tag in enumerate(order) if name.startswith(tag)))
    (out / "production.queue").write_text("\n".join(names) + "\n")
    (trade_out / "tradeoff.queue").write_text("\n".join(tradeoff(trade_out)) + "\n")


# (name, section, key = value, dt): one change from the production settings per run
SPECTRAL_TRADES = [("dt0.04", None, None, 0.04), ("dt0.01", None, None, 0.01),
                   ("order1", "spectral", "order = 1", 0.02),
                   ("order1_dt0.01", "spectral", "order = 1", 0.01),
                   ("dealias3-2", "spectral", 'dealias = "3/2"', 0.02),
                   ("dealiasnone", "spectral", 'dealias = "none"', 0.02),
                   ("h1.6", "domain", None, 0.008)]
MESH_TRADES = [("dt0.002", None, None, 0.002), ("dt0.005", None, None, 0.005),
               ("euler", "mesh", 'integrator = "euler"', 0.004),
               ("inplane_exp", "mesh", 'inplane = "exponential"', 0.004)]


# the A_odd sheets (the slope of R_A only): the reference, the production settings and
# the cheaper ones
A_ODD_TRADES = ("production", "dt0.04", "order1", "dealiasnone", "h1.6", "dt0.005")


def tradeoff(out):
    """Write the trade-off scenes; return their names, the reference first."""
    n_spec, n_mesh, eq_time, run_time = BOXES[32]
    length = f"length = [{n_mesh[0]:.1f}, {n_mesh[1] * math.sqrt(3) / 2:.6f}]\n"
    names = []
    for odd in ("K_odd", "A_odd"):
        for seed in (21, 22, 23):
            name = f"trade_ref_{odd}_s{seed}"
            (out / f"{name}.toml").write_text(scene(dict(SPEC, spacing=length, dt=0.005),
                                                    n_spec, n_spec, odd, seed, eq_time, run_time))
            names.append(name)
        for method, params, (nx, ny), trades in (
                ("spec", dict(SPEC, spacing=length), (n_spec, n_spec), SPECTRAL_TRADES),
                ("mesh", MESH, n_mesh, MESH_TRADES)):
            for tag, section, line, dt in [("production", None, None, params["dt"])] + trades:
                if odd == "A_odd" and tag not in A_ODD_TRADES:
                    continue
                name = f"trade_{method}_{tag}_{odd}"
                p, n = dict(params, dt=dt), (nx, ny)
                if section == "domain":   # a finer grid (spacing 1.6) in the same box
                    n = (20, 20)
                text = scene(p, *n, odd, 11, eq_time, run_time)
                if line is not None and section != "domain":
                    if f"[{section}]" in text:
                        text = text.replace(f"[{section}]\n", f"[{section}]\n{line}\n")
                    else:
                        text = text.replace("[barostat]", f"[{section}]\n{line}\n[barostat]")
                (out / f"{name}.toml").write_text(text)
                names.append(name)
    return names


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[-1]))
