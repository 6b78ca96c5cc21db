"""The RG: Aronovitz-Lubensky fixed point, exponents, odd eigenvalues; flows."""
import math

import numpy as np
import pytest

from compare import rg
from compare.theory import Moduli


@pytest.mark.parametrize("dc", [1, 2, 3])
def test_fixed_point_and_exponents(dc):
    fp = rg.fixed_point(dc)
    lam, mu = fp.x[:2]
    assert mu == pytest.approx(16 * math.pi / (4 + dc), rel=1e-9)
    assert lam == pytest.approx(-8 * math.pi / (4 + dc), rel=1e-9)
    assert np.abs(rg.beta_dimensionless(fp.x, dc)).max() < 1e-9
    assert fp.eta == pytest.approx(4 / (4 + dc), rel=1e-9)
    assert fp.eta_u == pytest.approx(2 * dc / (4 + dc), rel=1e-9)
    assert fp.K_eigenvalue == pytest.approx(-2 * dc / (4 + dc), abs=1e-6)
    assert fp.A_eigenvalue == pytest.approx(0.0, abs=1e-6)
    expected = sorted([-2.0, -2 * dc / (4 + dc), -2 * dc / (4 + dc), 0.0,
                       2 * (2 + dc) / (4 + dc)])
    assert np.allclose(fp.eigenvalues, expected, atol=1e-6)
    # the K and A eigenvalues belong to the pure K_odd and A_odd directions
    for j, val in ((2, -2 * dc / (4 + dc)), (3, 0.0)):
        e = np.zeros(5)
        e[j] = 1.0
        assert np.allclose(fp.jacobian @ e, val * e, atol=1e-6)


@pytest.mark.parametrize("K,A,sign", [(2.0, 0.0, 1), (0.0, 2.0, -1)])
def test_tuned_flow_exponents_and_stress_sign(K, A, sign):
    m = Moduli(20.0, 20.0, 1.0, K, A)
    flow, l_th = rg.theory_figure_flow(m, 1e-3, 1e4, 1e4)
    assert np.sign(flow.moduli.sigma0) == sign  # SI NumRG: K needs sigma0 > 0, A < 0
    q_end = 2 * np.pi / (1e4 * l_th)
    assert abs(flow.at(q_end)["sigma"]) < 1e-9 * flow.at(q_end)["kappa"] * q_end ** 2 + 1e-15
    q = 2 * np.pi / (2e3 * l_th)
    assert rg.local_exponent(flow, "kappa", q) == pytest.approx(0.8, abs=0.01)
    assert rg.local_exponent(flow, "mu", q) == pytest.approx(-0.4, abs=0.04)
    odd = "K_odd" if K else "A_odd"
    expect = -0.8 if K else -0.4   # K^R ~ q^(2 eta_u), A^R ~ q^eta_u
    assert rg.local_exponent(flow, odd, q) == pytest.approx(expect, abs=0.05)


def test_even_flow_generates_no_stress_and_matches_kappa_integral():
    m = Moduli(10.0, 8.0, 2.0, kT=0.5)
    flow = rg.integrate(m, math.pi, 0.3)
    assert np.all(flow.y[4] == 0.0)
    # small-s check of d kappa/ds = 3 kT Y / (16 pi kappa Lambda^2)
    Y = 4 * 8 * 18 / 26
    s = 1e-3
    k = flow.at(math.pi * math.exp(-s))["kappa"]
    assert (k - 2.0) / s == pytest.approx(3 * 0.5 * Y / (16 * math.pi * 2.0 * math.pi ** 2), rel=1e-2)
