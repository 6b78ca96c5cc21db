"""What `oddmem run` tells a user whose scene asks for `[acceleration]`.

The numbers are measurements (docs/validation/acceleration.md), not bounds; each line
names where it was measured so a user can judge how far it carries to their scene.
"""
from __future__ import annotations

# spectral, kappa/kT = 1, lam = mu = 20, zero pressure, reference "measured": 3.13e-4
# survived 8000 steps at 32^2 and 64^2 (benchmarks/acceleration.py --dt-limit) but blew
# up within 30000 steps at 32^2 (--bias); 1.56e-4 ran clean in all runs
MEASURED_STABLE_DT = 1.56e-4
# and its dt bias (--bias, 32^2): C_ff(q_min) 0.0458 / 0.0760 / 0.0789 and mean |grad f|^2
# 0.2002 / 0.2146 / 0.2173 at dt = 1.56e-4 / 7.8e-5 / 3.9e-5
MEASURED_ACCURATE_DT = 7.8e-5
BARE_STABLE_DT = None          # none found down to 3.9e-5 at 32^2 and 64^2

# odd moduli, anharmonic, fixed box, kappa/kT = 1, lam = mu = 5, odd modulus = 5:
# plain against accelerated ("measured"), `oddmem compare` (16^2: acceleration.md
# section 4; 32^2: acceleration_odd.md)
ODD_FINDING = {
    # 32^2 (docs/validation/acceleration_odd.md): band means over |q| bins, accelerated
    # at dt = 1.25e-4 and 6.25e-5 agreeing within 1 % (not the accelerated dt bias)
    "spectral": ("measured at 16^2 and 32^2, kappa/kT = 1, lam = mu = 5 (fixed box): with "
                 "K_odd = 5 the accelerated C_u1u2 is 6.0 +- 0.5 % smaller in magnitude "
                 "at |q| = 0.7-2.2 and C_ff 4 +- 0.5 % (|q| = 0.7-1.4) to 12 +- 2 % "
                 "(|q| < 0.7) larger than the plain one at 32^2 (compare disagrees, max |z| "
                 "5.2 > 4.1); with A_odd = 5 compare agrees (max |z| 2.9; C_ff at |q| < 0.7 "
                 "+7 +- 2 %); at kappa/kT = 1e3 (36^2, zero pressure, bare factors) A_odd = 6 "
                 "gave C_ff(|q| < 0.4) 28 +- 5 % below plain; use plain dynamics for odd "
                 "production runs"),
    # mesh, kappa/kT = 1, lam = mu = 20, C2 = 1, odd modulus 10, 16x16 and 32x32
    # (docs/validation/acceleration_mesh.md)
    "mesh": ("measured on the mesh at kappa/kT = 1, lam = mu = 20, C2 = 1, 16x16 and 32x32: "
             "C_ff and the diagonal C_uu agree within 5-10 %, but the accelerated C_u1u2 is "
             "10-30 % smaller with K_odd = 10 and about half with A_odd = 10 (32x32: chi^2 "
             "161/55); use plain dynamics for odd production runs"),
}
# mesh, kappa/kT = 1: "measured" factors at 0.41-0.5 of the accelerated linear dt limit
# blew up at 32x32 and 36x36, at 72x72 even at 0.2 unless max_factor <= 1e4
MESH_SAFE_FRACTION = 0.2
MESH_LARGE_SHEET_CAP = 1e4


def run_notes(scene):
    """Lines (without the 'oddmem: ' prefix) for `oddmem run` about [acceleration]."""
    acc = scene.acceleration
    if acc is None:
        return []
    notes = []
    if scene.has_odd:
        notes.append("warning: odd moduli with [acceleration]: the anharmonic steady state "
                     "is not Boltzmann and may depend on the mobility; "
                     + ODD_FINDING[scene.run.method] + " (docs/validation/acceleration"
                     + ("_mesh.md)" if scene.run.method == "mesh" else
                        "_odd.md, acceleration.md)"))
    if scene.model.kappa <= 0:
        return notes
    if scene.run.method == "mesh":
        return notes + mesh_notes(scene)
    strong = scene.noise.kT / scene.model.kappa >= 0.1
    if acc.reference == "bare" and acc.flexural and strong:
        notes.append("warning: [acceleration] reference = \"bare\" at kT/kappa >= 0.1 makes "
                     "the explicit nonlinear terms stiff at small q (no stable dt found "
                     "down to 4e-5 at 32^2 and 64^2, kappa/kT = 1); use \"measured\"")
    elif strong and scene.run.dt > MEASURED_STABLE_DT:
        notes.append(f"warning: [run] dt = {scene.run.dt:g} exceeds the stability limit "
                     f"measured with [acceleration] at kappa/kT = 1, lam = mu = 20 "
                     f"({MEASURED_STABLE_DT:g}, docs/spectral.md)")
    elif strong and scene.run.dt > MEASURED_ACCURATE_DT:
        notes.append(f"note: with [acceleration] at kappa/kT = 1, lam = mu = 20, 32^2, "
                     f"dt = 1.56e-4 biased C_ff(q_min) by -42 % against dt = 3.9e-5, and "
                     f"{MEASURED_ACCURATE_DT:g} by -4 %; check your dt = {scene.run.dt:g} "
                     "with a second, smaller one (docs/spectral.md)")
    if scene.barostat is not None:
        notes.append("note: with [barostat] the box strain is not accelerated, and the "
                     "Berendsen box couples to the modes' time scales: small-box statics "
                     "can differ from plain runs (docs/validation/acceleration.md)")
    return notes


def mesh_notes(scene):
    """The mesh's measured stability advice for accelerated runs at kT/kappa >= 0.1."""
    if scene.noise.kT / scene.model.kappa < 0.1:
        return []
    cap = scene.acceleration.max_factor
    large = max(scene.domain.n) >= 64 and (cap is None or cap > MESH_LARGE_SHEET_CAP)
    return [f"note: with [acceleration] at kappa/kT = 1 the mesh blew up above "
            f"{MESH_SAFE_FRACTION:g} of the accelerated linear dt limit on 32x32-72x72 "
            "sheets" + (f", and on 72x72 without max_factor <= {MESH_LARGE_SHEET_CAP:g}"
                        if large else "")
            + " (docs/validation/acceleration_mesh.md)"]
