# %% [markdown]
# # oddmem in an afternoon: an odd membrane, two methods, one answer
#
# This script (cells marked `# %%`, so it opens as a notebook in VS Code, Spyder or
# Jupyter via jupytext) builds a scene in Python, runs it with both methods (the
# pseudo-spectral continuum solver and the paper's triangular mesh), fits the spectra,
# compares the two runs and plots them against harmonic theory.
#
# The membrane: lam = mu = 2, kappa = 1 and an odd modulus A_odd = 1, at kT = 1e-3, in a
# zero-pressure box of 16 x 16 sqrt(3)/2 (the mesh's 16 x 16 lattice). At kappa/kT = 1000
# its thermal length is ~170, far beyond the box: the harmonic regime, where theory is
# exact and both methods must reproduce it. The odd modulus shows as a non-zero
# cross-correlation C_u1u2(q, 0), which an even membrane does not have.
#
# Run it: `python docs/tutorial.py` (about 15 s of CPU on one core). Sizes come from the
# environment: ODDMEM_TUTORIAL_TIME (simulated time units per run, default 2000; CI uses
# 300) and ODDMEM_TUTORIAL_OUT (output folder, default ./tutorial_output).

# %%
import json
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import oddmem  # noqa: E402

TIME = float(os.environ.get("ODDMEM_TUTORIAL_TIME", "2000"))
OUT = os.environ.get("ODDMEM_TUTORIAL_OUT", "tutorial_output")
os.makedirs(OUT, exist_ok=True)
N_BLOCKS = 40  # blocks per run: the standard errors come from the block means

# %% [markdown]
# ## 1. A scene, built in Python
# Start from the shipped default scene and derive a variant: `replace` takes
# "section.key" paths, returns a new validated scene (a typo raises `SceneError` naming
# the key) and leaves the original untouched. Scenes are immutable.

# %%
row = math.sqrt(3) / 2  # the mesh's row height: its box is 16 x 16 sqrt(3)/2
dt, every = 0.2, 5      # spectral: the linear terms are exact, dt is limited by accuracy
samples = int(TIME / (dt * every))
spectral = oddmem.Scene.default().replace({
    "model.lam": 2.0, "model.mu": 2.0, "model.kappa": 1.0, "model.A_odd": 1.0,
    "noise.kT": 1e-3,
    "domain.n": [16, 16], "domain.spacing": None, "domain.length": [16.0, 16 * row],
    "run.dt": dt, "run.sample_every": every, "run.block_samples": samples // N_BLOCKS,
    "run.steps": samples // N_BLOCKS * N_BLOCKS * every,
    "run.equilibrate": int(100 / dt), "run.initial": "harmonic", "run.seed": 3,
})
print(spectral.to_toml())  # the canonical text that the run file will store

# %% [markdown]
# ## 2. What theory expects
# `oddmem.theory` returns the object behind `oddmem theory --json`: thermal lengths, the
# predicted exponents and the harmonic (q, 0) curves on the scene's own wavevectors.

# %%
theory = oddmem.theory(spectral)
print(f"l_th = {theory['l_th']:.3g} (box {16:g}): harmonic regime")
print("harmonic C_u1u2(q, 0):", np.round(theory["harmonic"]["u1u2"][:3], 8))

# %% [markdown]
# ## 3. Run it with the spectral method
# `oddmem.run` writes the same file as `oddmem run` (checkpointed, resumable with
# `resume=True`) and returns it opened: arrays, the scene and provenance.

# %%
spec = oddmem.run(spectral, f"{OUT}/spectral.h5", overwrite=True, progress=False)
print(spec.method, spec.n_samples, "samples; C_ff shape", spec.spectra["ff"].shape)

# %% [markdown]
# ## 4. The same membrane on the mesh
# The mesh's explicit step is limited by the lattice's linear stability (dt < 0.048 for
# kappa = D_f = 1); `oddmem.run` refuses a dt above it before anything is written.

