"""Independent references for the tests: written out here from the paper, never taken
from the package (a test must not confirm the code with the code)."""
import numpy as np


def written_out_elastic_tensor(lam, mu, K, A):
    """Paper Eq. 1 (CModTensor) component by component, eps_12 = -eps_21 = 1:
    C_ijkl = lam d_ij d_kl + mu (d_ik d_jl + d_il d_jk) + K E_ijkl - A eps_ij d_kl,
    E_ijkl = (eps_ik d_jl + eps_il d_jk + eps_jk d_il + eps_jl d_ik) / 2."""
    d = lambda a, b: float(a == b)
    eps = lambda a, b: float((a == 0 and b == 1) - (a == 1 and b == 0))
    C = np.zeros((2, 2, 2, 2))
    for i, j, k, l in np.ndindex(2, 2, 2, 2):
        E = 0.5 * (eps(i, k) * d(j, l) + eps(i, l) * d(j, k) + eps(j, k) * d(i, l)
                   + eps(j, l) * d(i, k))
        C[i, j, k, l] = (lam * d(i, j) * d(k, l)
                         + mu * (d(i, k) * d(j, l) + d(i, l) * d(j, k))
                         + K * E - A * eps(i, j) * d(k, l))
    return C


def written_out_dynamical_matrix(Q, C):
    """M_jl = sum_ik Q_ik C_ijkl (Q_ik = q_i q_k, or a grid's version of it): the
    continuum in-plane force is -M(q) u_q, loop by loop."""
    M = np.zeros(np.shape(Q)[:-2] + (2, 2), complex if np.iscomplexobj(C) else float)
    for i, j, k, l in np.ndindex(2, 2, 2, 2):
        M[..., j, l] += Q[..., i, k] * C[i, j, k, l]
    return M


# --- the triangular mesh's harmonic lattice symbols -------------------------------------
# Lattice a = 1 (DESIGN 3.4): Bravais vectors a1 = (1, 0), a2 = (1/2, sqrt 3 / 2); every
# vertex v owns the counter-clockwise faces "up" (v, v + a1, v + a2) and "down"
# (v, v + a2, v + a2 - a1). A face's linear (P1) shape functions N_c have constant
# gradients grad N_c = z x (r_{c+2} - r_{c+1}) / (2 A), A = sqrt 3 / 4.
A1, A2 = np.array([1.0, 0.0]), np.array([0.5, np.sqrt(3.0) / 2])
UP = np.array([[0.0, 0.0], A1, A2])
DOWN = np.array([[0.0, 0.0], A2, A2 - A1])
FACE_AREA = np.sqrt(3.0) / 4


def shape_gradients(corners):
    """(3, 2) grad N_c of a counter-clockwise triangle's linear shape functions."""
    g = np.empty((3, 2))
    for c in range(3):
        edge = corners[(c + 2) % 3] - corners[(c + 1) % 3]
        g[c] = np.array([-edge[1], edge[0]]) / (2 * FACE_AREA)
    return g


def plane_wave_gradient(corners, qx, qy):
    """(..., 3, 2): phase_c grad N_c, phase_c = e^{i q . r_c}: the face gradient of a unit
    plane wave e^{i q . r} is the sum over c."""
    phase = np.exp(1j * (np.multiply.outer(qx, corners[:, 0])
                         + np.multiply.outer(qy, corners[:, 1])))
    return phase[..., None] * shape_gradients(corners)


