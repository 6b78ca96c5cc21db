"""The closed-form 2x2 matrix functions of the exact linear step against scipy's expm of
the augmented block matrix [[B, I, 0], [0, 0, I], [0, 0, 0]] = [e^B, phi1, phi2]."""
import numpy as np
import pytest
from scipy.linalg import expm

from spectral.propagators import exp_and_phi_2x2


def reference(B):
    aug = np.zeros((6, 6))
    aug[0:2, 0:2] = B
    aug[0:2, 2:4] = np.eye(2)
    aug[2:4, 4:6] = np.eye(2)
    X = expm(aug)
    return X[0:2, 0:2], X[0:2, 2:4], X[0:2, 4:6]


def stable_matrices(rng, n, scale):
    """-z [[lam + 2 mu, -K], [K + A, mu]] rotated to random directions (the in-plane
    operator), plus the defective case (lam + mu)^2 / 4 = K (K + A)."""
    out = []
    for _ in range(n):
        lam, mu = rng.uniform(-0.5, 3), rng.uniform(0.2, 2)
        K, A = rng.normal(0, 1.5, 2)
        if mu * (lam + 2 * mu) + K * K + A * K <= 0 or lam + 3 * mu <= 0:
            continue
        th = rng.uniform(0, 2 * np.pi)
        R = np.array([[np.cos(th), np.sin(th)], [np.sin(th), -np.cos(th)]])
        out.append(-scale * R @ np.array([[lam + 2 * mu, -K], [K + A, mu]]) @ R.T)
    out.append(-scale * np.array([[3.0, -1.0], [1.0, 1.0]]))  # lam = mu = K = 1, A = 0
    return np.array(out)


@pytest.mark.parametrize("scale", [1e-9, 1e-3, 0.05, 0.3, 4.0, 60.0])
def test_closed_form_matches_augmented_expm(scale):
    B = stable_matrices(np.random.default_rng(int(scale * 1e9) % 2**32), 40, scale)
    E, p1, p2 = exp_and_phi_2x2(B)
    for k in range(len(B)):
        for got, want in zip((E[k], p1[k], p2[k]), reference(B[k])):
            assert np.abs(got - want).max() <= 1e-12 * max(1.0, np.abs(want).max())


def test_strongly_damped_modes_do_not_overflow():
    B = -np.array([[1500.0, -20.0], [30.0, 500.0]])[None]
    E, p1, p2 = exp_and_phi_2x2(B)
    assert np.all(np.isfinite(E)) and np.abs(E).max() < 1e-200
    assert np.allclose(p1, -np.linalg.inv(B), rtol=1e-12)
