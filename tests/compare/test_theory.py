"""Harmonic theory: closed-form propagators, stability, thermal lengths, Y_odd."""
import math

import numpy as np
import pytest

from compare import theory as th
from oddmem.linear import dynamical_matrix, elastic_tensor, inplane_covariance, outer_q


def random_stable_moduli(rng):
    while True:
        lam, mu = rng.uniform(-8, 30), rng.uniform(0.5, 25)
        K, A = rng.normal(0, 4, 2)
        if th.is_stable(lam, mu, K, A):
            return lam, mu, K, A


@pytest.mark.parametrize("seed", range(20))
def test_closed_form_equals_lyapunov(seed):
    rng = np.random.default_rng(seed)
    lam, mu, K, A = random_stable_moduli(rng)
    kT, D, L, area = rng.uniform(0.1, 3, 4)  # L != D: no fluctuation-dissipation
    qx, qy = rng.normal(0, 2, (2, 9))
    closed = th.inplane_closed_form(qx, qy, lam, mu, K, A, kT, D, L, area)
    ref = inplane_covariance(qx, qy, lam, mu, K, A, kT, D, L, area)
    scipy_ref = th.inplane_lyapunov(qx, qy, lam, mu, K, A, kT, D, L, area)
    scale = np.abs(ref).max(axis=(-1, -2), keepdims=True)
    assert np.abs(closed - ref).max() / scale.min() < 1e-12
    assert np.allclose(scipy_ref, ref, rtol=1e-10, atol=1e-14 * scale.max())


def test_qcut_is_the_q0_row_and_paper_formulas():
    lam, mu, K, A, kT, D, L, area = 12.0, 7.0, 1.3, -0.8, 0.7, 1.1, 0.6, 3.0
    q = np.array([0.3, 1.0, 2.5])
    cut = th.inplane_qcut(q, lam, mu, K, A, kT, D, L, area)
    S = inplane_covariance(q, 0 * q, lam, mu, K, A, kT, D, L, area)
    assert np.allclose(cut["u1u1"], S[:, 0, 0], rtol=1e-12)
    assert np.allclose(cut["u1u2"], S[:, 0, 1], rtol=1e-12)
    assert np.allclose(cut["u2u2"], S[:, 1, 1], rtol=1e-12)
    # main-text inline formula with mu(lam+2mu) in the denominator (DESIGN 3.2)
    inline = kT * L * (A * mu - K * (lam + mu)) / (
        area * D * q ** 2 * (lam + 3 * mu) * (A * K + K ** 2 + mu * (lam + 2 * mu)))
    assert np.allclose(cut["u1u2"], inline, rtol=1e-12)
    # printed Eq. 8 is the A_odd -> -A_odd propagator
    qv = np.array([0.4, -0.9])
    eps = np.array([[0, 1], [-1, 0]])
    Am = -A
    den = area * D * (lam + 3 * mu) * (mu * (lam + 2 * mu) + K * (K - Am)) * (qv @ qv) ** 2
    ek = eps @ qv
    eq8 = kT * L / den * (np.outer(qv, qv) * (mu * (lam + 3 * mu) + K * (2 * K - Am))
                          + (np.outer(ek, qv) + np.outer(qv, ek)) * (mu * Am + (lam + mu) * K)
                          + np.outer(ek, ek) * ((lam + 2 * mu) * (lam + 3 * mu)
                                               + (K - Am) * (2 * K - Am)))
    S1 = inplane_covariance(qv[0], qv[1], lam, mu, K, A, kT, D, L, area)
    assert np.allclose(eq8, S1, rtol=1e-12)


def test_stability_region_matches_operator_spectrum():
    rng = np.random.default_rng(3)
    for _ in range(400):
        lam, mu = rng.uniform(-30, 30), rng.uniform(0.1, 20)
        K, A = rng.normal(0, 10, 2)
        M = dynamical_matrix(outer_q(0.6, 0.8), elastic_tensor(lam, mu, K, A))
        stable = np.all(np.linalg.eigvals(M).real > 0)
        assert th.is_stable(lam, mu, K, A) == stable
        assert (th.stability_violation(lam, mu, K, A) is None) == stable


