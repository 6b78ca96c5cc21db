"""Mean stresses of a mesh run from its position snapshots (`[run] snapshot_every`).

Per face, with reference bases ebar_k, current bases e_k (minimum image in the box s L_ref),
strain u_kl = (g_kl - gbar_kl)/2 and the face's stress sigma^{kl} (odd law plus area
potential, mesh.constitutive), it averages over faces and snapshots:

* P_mech = -sigma^{kl} gbar_kl / 2: the pressure the spectral barostat holds,
  -tr<sigma>/2 with sigma the reference-frame (second Piola-Kirchhoff) stress, i.e. minus
  the uniform tension the flexural modes feel in sigma^{kl} d_k f d_l f / 2;
* P_vir = (N kT + W / 2) / (s^2 A_ref): the mesh barostat's virial pressure, from the
  solver's own force pass (MeshSolver.pressure), as a check that the barostat held it;
* X = -<sigma^{kl} ebar_k . du_l> / (2 s), du_l = e_l^xy - s ebar_l, and
  P_bend = -<dE_bend/ds> / (2 s A_ref) at fixed displacements u = r - s rbar and heights
  (central difference): the terms of -dE/dA at fixed u (dE_stretch/ds = A_ref
  sum_faces sigma^{kl} (s gbar_kl + ebar_k . du_l) per face) that the virial holds beside
  P_mech. For the even sheet in equilibrium <P_vir> = P_mech + X + P_bend (the ideal term
  N kT / A of the virial is the equipartition <u . grad E> = kT per in-plane degree of
  freedom); the odd stress adds a term of its own (not computed).

Usage: python mesh_stress.py RUN.h5 [--skip N] [--json OUT.json]
"""
import argparse
import json

import h5py
import numpy as np

from mesh.constitutive import covariant_tensor
from mesh.energy import bending_energy, face_bases
from mesh.solver import MeshSolver
from oddmem.scene import parse_scene


def face_quantities(pos, lat, box, s, gbar, C, C2, ebar):
    e1, e2 = face_bases(pos, lat.faces, box)
    E = np.stack([e1, e2], 1)                      # (F, 2, 3)
    g = np.einsum("fka,fla->fkl", E, E)
    u = 0.5 * (g - gbar)
    sig = np.einsum("ijkl,fkl->fij", C, u)
    if C2:
        det = np.linalg.det(g)
        G = np.log(det / np.linalg.det(gbar))
        sig = sig + 4.0 * C2 * G[:, None, None] * np.linalg.inv(g)
    tr = np.einsum("fkl,kl->f", sig, gbar)
    du = E[:, :, :2] - s * ebar                     # (F, 2, 2): in-plane du_l
    grad = np.einsum("fkl,fka,fla->f", sig, ebar, du)  # sigma^{kl} ebar_k . du_l
    return tr.mean(), grad.mean(), g


def bending_pressure(pos, lat, solver, s, h=1e-5):
    """-dE_bend/ds / (2 s A_ref) at fixed u = r - s rbar and heights (central difference)."""
    shift = np.zeros_like(pos)
    shift[:, :2] = lat.ref[:, :2]
    e = [bending_energy(pos + d * shift, lat, solver.box0 * (s + d), solver.khat)
         for d in (h, -h)]
    return -(e[0] - e[1]) / (2 * h) / (2 * s * solver.area)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--skip", type=int, default=0, help="snapshots to skip at the start")
    ap.add_argument("--json")
    a = ap.parse_args()
    with h5py.File(a.run, "r") as f:
        scene = parse_scene(f.attrs["scene"])
        pos_all = f["snapshots/positions"]
        scales = np.asarray(f["snapshots/box_scale"][...], float).ravel()
        n = len(scales)
        solver = MeshSolver(scene)
        lat = solver.lat
        m = scene.model
        gb = np.array([[solver.gbar[0], solver.gbar[2]], [solver.gbar[2], solver.gbar[1]]])
        C = covariant_tensor(gb, m.lam, m.mu, m.K_odd, m.A_odd)
        ref = lat.ref
        ebar = np.stack(face_bases(ref, lat.faces, lat.box), 1)[:, :, :2]  # (F, 2, 2)
        rows = []
        for i in range(a.skip, n):
            pos = np.asarray(pos_all[i], float)
            s = scales[i]
            box = solver.box0 * s
            tr, grad, _ = face_quantities(pos, lat, box, s, gb, C, solver.C2, ebar)
            p_bend = bending_pressure(pos, lat, solver, s)
            solver.box_scale = s
            p_vir = solver.pressure(pos)
            rows.append((s, -0.5 * tr, -0.5 * grad / s, p_bend, p_vir))
    r = np.array(rows)
    nb = 10
    blocks = np.array([b.mean(0) for b in np.array_split(r, nb)])
    mean, err = r.mean(0), blocks.std(0, ddof=1) / np.sqrt(nb)
    names = ["box_scale", "P_mech", "X_grad", "P_bend", "P_virial"]
    out = {k: {"mean": float(mv), "error": float(ev)} for k, mv, ev in zip(names, mean, err)}
    out["n_snapshots"] = int(len(r))
    out["N_kT_over_A"] = float(solver.n * scene.noise.kT / (solver.area * mean[0] ** 2))
    out["file"] = a.run.split("/")[-1]
    for k in names:
        print(f"{k:10s} {out[k]['mean']: .5f} +- {out[k]['error']:.5f}")
    print(f"N kT / A   {out['N_kT_over_A']:.4f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
