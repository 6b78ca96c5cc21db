"""The spectral time-stepping schemes on their own (spectral/timestep.py), against exact
solutions of d_t x = L x + N(x) that need no physics: a diagonal L (per mode and field
component) with its ETD coefficients written out here, and a nonlinear term chosen so
that the solution is known.

* N constant: both schemes are exact (the exponential integrator integrates a constant
  forcing exactly), to rounding.
* N(x) = c x: x(T) = x0 exp((L + c) T); the global error falls as dt (ETD1) and dt^2
  (ETD2): halving dt divides it by 2 and 4 (measured 2.0 and 4.0; the bounds below,
  1.8-2.2 and 3.6-4.4, leave the O(dt) corrections room).
Deterministic (no noise): no false alarms.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from spectral.timestep import SCHEMES, LinearPropagators, StepNoise

NY, NX, DC = 3, 2, 2
L_U = np.array([-0.5, -2.0])        # in-plane rates of the two components
L_F = -1.0                          # flexural rate
T_END = 1.0


def coefficients(rate, dt):
    """E = exp(L dt), phi1 = (E - 1) / (L dt), phi2 = (E - 1 - L dt) / (L dt)^2."""
    z = rate * dt
    E = np.exp(z)
    return E, (E - 1) / z, (E - 1 - z) / z ** 2


def propagators(dt):
    """Diagonal 2 x 2 in-plane and scalar flexural ETD coefficients on every mode."""
    def inplane(k):
        out = np.zeros((NY, NX, 2, 2))
        for i in range(2):
            out[..., i, i] = coefficients(L_U[i], dt)[k]
        return out
    u = SimpleNamespace(E=inplane(0), phi1=inplane(1), phi2=inplane(2))
    f = SimpleNamespace(**{name: np.full((NY, NX), v) for name, v in
                           zip(("E", "phi1", "phi2"), coefficients(L_F, dt))})
    return LinearPropagators(u, f, np.zeros((1, 1, 2, 2)), np.zeros((1, 1)), False)


def start():
    rng = np.random.default_rng(1)
    u = rng.standard_normal((2, NY, NX)) + 1j * rng.standard_normal((2, NY, NX))
    f = rng.standard_normal((DC, NY, NX)) + 1j * rng.standard_normal((DC, NY, NX))
    return u, f


def integrate(order, dt, nonlinear_terms):
    u, f = start()
    scheme = SCHEMES[order](u.shape, f.shape, dt, nonlinear_terms, propagators(dt))
    z = StepNoise.allocate(2 + DC, NY, NX, 0)  # unused: kT = 0
    for _ in range(int(round(T_END / dt))):
        u, f, _ = scheme.step(u, f, z)
    return u, f


@pytest.mark.parametrize("order", [1, 2])
def test_constant_forcing_is_integrated_exactly(order):
    g_u, g_f = 0.3 - 0.2j, 0.7 + 0.1j

    def constant(u, f, out):
        out[0][...] = g_u
        out[1][...] = g_f
        return 0.0
    u, f = integrate(order, 0.1, constant)
    u0, f0 = start()
    for x, x0, rate, g in ((u[0], u0[0], L_U[0], g_u), (u[1], u0[1], L_U[1], g_u),
                           (f, f0, L_F, g_f)):
        exact = (x0 + g / rate) * np.exp(rate * T_END) - g / rate
        np.testing.assert_allclose(x, exact, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("order", [1, 2])
def test_linear_nonlinear_term_converges_at_the_schemes_order(order):
    c = 0.8  # N(x) = c x: the exact solution grows at L + c

    def linear(u, f, out):
        np.multiply(u, c, out=out[0])
        np.multiply(f, c, out=out[1])
        return 0.0

    def error(dt):
        u, f = integrate(order, dt, linear)
        u0, f0 = start()
        exact_u = u0 * np.exp((L_U[:, None, None] + c) * T_END)
        exact_f = f0 * np.exp((L_F + c) * T_END)
        return max(np.abs(u - exact_u).max(), np.abs(f - exact_f).max())
    ratio = error(0.02) / error(0.01)
    assert 0.9 * 2 ** order < ratio < 1.1 * 2 ** order, ratio
    assert error(0.01) < (0.02 if order == 1 else 2e-4)


def test_harmonic_equations_are_the_exact_linear_step():
    """No nonlinear terms: both schemes are x -> E x, exact at any dt."""
    for order in (1, 2):
        u, f = integrate(order, 0.25, None)
        u0, f0 = start()
        np.testing.assert_allclose(u, u0 * np.exp(L_U[:, None, None] * T_END), rtol=1e-13)
        np.testing.assert_allclose(f, f0 * np.exp(L_F * T_END), rtol=1e-13)