@pytest.mark.parametrize("seed", range(10))
def test_S105_reduces_to_classical(seed):
    rng = np.random.default_rng(seed)
    lam, mu = rng.uniform(-0.5, 30), rng.uniform(0.5, 25)
    kappa, kT, D = rng.uniform(0.1, 5, 3)
    assert th.thermal_length_odd(kappa, kT, lam, mu, 0.0, 0.0, D, D) == pytest.approx(
        th.thermal_length_classical(kappa, kT, lam, mu), rel=1e-12)
    assert th.thermal_length_adiabatic(kappa, kT, lam, mu) == pytest.approx(
        th.thermal_length_classical(kappa, kT, lam, mu), rel=1e-12)
    l_th = th.thermal_length_classical(kappa, kT, lam, mu)
    Y = 4 * mu * (lam + mu) / (lam + 2 * mu)
    assert l_th == pytest.approx(math.sqrt(16 * math.pi ** 3 * kappa ** 2 / (3 * kT * Y)))
    assert th.q_thermal(l_th) == pytest.approx(2 * math.pi / l_th)


def stress_response(lam, mu, K, A, k_hat):
    """G_ijmn(k_hat): stress of a sheet in in-plane force balance under a strain A_mn."""
    C = elastic_tensor(lam, mu, K, A)
    M = dynamical_matrix(outer_q(*k_hat), C)
    return C - np.einsum("abkl,k,lj,i,ijrs->abrs", C, k_hat, np.linalg.inv(M), k_hat, C)


@pytest.mark.parametrize("seed", range(6))
def test_bending_young_modulus_is_the_force_balance_stiffness(seed):
    rng = np.random.default_rng(seed)
    lam, mu, K, A = random_stable_moduli(rng)
    phi = rng.uniform(0, 2 * np.pi)
    k = np.array([np.cos(phi), np.sin(phi)])
    e2 = np.array([-k[1], k[0]])
    G = stress_response(lam, mu, K, A, k)
    J = mu * (lam + 2 * mu) + K ** 2 + A * K
    Y2 = 4 * A * (mu ** 2 + K ** 2) / J
    expect = np.einsum("i,j,m,n->ijmn", e2, th.bending_young_modulus(lam, mu, K, A) * e2
                       + Y2 * k, e2, e2)
    Gs = 0.5 * (G + np.swapaxes(G, 2, 3))
    assert np.allclose(Gs, expect, atol=1e-10 * np.abs(G).max())


def test_one_loop_kappa_correction_is_3_Yodd_over_8():
    """Exchange self-energy of docs/theory.md (2.3) on a shell |p| = 1, small q: no q^2
    (tension) term, q^4 coefficient (3/8) Y_odd."""
    lam, mu, K, A = 9.0, 6.0, 2.5, -1.7
    phis = np.linspace(0, 2 * np.pi, 400, endpoint=False)

    def sigma_of_q(q):
        acc = 0.0
        qv = np.array([q, 0.0])
        for phi in phis:
            p = np.array([np.cos(phi), np.sin(phi)])
            kv = qv - p
            G = stress_response(lam, mu, K, A, kv / np.linalg.norm(kv))
            acc += np.einsum("i,j,ijmn,m,n->", qv, p, G, p, qv)
        return acc / len(phis)
    qs = np.array([0.01, 0.02, 0.04])
    vals = np.array([sigma_of_q(q) for q in qs])
    c = np.polyfit(qs ** 2, vals / qs ** 2, 2)   # c0 + c2 q^2 + c4 q^4
    Y1 = th.bending_young_modulus(lam, mu, K, A)
    assert abs(c[2]) < 1e-9 * Y1
    assert c[1] == pytest.approx(3 * Y1 / 8, rel=1e-5)


def test_predicted_exponents():
    assert th.predicted_exponents(1) == {"eta": 0.8, "eta_u": 0.4, "u1u2": None}
    assert th.predicted_exponents(1, K_odd=1.0)["u1u2"] == 2.0
    assert th.predicted_exponents(1, A_odd=1.0)["u1u2"] == pytest.approx(2.4)