# %%
mesh_dt, mesh_every = 0.02, 50
mesh = spectral.replace({"run.method": "mesh", "run.dt": mesh_dt,
                         "run.sample_every": mesh_every,
                         "run.steps": samples // N_BLOCKS * N_BLOCKS * mesh_every,
                         "run.equilibrate": int(100 / mesh_dt), "run.initial": "flat"})
lattice = oddmem.run(mesh, f"{OUT}/mesh.h5", overwrite=True, progress=False)
print(lattice.method, lattice.n_samples, "samples; mean pressure", f"{lattice.pressure:.2g}")

# %% [markdown]
# ## 5. Fit and compare
# `oddmem.fit` and `oddmem.compare` return the `--json` objects of `oddmem fit` and
# `oddmem compare`. The fit's effective moduli invert the harmonic formulas point by
# point: here kappa^R(q) must stay at the bare kappa = 1 at small q (no anomalous
# stiffening; the fitted exponents are meaningless when l_th is far beyond the box, their
# fit window lies above q_th). At larger q the mesh's lattice bending symbol lowers it
# (-16 % at q = 1.2, -23 % at 1.6 in a 2000-unit run): a known discretization shift, which
# `compare` leaves out by its lattice rule. `compare` says whether the two runs agree at 99 % confidence over all
# matched points of the four spectra (compare/agreement.py states the rule).

# %%
fits = {r.method: oddmem.fit(r) for r in (spec, lattice)}
kappa_R = {}
for method, f in fits.items():
    eff = f["effective_moduli"]
    kappa_R[method] = float(np.mean(eff["kappa"][:2]))     # the two smallest q
    print(f"{method:>8s}: kappa^R(q) at the 4 smallest q: {np.round(eff['kappa'][:4], 3)}")
agreement = oddmem.compare(spec, lattice)
print("agree:", agreement["agree"], f"(max |z| {agreement['max_abs_z']:.2f} <= "
      f"{agreement['z_threshold']:.2f})")

# %% [markdown]
# ## 6. Plot the (q, 0) cuts against harmonic theory
# The spectra are plain arrays in numpy fftfreq order; `to_xarray()` gives the same data
# with coordinates (`pip install "oddmem[xarray]"`). Error bars: the spread of the block
# means over sqrt(blocks) (`oddmem fit` also corrects for their autocorrelation).

# %%
def axis_cut(r, values):
    """(q, mean, standard error) of per-block values (blocks, ny, nx) along (q > 0, 0)."""
    k = slice(1, len(r.qx) // 2)
    cut = values[:, 0, k]
    return r.qx[k], cut.mean(0), cut.std(0, ddof=1) / np.sqrt(len(cut))


fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
h = theory["harmonic"]
for r, style in ((spec, "o"), (lattice, "s")):
    for ax, values in ((axes[0], r.blocks["ff"]), (axes[1], r.blocks["uu"][..., 0, 1].real)):
        ax.errorbar(*axis_cut(r, values), fmt=style, mfc="none", capsize=2, label=r.method)
axes[0].set(xscale="log", yscale="log")
axes[1].set(xscale="log")
axes[0].plot(h["q"], h["ff"], "k-", label="harmonic theory")
axes[1].plot(h["q"], h["u1u2"], "k-", label="harmonic theory")
axes[0].set(xlabel="q", ylabel="C_ff(q, 0)", title="height")
axes[1].set(xlabel="q", ylabel="Re C_u1u2(q, 0)", title="odd in-plane cross-correlation")
axes[1].axhline(0, color="0.7", lw=0.8)
axes[0].legend()
fig.savefig(f"{OUT}/tutorial.png", dpi=120)

# %%
summary = {"time": TIME, "files": [spec.path, lattice.path],
           "kappa_R": kappa_R,
           "agree": bool(agreement["agree"]), "max_abs_z": agreement["max_abs_z"],
           "threshold": agreement["z_threshold"], "figure": f"{OUT}/tutorial.png"}
with open(f"{OUT}/summary.json", "w") as fh:
    json.dump(summary, fh, indent=1)
print(json.dumps(summary))
