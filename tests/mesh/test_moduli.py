"""The mesh moduli map one-to-one onto the continuum ones, and the lattice's linear symbols vs the continuum."""
import numpy as np
import pytest

from mesh.probe import AREA_PER_VERTEX, flexural_symbol, inplane_matrix
from mesh.stability import linear_dt_limit
from mesh.solver import MeshSolver
from oddmem.linear import dynamical_matrix, elastic_tensor, outer_q
from mesh.precondition import lattice_symbols

MODULI = dict(lam=1.3, mu=0.9, K_odd=0.6, A_odd=-0.45, C2=0.35)


def continuum_C(lam, mu, K_odd, A_odd, C2):
    return elastic_tensor(lam + 8 * C2, mu, K_odd, A_odd)


def virial_stress(solver, eps):
    """Mean Cartesian stress sigma_ab = -(1/A) sum_faces (e1_a F2_b + e2_a F3_b) over
    faces away from the periodic seam, for the affine map r = (1 + eps) rbar."""
    ref = solver.lat.ref
    pos = ref.copy()
    pos[:, :2] = ref[:, :2] @ (np.eye(2) + eps).T
    solver.forces(pos)
    faces = solver.lat.faces
    e1 = pos[faces[:, 1], :2] - pos[faces[:, 0], :2]
    e2 = pos[faces[:, 2], :2] - pos[faces[:, 0], :2]
    interior = (np.abs(e1).max(1) < 2) & (np.abs(e2).max(1) < 2)
    F2, F3 = solver.face_force[:, :2], solver.face_force[:, 3:5]
    W = (np.einsum("fa,fb->ab", e1[interior], F2[interior])
         + np.einsum("fa,fb->ab", e2[interior], F3[interior]))
    return -W / (interior.sum() * np.sqrt(3) / 4)


@pytest.mark.parametrize("force", ["conservative", "paper"])
def test_homogeneous_strain_gives_continuum_stress(scene_of, force):
    s = MeshSolver(scene_of(n=(8, 8), force=force, **MODULI))
    C = continuum_C(**MODULI)
    rng = np.random.default_rng(2)
    for _ in range(4):
        grad = 1e-6 * rng.standard_normal((2, 2))  # includes a rotation part
        sig = 0.5 * (virial_stress(s, grad) - virial_stress(s, -grad))
        expected = np.einsum("ijkl,kl->ij", C, 0.5 * (grad + grad.T))
        assert np.abs(sig - expected).max() < 1e-6 * np.abs(expected).max()


def test_lattice_dynamical_matrix_tends_to_continuum(scene_of):
    s = MeshSolver(scene_of(n=(48, 48), **MODULI))
    C = continuum_C(**MODULI)
    errors = []
    for k in (1, 2):
        for q in ([2 * np.pi * k / 48, 0.0], [2 * np.pi * k / 48, 2 * np.pi * k / (48 * 0.8660254037844386)]):
            M, Mc = inplane_matrix(s, q), dynamical_matrix(outer_q(*q), C)
            errors.append(np.abs(M - Mc).max() / np.abs(Mc).max())
    assert max(errors[:2]) < 4e-3      # q <= 0.2: lattice corrections O(q^2) only
    assert 3.0 < errors[2] / errors[0] < 5.0  # second order in q


def test_flexural_symbol_gives_kappa(scene_of):
    s = MeshSolver(scene_of(n=(48, 48), kappa=1.7, lam=1.0, mu=1.0))
    q = np.array([2 * np.pi / 48, 0.0])
    kappa_lat = flexural_symbol(s, q) / (AREA_PER_VERTEX * (q @ q) ** 2)
    assert abs(kappa_lat / 1.7 - 1) < 3e-3


def test_linear_dt_limit_is_sharp(scene_of):
    """Just below the computed limit a perturbed sheet relaxes; just above it blows up."""
    kw = dict(n=(12, 12), lam=1.0, mu=1.0, kappa=1.0)
    dt_max = linear_dt_limit(MeshSolver(scene_of(**kw)))
    for factor, stable in ((0.95, True), (1.05, False)):
        s = MeshSolver(scene_of(dt=factor * dt_max, **kw))
        s.pos[:, 2] += 1e-6 * np.random.default_rng(0).standard_normal(s.n)
        s.advance(4000)
        amp = np.abs(s.pos - s.lat.ref).max()
        assert (amp < 1e-6) == stable, (factor, amp)


def test_force_constant_symbols_equal_plane_wave_probes(scene_of):
    """H(q) from real-space force constants (used for the dt limit on any lattice) equals
    the plane-wave response of a sheet at its own wavevectors, odd moduli included."""
    from mesh.probe import force_constants, symbols
    kw = dict(lam=1.3, mu=0.9, K_odd=0.6, A_odd=-0.45, C2=0.35, kappa=1.2)
    offsets, phi = force_constants(MeshSolver(scene_of(n=(8, 8), **kw)))
    big = MeshSolver(scene_of(n=(24, 24), **kw))
    for q in ([2 * np.pi / 24, 0.0], [2 * np.pi * 5 / 24, 2 * np.pi * 3 / (24 * 0.8660254037844386)]):
        H = symbols(offsets, phi, np.array(q[0]), np.array(q[1]))
        M = inplane_matrix(big, q) * AREA_PER_VERTEX
        assert np.allclose(H[:2, :2], M, rtol=1e-5, atol=1e-7 * np.abs(M).max())
        assert np.isclose(H[2, 2].real, flexural_symbol(big, q), rtol=1e-4)


@pytest.mark.parametrize("force", ["conservative", "paper"])
def test_lattice_symbols_are_the_written_out_triangle_and_dihedral_symbols(scene_of, force):
    """mesh.precondition.lattice_symbols (force constants of the kernels, summed with
    phases) equals the symbols written out in tests/reference.py from the energy and the
    T-scheme (constant-strain triangles with lam + 8 C2; dihedral springs) on every mode
    of a 12 x 10 sheet, odd moduli of both signs included. Tolerance: the central
    differences of amplitude 1e-6 leave ~1e-10 of max |H|."""
    from tests.reference import scene_lattice_symbols
    scene = scene_of(n=(12, 10), force=force, **dict(MODULI, kappa=1.2))
    H, expected = lattice_symbols(scene), scene_lattice_symbols(scene)
    assert np.abs(H - expected).max() < 1e-8 * np.abs(expected).max()
