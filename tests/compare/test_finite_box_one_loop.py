"""compare.theory.one_loop_kappa_shift: the finite-box first-order kappa shift (exchange,
fixed-shape and anisotropy terms) against independent evaluations."""
import math

import numpy as np
import pytest

from compare.theory import one_loop_kappa_shift, young_modulus


def modes(n, lx, ly):
    return (2 * np.pi * np.fft.fftfreq(n, lx / n), 2 * np.pi * np.fft.fftfreq(n, ly / n))


def brute_exchange(q, kx, ky, area, g):
    """The exchange sum, mode by mode (no Nyquist lines, no k = 0, no k = -q)."""
    total = 0.0
    for i, kxi in enumerate(kx):
        for j, kyj in enumerate(ky):
            if i == len(kx) // 2 or j == len(ky) // 2 or (kxi == 0 and kyj == 0):
                continue
            p = (q[0] + kxi, q[1] + kyj)
            if math.hypot(*p) < 1e-9:
                continue
            cos = (q[0] * kxi + q[1] * kyj) / (math.hypot(*q) * math.hypot(kxi, kyj))
            total += (1 - cos * cos) ** 2 / (p[0] ** 2 + p[1] ** 2) ** 2
    return g * total / area


@pytest.mark.parametrize("box", [(12.0, 12.0), (12.0, 6 * math.sqrt(3))])
def test_terms_against_direct_evaluation(box):
    kT, kappa, lam, mu = 0.1, 1.3, 3.0, 2.0
    kx, ky = modes(12, *box)
    area = box[0] * box[1]
    q = (2 * np.pi / box[0], 0.0)
    r = one_loop_kappa_shift(q, kx, ky, area, kT, kappa, lam, mu)
    g = kT * young_modulus(lam, mu) / kappa ** 2
    assert r["exchange"] == pytest.approx(brute_exchange(q, kx, ky, area, g), rel=1e-12)
    assert r["shape"] == pytest.approx(2 * mu * kT / (area * kappa ** 2 * q[0] ** 4))
    if box[0] == box[1]:
        # all modes together have no mean deviatoric strain in a square box, so the
        # others' is minus the mode's own, (1/2) q^2 <|f_q|^2> x 2: -shape / 2
        assert r["anisotropy"] == pytest.approx(-0.5 * r["shape"], rel=1e-12)
    else:  # L_y < L_x: the y modes are stiffer, less s_yy: less compressive along x
        assert -0.5 * r["shape"] < r["anisotropy"] < 0


def test_shape_term_is_the_first_order_of_the_single_mode_integral():
    """<x> for P(x) ~ exp(-a x - b x^2), x = |f_q|^2 of a complex mode, a = A kappa q^4
    / kT (harmonic pair), b = A mu q^4 / (2 kT) (its fixed-shape energy), by quadrature:
    1/a (1 - 4 b / a^2) to first order in b, and 4 b / a^2 is the shape term."""
    from scipy.integrate import quad
    area, kT, kappa, mu, q = 200.0, 0.1, 1.0, 4.0, 0.4
    a, b = area * kappa * q ** 4 / kT, area * mu * q ** 4 / (2 * kT)
    w = lambda x, n: x ** n * math.exp(-a * x - b * x * x)  # noqa: E731
    mean = quad(w, 0, 50 / a, args=(1,), epsabs=0)[0] / quad(w, 0, 50 / a, args=(0,),
                                                             epsabs=0)[0]
    shape = one_loop_kappa_shift((q, 0.0), *modes(8, 10.0, 10.0), area, kT, kappa, 1.0,
                                 mu)["shape"]
    assert 4 * b / a ** 2 == pytest.approx(shape, rel=1e-12)
    assert 1 - mean * a == pytest.approx(shape, rel=2 * shape)  # second order: O(shape^2)


def test_ultraviolet_shell_gives_the_rg_flow_rate():
    """Doubling the grid at fixed box adds the modes pi/h < |k_i| < 2 pi/h; for q << k
    their exchange sum is g int d^2k/(2pi)^2 sin^4/k^4 over that square annulus, whose
    polar form at large k is the shell rate 3 g / (16 pi k^2) dk / k (DESIGN 3.6)."""
    L, kT, kappa, lam, mu = 40.0, 0.1, 1.0, 2.0, 2.0
    q = (2 * np.pi / L, 0.0)
    shift = [one_loop_kappa_shift(q, *modes(n, L, L), L * L, kT, kappa, lam, mu,
                                  exclude_nyquist=False)["exchange"] for n in (64, 128)]
    g = kT * young_modulus(lam, mu) / kappa ** 2
    # the square annulus [-2K, 2K]^2 minus [-K, K]^2, K = pi n/L: average of sin^4 is 3/8
    K = np.pi * 64 / L
    x = np.linspace(-2 * K, 2 * K, 2001)
    X, Y = np.meshgrid(x, x)
    inside = (np.abs(X) > K) | (np.abs(Y) > K)
    k2 = X ** 2 + Y ** 2
    integrand = np.where(inside, (Y ** 2 / k2) ** 2 / k2 ** 2, 0.0)
    integral = integrand.sum() * (x[1] - x[0]) ** 2 / (2 * np.pi) ** 2
    assert shift[1] - shift[0] == pytest.approx(g * integral, rel=0.03)
