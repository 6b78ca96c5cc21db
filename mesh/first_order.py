"""First-order flexural stiffening of the discrete sheet, computed from its own energy.

The lattice counterpart of `compare.theory.one_loop_kappa_shift` (docs/validation/tradeoff.md 1.2).
At a static height field f with the in-plane positions relaxed (and, with a barostat, the
isotropic box scale; DESIGN 3.5), the mesh's stretching energy is quartic in f at small f:

    E4(f) = E_s(f; u = 0) - (1/2) G(f)^T H^+ G(f),

with G = dE_s/d(u, eps0) at u = 0 (quadratic in f) and H the in-plane Hessian of the flat
sheet (paper S-2 energies, `mesh.energy`). This is the FvK order of the mesh: its exact
metric strain and dihedral springs add terms that scale with kT/kappa at fixed
g = kT Y / kappa^2, which are left out here. First-order perturbation theory in E4 for a
real plane wave a_m phi_m (phi = cos, sin of q . r over the vertices) gives

    delta k_m = 12 c_mm <a_m^2> + 2 sum_{n != m} c_mn <a_n^2>,  E4 = sum c_mn a_m^2 a_n^2 + ...

with the lattice's harmonic <a_n^2> = kT / b_n, b_n = S(q_n) phi_n . phi_n
(`mesh.probe.flexural_symbol`); delta k_m / b_m is delta kappa(q) / kappa_lat(q). The
quartic coefficients come from E4 by polarisation: c_mm = E4(h phi_m) / h^4 and
2 c_mn h^4 = E4(h(phi_m + phi_n)) + E4(h(phi_m - phi_n)) - 2 E4(h phi_m) - 2 E4(h phi_n).
"""
from __future__ import annotations

import numpy as np

from .energy import total_energy
from .probe import flexural_symbol, static_solver

AMPLITUDE = 1e-3  # static corrugation height: E4 ~ h^4, the next order is ~ (h q)^2 smaller


class RelaxedSheet:
    """The flat sheet of a mesh scene at T = 0 with its in-plane positions (and the
    isotropic box scale eps0 when relax_box) eliminated exactly at quadratic order."""

    def __init__(self, scene, relax_box):
        if scene.has_odd:
            raise ValueError("mesh.first_order needs even moduli: odd stresses have no "
                             "energy to expand (K_odd = A_odd = 0)")
        self.solver = s = static_solver(scene)
        self.bending_solver = static_solver(scene)
        s.khat = 0.0  # stretching only: the FvK-order quartic interaction
        self.ref = s.lat.ref.copy()
        self.relax_box = relax_box
        self.n_free = 2 * s.n + (1 if relax_box else 0)
        self.hessian_pinv = np.linalg.pinv(self._hessian(), rcond=1e-10, hermitian=True)

    def gradient(self, x, heights):
        """dE_s / d(u, eps0) at in-plane displacements x[:2N] (box-scaled with the
        positions, as the barostat scales them) and x[2N] = eps0."""
        s, n = self.solver, self.solver.n
        scale = 1.0 + (x[2 * n] if self.relax_box else 0.0)
        pos = np.empty((n, 3))
        pos[:, :2] = scale * (self.ref[:, :2] + x[:2 * n].reshape(n, 2))
        pos[:, 2] = heights
        s.box_scale = scale
        try:
            g = np.empty(self.n_free)
            g[:2 * n] = (-scale * s.forces(pos)[:, :2]).ravel()
            if self.relax_box:  # kT = 0: the virial pressure is -dE/dA (tests/mesh)
                g[2 * n] = -2.0 * s.pressure(pos) * s.area * scale
        finally:
            s.box_scale = 1.0
        return g

    def _hessian(self, step=1e-6):
        flat = np.zeros(self.solver.n)
        H = np.empty((self.n_free, self.n_free))
        for j in range(self.n_free):
            dx = np.zeros(self.n_free)
            dx[j] = step
            H[:, j] = (self.gradient(dx, flat) - self.gradient(-dx, flat)) / (2 * step)
        return 0.5 * (H + H.T)

    def quartic_energy(self, heights):
        """E4(f): stretching energy at u = 0 minus the in-plane (and box) relaxation."""
        pos = self.ref.copy()
        pos[:, 2] = heights
        g = self.gradient(np.zeros(self.n_free), heights)
        return total_energy(self.solver, pos) - 0.5 * g @ self.hessian_pinv @ g

    def bending_stiffness(self, q, phi):
        """b = S(q) phi . phi: E_bend = b a^2 / 2 for the height field a phi."""
        return flexural_symbol(self.bending_solver, tuple(q)) * (phi @ phi)


def real_modes(solver):
    """[(q, phi)]: one cos and one sin wave per +-q pair of the lattice's wavevectors
    (only cos where -q is q modulo the reciprocal lattice); q = 0 left out."""
    ref = solver.lat.ref[:, :2]
    QX, QY = np.meshgrid(solver.dft.qx, solver.dft.qy)
    qs = np.stack([QX.ravel(), QY.ravel()], 1)
    waves = np.exp(1j * (ref @ qs.T))
    modes, seen = [], set()
    for j, q in enumerate(qs):
        if j in seen or not q.any():
            continue
        partner = int(np.argmax(np.abs(waves.conj().T @ waves[:, j].conj())))
        seen.update((j, partner))
        cos, sin = waves[:, j].real, waves[:, j].imag
        modes.append((q, cos))
        if sin @ sin > 1e-12 * (cos @ cos):
            modes.append((q, sin))
    return modes


def first_order_shift(quartic_energy, modes, stiffness, m, kT, amplitude=AMPLITUDE):
    """delta k_m / b_m of real mode m (module docstring) for any quartic interaction:
    quartic_energy(heights), modes [(q, phi)], stiffness[n] = b_n. Returns
    {"self", "others", "total"} (self: the mode's own a_m^4 term)."""
    h = amplitude
    phi_m, b_m = modes[m][1], stiffness[m]
    e_m = quartic_energy(h * phi_m)
    own = 12 * (e_m / h ** 4) * kT / b_m
    others = 0.0
    for j, (_, phi) in enumerate(modes):
        if j == m:
            continue
        pair = quartic_energy(h * (phi_m + phi)) + quartic_energy(h * (phi_m - phi))
        c_mn = (pair - 2 * e_m - 2 * quartic_energy(h * phi)) / (2 * h ** 4)
        others += 2 * c_mn * kT / stiffness[j]
    return {"self": own / b_m, "others": others / b_m, "total": (own + others) / b_m}


def first_order_kappa_shift(scene, q, relax_box=None):
    """delta kappa(q) / kappa_lat(q) of the mesh scene's sheet at its kT, to first order in
    its relaxed quartic interaction; q = (qx, qy) one of the lattice's wavevectors.
    relax_box: the isotropic barostat's zero-pressure box (default: as the scene says)."""
    relax_box = scene.barostat is not None if relax_box is None else relax_box
    sheet = RelaxedSheet(scene, relax_box)
    modes = real_modes(sheet.solver)
    m = next(j for j, (k, _) in enumerate(modes) if np.allclose(k, q))
    stiffness = [sheet.bending_stiffness(k, phi) for k, phi in modes]
    return first_order_shift(sheet.quartic_energy, modes, stiffness, m, scene.noise.kT)
