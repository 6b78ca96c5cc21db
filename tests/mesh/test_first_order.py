"""mesh.first_order: the sheet's relaxed quartic interaction and its first-order kappa shift.

Two exact checks: the perturbation step (polarisation + Wick) applied to the continuum
FvK quartic interaction reproduces compare.theory.one_loop_kappa_shift to rounding, and
the mesh's relaxed quartic energy of static corrugations tends to FvK's with an O((qa)^2)
error (the discrete gradients of the faces).
"""
import numpy as np
import pytest

from compare.theory import one_loop_kappa_shift, young_modulus
from mesh.first_order import RelaxedSheet, first_order_kappa_shift, first_order_shift

LAM, MU, KT, KAPPA = 4.0, 4.0, 0.1, 1.0


class ContinuumFvK:
    """Exact FvK quartic energy of plane-wave height fields in an Lx x Ly periodic box at
    the barostat's zero pressure: in-plane relaxed (k != 0: Y |P_T s P_T|^2 / 2) and the
    isotropic mean strain relaxed (k = 0: mu |dev s|^2). s = (1/2) grad f grad f, computed
    on an m x m grid that resolves it exactly."""

    def __init__(self, lx, ly, m):
        self.lx, self.ly = lx, ly
        self.X, self.Y = np.meshgrid(np.arange(m) * lx / m, np.arange(m) * ly / m)
        qx, qy = np.meshgrid(2 * np.pi * np.fft.fftfreq(m, lx / m),
                             2 * np.pi * np.fft.fftfreq(m, ly / m))
        q = np.hypot(qx, qy)
        q[0, 0] = 1.0
        self.tx, self.ty = -qy / q, qx / q

    def slopes(self, waves):
        """(f_x, f_y) of sum h cos(k . r + phase) over waves [(h, kx, ky, phase)]."""
        s = [-h * np.sin(kx * self.X + ky * self.Y + ph) for h, kx, ky, ph in waves]
        return (sum(si * w[1] for si, w in zip(s, waves)),
                sum(si * w[2] for si, w in zip(s, waves)))

    def energy(self, waves):
        fx, fy = self.slopes(waves)
        sxx, syy, sxy = (np.fft.fft2(a) / a.size for a in (fx * fx / 2, fy * fy / 2,
                                                              fx * fy / 2))
        a, b, c = sxx[0, 0].real, syy[0, 0].real, sxy[0, 0].real
        area = self.lx * self.ly
        mean = area * MU * (0.5 * (a - b) ** 2 + 2 * c * c)
        proj = self.tx ** 2 * sxx + self.ty ** 2 * syy + 2 * self.tx * self.ty * sxy
        proj[0, 0] = 0.0
        return mean + 0.5 * area * young_modulus(LAM, MU) * np.sum(np.abs(proj) ** 2)


def test_first_order_step_reproduces_the_continuum_one_loop_sum():
    n = 8
    lx, ly = float(n), n * np.sqrt(3) / 2
    fvk = ContinuumFvK(lx, ly, 4 * n)
    kx = 2 * np.pi * np.fft.fftfreq(n, 1.0)
    ky = 2 * np.pi * np.fft.fftfreq(n, ly / n)
    waves = []  # modes as (k, (kx, ky, phase)); Nyquist lines left out as in one_loop
    for j, b in enumerate(ky):
        for i, a in enumerate(kx):
            if i != n // 2 and j != n // 2 and (b > 0 or (b == 0 and a > 0)):
                waves += [((a, b), (a, b, 0.0)), ((a, b), (a, b, -np.pi / 2))]

    def quartic(heights):  # heights: amplitudes over the mode list
        return fvk.energy([(h, *w) for h, (_, w) in zip(heights, waves) if h])

    modes = [(k, np.eye(len(waves))[j]) for j, (k, _) in enumerate(waves)]
    area = lx * ly
    stiffness = [KAPPA * (k[0] ** 2 + k[1] ** 2) ** 2 * area / 2 for k, _ in modes]
    for axis in (1, 2):
        q = (kx[axis], 0.0)
        m = next(j for j, (k, w) in enumerate(waves) if np.allclose(k, q) and w[2] == 0)
        got = first_order_shift(quartic, modes, stiffness, m, KT, amplitude=1.0)
        want = one_loop_kappa_shift(np.array(q), kx, ky, area, KT, KAPPA, LAM, MU)
        assert got["total"] == pytest.approx(want["total"], rel=1e-10)


@pytest.fixture
def sheet16(scene_of):
    return RelaxedSheet(scene_of(n=(16, 16), lam=LAM, mu=MU, kappa=KAPPA), relax_box=True)


@pytest.mark.parametrize("direction", [(1, 0), (0, 1), (1, 1)])
def test_relaxed_quartic_energy_tends_to_fvk_as_q_squared(sheet16, direction):
    """Single corrugations and a pair (the cross term behind the exchange sum) at q and 2q:
    the relative error falls by about 4 when q halves, and is < 2.5 (qa)^2."""
    s = sheet16.solver
    lx, ly = s.box0
    fvk = ContinuumFvK(lx, ly, 128)
    ref = s.lat.ref
    h = 1e-3
    errors = []
    for k in (1, 2):
        q = (2 * np.pi * k * direction[0] / lx, 2 * np.pi * k * direction[1] / ly)
        other = (2 * np.pi * k / lx, 0.0) if direction != (1, 0) else (0.0, 2 * np.pi * k / ly)
        waves = [(h, *q, 0.0), (h, *other, 0.3)]
        for w in (waves[:1], waves):
            heights = sum(a * np.cos(ref[:, 0] * kx + ref[:, 1] * ky + ph)
                          for a, kx, ky, ph in w)
            errors.append((np.hypot(*q), sheet16.quartic_energy(heights) / fvk.energy(w) - 1))
    for (q1, e1), (q2, e2) in zip(errors[:2], errors[2:]):
        assert abs(e1) < 2.5 * q1 ** 2 and abs(e2) < 2.5 * q2 ** 2
        assert 3.0 < e2 / e1 < 5.0, (e1, e2)


def test_lattice_first_order_shift_is_positive_and_near_the_continuum(scene_of):
    """16^2 sheet at the barostat's zero pressure: the lattice exchange sum runs over the
    triangular zone, with lattice vertices and the lattice bending symbol; at q_min it is
    within 15 % of the continuum sum (measured +8.5 %), at 2 q_min within 25 % (+16 %)."""
    scene = scene_of(n=(16, 16), lam=LAM, mu=MU, kappa=KAPPA, kT=KT, barostat=(0.0, 10.0))
    lx, ly = 16.0, 16 * np.sqrt(3) / 2
    kx, ky = 2 * np.pi * np.fft.fftfreq(16, 1.0), 2 * np.pi * np.fft.fftfreq(16, ly / 16)
    for axis, tol in ((1, 0.15), (2, 0.25)):
        q = (kx[axis], 0.0)
        lat = first_order_kappa_shift(scene, q)["total"]
        con = one_loop_kappa_shift(np.array(q), kx, ky, lx * ly, KT, KAPPA, LAM, MU)["total"]
        assert 0 < lat and abs(lat / con - 1) < tol, (lat, con)


def test_odd_moduli_are_refused(scene_of):
    with pytest.raises(ValueError, match="even moduli"):
        RelaxedSheet(scene_of(n=(8, 8), K_odd=0.5), relax_box=True)
