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
