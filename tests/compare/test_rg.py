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


# SI Eq. S107 (eq:FDRG) transcribed, in the paper's FD variables at D_f^R = Lambda = 1
# (kT = kappa = 1, so the paper's (D_f^R)^2 Lambda^2 / [D_f^R Lambda^2 + sigma]^2 is
# 1 / (1 + sigma)^2), with (1/D_f^R) dlogZ_Df/db = eta_f of docs/theory.md section 2.
def _eta_f_written_out(lam, mu, K, A, sigma):
    Y_odd = 4 * (mu ** 2 + K ** 2) * (lam + mu) / (mu * (lam + 2 * mu) + K ** 2 + A * K)
    return 3 * Y_odd / (16 * math.pi * (1 + sigma))


def _s107_moduli(lam, mu, K, A, sigma, dc):
    eta = _eta_f_written_out(lam, mu, K, A, sigma)
    g2 = 8 * math.pi * (1 + sigma) ** 2
    return np.array([
        2 * lam - dc * (2 * lam * (lam + mu) + mu * (2 * lam + mu) - K ** 2) / g2 - 2 * lam * eta,
        2 * mu - dc * (mu ** 2 - K ** 2) / g2 - 2 * mu * eta,
        2 * K - dc * 2 * mu * K / g2 - 2 * K * eta,
        2 * A - dc * A * (mu + lam) / (4 * math.pi * (1 + sigma) ** 2) - 2 * A * eta])


def _s107_stress_source(lam, mu, K, A, sigma, L):
    g = 1 + sigma
    J = K * A + K ** 2 + mu * (lam + 2 * mu)
    return ((A + 2 * K) * ((A - 2 * K) * g + 2 * L * A * mu)
            / (4 * math.pi * (lam + 3 * mu) * (L ** 2 * J + L * g * (lam + 3 * mu) + g ** 2)))


@pytest.mark.parametrize("dc", [1, 3])
def test_beta_functions_match_S107_at_a_generic_odd_point(dc):
    """The K_odd feedback into lam and mu (the -K^2 terms), the K and A vertices and the
    stress source, at a point with every coupling non-zero and unequal. sigma_bar is in
    units of the running kappa, so its beta carries -eta sigma beside the paper's 2 sigma."""
    lam, mu, K, A, sigma, tau = 3.1, 2.3, 1.7, 0.9, 0.4, 2.5
    beta = rg.beta_dimensionless(np.array([lam, mu, K, A, sigma]), dc, tau)
    assert beta[:4] == pytest.approx(_s107_moduli(lam, mu, K, A, sigma, dc), rel=1e-12)
    eta = _eta_f_written_out(lam, mu, K, A, sigma)
    assert beta[4] == pytest.approx((2 - eta) * sigma
                                    + _s107_stress_source(lam, mu, K, A, sigma, tau), rel=1e-12)


def test_physical_flow_is_S107_with_units_restored():
    """flow_physical at a generic point: the paper's beta functions less the engineering
    (2 x) and anomalous (-2 eta x) terms, times kT Lambda^2 / kappa^2 per unit of m_bar,
    i.e. d mu/ds = -d_c kT Lambda^2 (mu^2 - K^2) / (8 pi (kappa Lambda^2 + sigma)^2)."""
    m = Moduli(7.0, 5.0, 1.5, 2.5, 1.2, kT=0.3, D=1.4, D_f=0.8, codim=2)
    Lambda0, s = 2.0, 0.3
    y = [6.1, 4.7, 2.2, 1.1, 0.05, 1.3, 0.95]
    dy = rg.flow_physical(s, y, m, Lambda0)
    lam, mu, K, A, sig = y[:5]
    kappa = m.kappa * y[6] / m.D_f
    Lam2 = (Lambda0 * math.exp(-s)) ** 2
    unit = m.kT / (kappa ** 2 * Lam2)          # m_bar = unit * m
    bars = [v * unit for v in (lam, mu, K, A)]
    sig_bar = sig / (kappa * Lam2)
    eta = _eta_f_written_out(*bars, sig_bar)
    bars = np.array(bars)
    vertex = (_s107_moduli(*bars, sig_bar, m.codim) - (2 - 2 * eta) * bars) / unit
    tau = m.D * kappa / (m.D_f * m.kT)
    assert dy[:4] == pytest.approx(vertex, rel=1e-10)
    assert dy[4] == pytest.approx(kappa * Lam2 * _s107_stress_source(*bars, sig_bar, tau), rel=1e-10)
    assert dy[6] == pytest.approx(eta * y[6], rel=1e-12)
    assert dy[5] == pytest.approx(2 * eta * y[5], rel=1e-12)
