"""`Sheet`: the forces of the discrete T-scheme sheet (S-2) at any positions, without
dynamics (DESIGN 3.4).

A mesh scene's face law (mesh.constitutive, mesh.kernels) on its lattice, in a box of
scale `box_scale` times the reference box: `forces(pos)`, the virial `pressure(pos)` and
the face tables that `forces` fills. `MeshSolver` (mesh.solver) is a Sheet that steps
itself; the linear-response probes (mesh.probe) measure a static Sheet's harmonic
symbols, which the accelerated and exponential steps use (mesh.precondition,
mesh.exponential).
"""
from __future__ import annotations

import numpy as np

from . import kernels as K
from .constitutive import stress_matrix
from .lattice import build_lattice
from .spectra import TriangularDFT


def reference_metric(lat):
    """(gb11, gb22, gb12, det gb) of the reference triangle of lattice `lat`."""
    ref_e1 = lat.ref[lat.faces[0, 1]] - lat.ref[lat.faces[0, 0]]
    ref_e2 = lat.ref[lat.faces[0, 2]] - lat.ref[lat.faces[0, 0]]
    gb = np.array([[ref_e1 @ ref_e1, ref_e1 @ ref_e2], [ref_e1 @ ref_e2, ref_e2 @ ref_e2]])
    return np.array([gb[0, 0], gb[1, 1], gb[0, 1], np.linalg.det(gb)])


class Sheet:
    """The sheet of a mesh scene at rest: lattice, face law, positions (the reference
    ones), box scale 1, and the buffers of one force evaluation (allocated once)."""

    def __init__(self, scene):
        m = scene.model
        self.scene = scene
        self.lat = lat = build_lattice(*scene.domain.n)
        self.n = lat.n_vertices
        self.gbar = reference_metric(lat)
        gb = np.array([[self.gbar[0], self.gbar[2]], [self.gbar[2], self.gbar[1]]])
        self.material = K.Material(
            gbar=self.gbar, S=stress_matrix(gb, m.lam, m.mu, m.K_odd, m.A_odd),
            C2=float(scene.mesh.C2), paper=scene.mesh.force == "paper",
            weight_ref=0.5 * np.sqrt(self.gbar[3]), khat=2.0 * m.kappa / np.sqrt(3.0))
        self.box0 = np.array(lat.box)
        self.kT = scene.noise.kT
        self.pos = lat.ref.copy()
        self.box_scale = 1.0
        # structure-of-arrays stencil layout with ghost columns (mesh.kernels)
        nf = len(lat.faces)
        self.P = np.zeros((3, lat.ny, lat.nx + 2))
        self.work = K.Workspace(
            NRM=np.zeros((2, 6, lat.ny, lat.nx + 2)), FF=np.zeros((2, 6, lat.ny, lat.nx + 2)),
            VIR=np.zeros((lat.ny, 2 * lat.nx + 1)), SC=np.zeros((lat.ny, 3, lat.nx + 2)),
            uniforms=np.zeros((lat.ny, 3 * lat.nx)),  # the step's RNG scratch, one row per row
            pressure=np.full(1, np.nan))
        # per-face tables (face id order of mesh.lattice), filled by forces()
        self.face_force = np.zeros((nf, 6))
        self.face_normal = np.zeros((nf, 4))
        self.dft = TriangularDFT(lat.nx, lat.ny)
        self.qx, self.qy = self.dft.qx, self.dft.qy
        self.area = lat.area
        self.parallel = False

    # the face law's numbers by name (mesh.energy, tests); khat = 0 switches bending off
    @property
    def khat(self):
        return self.material.khat

    @khat.setter
    def khat(self, value):
        self.material = self.material._replace(khat=float(value))

    @property
    def C2(self):
        return self.material.C2

    @property
    def weight_ref(self):
        return self.material.weight_ref

    def forces(self, pos=None):
        """Total force (N, 3) on every vertex at pos (default: current positions)."""
        pos = self.pos if pos is None else np.ascontiguousarray(pos, float)
        self._passes(pos)
        out = np.empty((self.n, 3))
        K.gather_forces(self.work.FF, self.lat.nx, out)
        return out

    def pressure(self, pos=None):
        """Virial pressure P = (N kT + W/2) / (s^2 A_ref) at pos (supplement S-2 "Barostat")."""
        pos = self.pos if pos is None else np.ascontiguousarray(pos, float)
        self._passes(pos)
        w = K.virial_sum(self.work.VIR)
        return (self.n * self.kT + 0.5 * w) / (self.area * self.box_scale ** 2)

    def _passes(self, pos):
        lat = self.lat
        lx, ly = self.box0 * self.box_scale
        K.pack_positions(pos, lat.nx, self.P)
        K.forces_pass(self.parallel, self.P, lat.nx, lx, ly, self.material, self.work)
        K.unpack_faces(self.work.NRM, self.work.FF, lat.nx, self.face_normal,
                       self.face_force)
