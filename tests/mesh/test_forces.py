"""Mesh forces at T = 0: gradients of the energy, the odd stress formulas, a force-free lattice."""
import numpy as np
import pytest

from mesh.constitutive import odd_stress_explicit, stress
from mesh.energy import face_bases, metrics, stretching_energy_per_face, total_energy
from mesh.solver import MeshSolver
from mesh.spectra import TriangularDFT


def perturbed(solver, amplitude=0.08, seed=0):
    rng = np.random.default_rng(seed)
    return solver.pos + amplitude * rng.standard_normal(solver.pos.shape)


def fd_gradient(fun, pos, h=1e-5):
    grad = np.zeros_like(pos)
    for idx in np.ndindex(pos.shape):
        p, m = pos.copy(), pos.copy()
        p[idx] += h
        m[idx] -= h
        grad[idx] = (fun(p) - fun(m)) / (2 * h)
    return grad


@pytest.mark.parametrize("C2", [0.0, 0.7])
def test_conservative_force_is_minus_grad_energy(scene_of, C2):
    s = MeshSolver(scene_of(n=(6, 6), lam=2.0, mu=1.5, kappa=1.3, C2=C2))
    pos = perturbed(s)
    s.box_scale = 1.03  # a rescaled box: minimum image with the current box
    force = s.forces(pos)
    grad = fd_gradient(lambda p: total_energy(s, p), pos)
    err = np.abs(force + grad).max() / np.abs(grad).max()
    assert err < 1e-6, err


def test_paper_force_is_area_ratio_times_minus_grad_face_energy(scene_of):
    kw = dict(n=(6, 6), lam=2.0, mu=1.5, kappa=1.0, C2=0.4)
    paper = MeshSolver(scene_of(force="paper", **kw))
    paper.khat = 0.0  # face_force also carries the face's dihedral share: compare stretching
    pos = perturbed(paper, seed=3)
    paper.forces(pos)  # fills face_force with the paper's per-face forces
    gb = np.array([[1.0, 0.5], [0.5, 1.0]])
    e1, e2 = face_bases(pos, paper.lat.faces, paper.box0)
    area_ratio = (0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)) / (np.sqrt(3) / 4)
    for f in (0, 7, 31, 50):
        def face_energy(p, f=f):
            return stretching_energy_per_face(p, paper.lat, paper.box0, gb, 2.0, 1.5,
                                              0.4)[f]
        g = fd_gradient(face_energy, pos)[paper.lat.faces[f]]
        expected = -area_ratio[f] * g
        got = np.stack([-(paper.face_force[f, :3] + paper.face_force[f, 3:]),
                        paper.face_force[f, :3], paper.face_force[f, 3:]])
        assert np.abs(got - expected).max() < 1e-6 * np.abs(expected).max()


def random_metric(rng):
    e = rng.standard_normal((2, 2)) + np.array([[1.0, 0.0], [0.4, 1.0]])
    if np.linalg.det(e) < 0:
        e[1] *= -1
    return e @ e.T


def test_odd_stress_matches_supplement_formulas():
    rng = np.random.default_rng(5)
    for _ in range(20):
        gbar, g = random_metric(rng), random_metric(rng)
        K_odd, A_odd = rng.normal(size=2)
        odd = stress(g, gbar, 0.0, 0.0, K_odd, A_odd)
        assert np.allclose(odd, odd_stress_explicit(g, gbar, K_odd, A_odd), rtol=1e-12,
                           atol=1e-12)