def triangular_inplane_symbol(qx, qy, lam, mu, K_odd=0.0, A_odd=0.0, C2=0.0):
    """H(q) (..., 2, 2) with F_0 = -H(q) U for the displacement u_w = U e^{i q . r_w} of
    the flat mesh: every face is a constant-strain triangle, strain eps = sym grad u,
    stress sigma_lk = C_lkmn eps_mn (paper Eq. 1 with lam + 8 C2: the area potential's
    linear part, DESIGN 3.4), and the T-scheme's force on corner c (half the traction
    N_l sigma^lk e_k of each of its two edges) is F_c,k = -A sum_l dN_c/dx_l sigma_lk.
    Summed over the six faces at vertex 0 (the three corners of each face type):
        H_km(q) = A sum_faces sum_{c,d} e^{i q.(r_d - r_c)} dN_c/dx_l C_lkmn dN_d/dx_n."""
    C = written_out_elastic_tensor(lam + 8 * C2, mu, K_odd, A_odd)
    H = 0.0
    for corners in (UP, DOWN):
        w = plane_wave_gradient(corners, qx, qy)      # (..., d, n)
        grad_u = w.sum(-2)                             # (..., n): sum_d phase_d dN_d
        # sum_c e^{-i q . r_c} dN_c/dx_l = conj(grad_u_l)
        H = H + FACE_AREA * np.einsum("...l,lkmn,...n->...km", grad_u.conj(), C, grad_u)
    return H


def triangular_flexural_symbol(qx, qy, kappa):
    """S(q) (...) with F_0 = -S(q) f for the height f_w = f e^{i q . r_w}: the dihedral
    springs E = khat sum_edges (1 - n_I . n_J), khat = 2 kappa / sqrt 3 (DESIGN 3.4), to
    second order in f: n = (-grad f, 1) / |.|, 1 - n_I . n_J = |g_I - g_J|^2 / 2 with g
    a face's constant height gradient. Each vertex owns three edges; their face pairs
    (I, J), placed relative to the owner, are (up at 0, down at a1 - a2) for v-(v + a1),
    (up at 0, down at 0) for v-(v + a2) and (down at 0, up at -a1) for v-(v + a2 - a1).
    With l(q) = g_I - g_J of the unit plane wave, S(q) = khat sum_edges |l(q)|^2."""
    khat = 2 * kappa / np.sqrt(3.0)
    pairs = ((UP, DOWN + (A1 - A2)), (UP, DOWN), (DOWN, UP - A1))
    S = 0.0
    for face_i, face_j in pairs:
        ell = (plane_wave_gradient(face_i, qx, qy).sum(-2)
               - plane_wave_gradient(face_j, qx, qy).sum(-2))
        S = S + khat * np.sum(np.abs(ell) ** 2, axis=-1)
    return S


def triangular_lattice_symbols(qx, qy, lam, mu, kappa, K_odd=0.0, A_odd=0.0, C2=0.0):
    """(..., 3, 3): the in-plane block and the flexural symbol, zero x-z coupling (a flat
    unstressed sheet), in the layout of mesh.precondition.lattice_symbols."""
    qx, qy = np.broadcast_arrays(np.asarray(qx, float), np.asarray(qy, float))
    H = np.zeros(qx.shape + (3, 3), complex)
    H[..., :2, :2] = triangular_inplane_symbol(qx, qy, lam, mu, K_odd, A_odd, C2)
    H[..., 2, 2] = triangular_flexural_symbol(qx, qy, kappa)
    return H


def triangular_wavevectors(nx, ny):
    """(QX, QY) (n_y, n_x) of the lattice DFT on an n_x x n_y sheet (DESIGN 3.3): fftfreq
    order, q_x = 2 pi k / n_x, q_y = 2 pi k / (n_y sqrt 3 / 2)."""
    qx = 2 * np.pi * np.fft.fftfreq(nx, d=1.0)
    qy = 2 * np.pi * np.fft.fftfreq(ny, d=np.sqrt(3.0) / 2)
    return np.meshgrid(qx, qy)


def scene_lattice_symbols(scene):
    """triangular_lattice_symbols on a mesh scene's own wavevectors and moduli."""
    m = scene.model
    QX, QY = triangular_wavevectors(*scene.domain.n)
    return triangular_lattice_symbols(QX, QY, m.lam, m.mu, m.kappa, m.K_odd, m.A_odd,
                                      scene.mesh.C2)
