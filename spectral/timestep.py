"""Exponential time differencing (ETD) schemes for the spectral solver's modes.

Every Fourier mode q obeys d_t x = L(q) x + N(x) + noise, with the linear part L (the
2 x 2 non-normal D M(q) for u, -D_f (kappa q^4 + sigma0 q^2) for f; paper Eqs. 3-4)
integrated exactly and the rest, N = `nonlinear_terms(u, f, out)`, explicitly:

    ETD1 (order 1, exponential Euler):
        x_{n+1} = E x_n + dt phi1 N(x_n) + xi_n
    ETD2 (order 2, the predictor-corrector of Cox & Matthews 2002):
        a       = E x_n + dt phi1 N(x_n) + xi_n
        x_{n+1} = a + dt phi2 (N(a) - N(x_n))

E = exp(L dt), phi1 = (E - 1) / (L dt), phi2 = (E - 1 - L dt) / (L dt)^2, and xi_n the
exact Ornstein-Uhlenbeck increment of the linear part (Cholesky factor `noise` of its
covariance times the step's normals z, drawn once per step, row by row inside the linear
stage's sweep, from the counter-based stream at the step's position: `StepNoise`).
These coefficients come from `spectral.propagators` (`LinearStep`, with the per-mode
Fourier acceleration already folded into dt); the schemes know nothing of the physics
beyond that and the callable N. Without N (the harmonic equations) both schemes are the
exact linear step.

The schemes own their stage buffers (allocated once) and return the new fields, which
may be the caller's old arrays or one of the scheme's buffers (ETD2 swaps them, with no
copy): `u, f, tr_s = scheme.step(u, f, noise)`. Each pass outside the nonlinear terms
(`spectral.kernels.linear_passes`: the linear stage, the corrector) is one numba sweep,
serial or parallel over rows (`parallel`), bitwise the same either way.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels as K


@dataclass
class StepNoise:
    """The normals of one step: z (2 + d_c, ny, nxh) complex and its flat float64 view
    zr, miss the draw's scratch rows (ny, >= 2 nxh) uint8; mode K.NOISE_DRAW (draw z at
    counter `base` of stream `key` inside the linear stage), K.NOISE_GIVEN (use z as it
    is) or K.NOISE_NONE (kT = 0)."""

    z: np.ndarray
    zr: np.ndarray
    miss: np.ndarray
    key: np.uint64
    base: np.uint64 = np.uint64(0)
    mode: int = K.NOISE_DRAW

    @classmethod
    def allocate(cls, components, ny, nxh, key):
        """Zeroed buffers for `components` fields of (ny, nxh) modes, stream `key`."""
        z = np.zeros((components, ny, nxh), np.complex128)
        return cls(z, z.view(np.float64).reshape(-1), np.zeros((ny, 2 * nxh), np.uint8),
                   np.uint64(key))


@dataclass
class LinearPropagators:
    """The exactly integrated linear parts one step needs: the in-plane and flexural
    `LinearStep`s (E, phi1, phi2) and their noise factors (typed placeholders at kT = 0,
    when `noisy` is False and no noise is drawn)."""

    u: object
    f: object
    noise_u: np.ndarray
    noise_f: np.ndarray
    noisy: bool


class ExponentialEuler:
    """ETD1: x_{n+1} = E x_n + dt phi1 N(x_n) + xi_n."""

    order = 1

    def __init__(self, shape_u, shape_f, dt, nonlinear_terms, linear, parallel=False):
        """shape_u (2, ...), shape_f (d_c, ...): the half-plane mode arrays;
        nonlinear_terms(u, f, out) -> tr<s> fills out = [N_u, N_f] (None: harmonic);
        parallel: the row-parallel passes ([run] threads > 1)."""
        self.dt = dt
        self.nonlinear_terms = nonlinear_terms
        self.linear = linear
        self.passes = K.linear_passes(parallel)
        self.nl = [np.zeros(shape_u, np.complex128), np.zeros(shape_f, np.complex128)]

    def linear_stage(self, x_u, x_f, nl, noise, out_u, out_f):
        """out = E x + dt phi1 nl + the step's noise, both fields (out may alias x)."""
        lin = self.linear
        mode = noise.mode if lin.noisy else K.NOISE_NONE
        self.passes.linear_stage(x_u, x_f, lin.u.E, lin.u.phi1, nl[0], lin.f.E, lin.f.phi1,
                                 nl[1], self.dt, lin.noise_u, lin.noise_f, mode, noise.z,
                                 noise.zr, noise.miss, noise.key, noise.base, out_u, out_f)

    def step(self, u, f, noise):
        """One step from (u, f) with the step's `StepNoise`: (u, f, tr<s> of the state at
        the start of the step, or None without nonlinear terms)."""
        tr_s = None
        if self.nonlinear_terms is not None:
            tr_s = self.nonlinear_terms(u, f, self.nl)
        self.linear_stage(u, f, self.nl, noise, u, f)
        return u, f, tr_s


class ExponentialMidpoint(ExponentialEuler):
    """ETD2: predictor a = the ETD1 step, corrector x_{n+1} = a + dt phi2 (N(a) - N(x_n))
    (harmonic equations: the ETD1 step, which is then exact)."""

    order = 2

    def __init__(self, shape_u, shape_f, dt, nonlinear_terms, linear, parallel=False):
        super().__init__(shape_u, shape_f, dt, nonlinear_terms, linear, parallel)
        self.nl2 = [np.zeros(shape_u, np.complex128), np.zeros(shape_f, np.complex128)]
        self.stage = [np.zeros(shape_u, np.complex128), np.zeros(shape_f, np.complex128)]

    def step(self, u, f, noise):
        if self.nonlinear_terms is None:
            return super().step(u, f, noise)
        nl, nl2, lin = self.nl, self.nl2, self.linear
        tr_s = self.nonlinear_terms(u, f, nl)
        a_u, a_f = self.stage
        self.linear_stage(u, f, nl, noise, a_u, a_f)
        self.nonlinear_terms(a_u, a_f, nl2)
        self.passes.correct(a_u, a_f, lin.u.phi2, lin.f.phi2, nl[0], nl[1], nl2[0], nl2[1],
                            self.dt)
        self.stage = [u, f]  # the old fields become the next step's stage buffers
        return a_u, a_f, tr_s


SCHEMES = {1: ExponentialEuler, 2: ExponentialMidpoint}  # [spectral] order


def scheme_for(order, shape_u, shape_f, dt, nonlinear_terms, linear, parallel=False):
    """The scheme of `[spectral] order` (1 or 2)."""
    return SCHEMES[order](shape_u, shape_f, dt, nonlinear_terms, linear, parallel)