def test_kernel_stress_equals_reference_stress(scene_of):
    """The kernel's face forces equal -A_ref sigma^{ik} e_k with the reference stress."""
    s = MeshSolver(scene_of(n=(6, 6), lam=1.2, mu=0.9, K_odd=0.7, A_odd=-0.4, C2=0.3))
    s.khat = 0.0  # stretching part of face_force only
    pos = perturbed(s, 0.05, seed=9)
    s.forces(pos)
    e1, e2 = face_bases(pos, s.lat.faces, s.box0)
    g = metrics(e1, e2)
    gb = np.array([[1.0, 0.5], [0.5, 1.0]])
    for f in (0, 5, 40):
        sig = stress(g[f], gb, 1.2, 0.9, 0.7, -0.4, 0.3)
        f2 = -s.weight_ref * (sig[0, 0] * e1[f] + sig[0, 1] * e2[f])
        f3 = -s.weight_ref * (sig[1, 0] * e1[f] + sig[1, 1] * e2[f])
        assert np.allclose(s.face_force[f], np.r_[f2, f3], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("C2", [0.0, 0.3])
def test_paper_force_with_odd_moduli_beyond_linear_order(scene_of, C2):
    """force = "paper" with K_odd, A_odd at ~10 % strains: each face's forces are
    -A_current sigma^{ik} e_k with the reference stress of its (nonlinear) metric strain,
    i.e. (A_current / A_ref) times the conservative variant's; the area factor is not
    negligible here (some face areas differ from the reference by > 10 %)."""
    kw = dict(n=(6, 6), lam=1.2, mu=0.9, K_odd=0.7, A_odd=-0.4, C2=C2)
    paper = MeshSolver(scene_of(force="paper", **kw))
    paper.khat = 0.0  # stretching part of face_force only
    pos = perturbed(paper, 0.1, seed=12)
    paper.forces(pos)
    e1, e2 = face_bases(pos, paper.lat.faces, paper.box0)
    g = metrics(e1, e2)
    gb = np.array([[1.0, 0.5], [0.5, 1.0]])
    a_cur = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
    a_ref = np.sqrt(3) / 4
    worst_ratio = 0.0
    for f in range(len(paper.lat.faces)):
        sig = stress(g[f], gb, 1.2, 0.9, 0.7, -0.4, C2)
        f2 = -a_cur[f] * (sig[0, 0] * e1[f] + sig[0, 1] * e2[f])
        f3 = -a_cur[f] * (sig[1, 0] * e1[f] + sig[1, 1] * e2[f])
        expected = np.r_[f2, f3]
        scale = np.abs(expected).max()
        assert np.allclose(paper.face_force[f], expected, rtol=0, atol=1e-11 * scale), f
        worst_ratio = max(worst_ratio, abs(a_cur[f] / a_ref - 1))
    assert worst_ratio > 0.1  # the area factor matters in this configuration


def test_reference_lattice_is_force_free_at_zero_temperature(scene_of):
    s = MeshSolver(scene_of(n=(10, 8), lam=3.0, mu=2.0, K_odd=1.0, A_odd=0.5, C2=1.0))
    assert np.abs(s.forces()).max() < 1e-12
    assert abs(s.pressure()) < 1e-12
    s.advance(50)
    assert np.abs(s.pos - s.lat.ref).max() < 1e-12


def test_triangular_dft_equals_direct_sum():
    from mesh.lattice import build_lattice
    lat = build_lattice(6, 8)
    v = np.random.default_rng(1).standard_normal(lat.n_vertices)
    dft = TriangularDFT(6, 8)
    assert np.allclose(dft(v), dft.naive(v, lat.ref), atol=1e-13)


def test_check_names_degenerate_folded_and_non_finite(scene_of):
    s = MeshSolver(scene_of(n=(8, 8)))
    assert s.check() is None
    v, right = 9, s.lat.faces[18, 1]
    s.pos[v] = s.pos[right] + 1e-4  # face 2v = (v, R, UR) collapses
    assert "degenerate" in s.check() and "face" in s.check()
    s = MeshSolver(scene_of(n=(8, 8)))
    s.pos[s.lat.faces[18, 2], :2] = s.pos[9, :2] + [0.5, -0.8]  # UR pulled below: fold
    # a fold is counted, and fails only when it persists (tests/mesh/test_folds)
    assert s.check() is None and s.folds.fold_events == 1 and s.folds.min_cos < -0.9
    s.pos[3, 2] = np.nan
    assert "non-finite position of vertex 3" in s.check()


def test_virial_pressure_is_minus_area_derivative_of_energy(scene_of):
    """The barostat's P = (N kT + W/2)/A: at kT = 0, W/(2A) = -dE/dA for an in-plane
    rescaling of positions and box, for a bent, sheared configuration (dihedral springs
    and C2 included)."""
    s = MeshSolver(scene_of(n=(6, 6), lam=2.0, mu=1.5, kappa=1.3, C2=0.4, kT=0.0))
    pos = perturbed(s, seed=4)

    def energy(scale):
        p = pos.copy()
        p[:, :2] *= scale
        s.box_scale = scale
        return total_energy(s, p)
    h = 1e-6
    dE_dscale = (energy(1 + h) - energy(1 - h)) / (2 * h)
    s.box_scale = 1.0
    expected = -dE_dscale / (2 * s.area)     # dA/dscale = 2 A at scale 1
    assert abs(s.pressure(pos) - expected) < 1e-7 * abs(expected)
