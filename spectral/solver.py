"""Pseudo-spectral solver of the continuum overdamped Langevin equations (paper Eqs. 3-4).

    d_t u_j = D d_i sigma_ij + eta_j,
    d_t f^a = D_f [-kappa lap^2 f^a + d_i(sigma_ij d_j f^a)] + eta_f^a,
    sigma = C : (sym grad u + grad f . grad f / 2 + eps0 I) + sigma0 I.

Linear parts (kappa q^4 + sigma0 q^2 for f, the non-normal D M(q) for u) are integrated
exactly with exact OU noise (`propagators`); the rest, `nonlinear_terms`, is explicit:
the time-stepping schemes (exponential Euler, order 1, or the ETD2 predictor-corrector,
order 2, with the noise drawn once per step) live in `spectral.timestep`; this class
holds the physics (the nonlinear terms, the barostat, the acceleration factors, spectra).

Barostat ([barostat] present): the homogeneous strain eps0 (isotropic, u0 = eps0 I)
relaxes the mean pressure P = -tr<sigma>/2 = -(lam + mu)(2 eps0 + tr<s>) - sigma0
towards its target with time constant tau (Berendsen form, exact for the linear law):
    eps0 <- eps0 + (1 - exp(-dt/tau)) (P - P_target) / (2 (lam + mu)).
"""
from __future__ import annotations

import warnings

import numba
import numpy as np

from . import kernels as K
from .fft import (FieldTransforms, forget_wisdom, import_wisdom_array, load_cached_wisdom,
                  save_cached_wisdom, wisdom_to_array)
from oddmem.limits import driver_spectra_bytes
from oddmem.rng import COUNTER_GENERATOR, counter_keys

from .grid import Grid, padded_size
from .propagators import (acceleration_factors, flexural_rate, flexural_step, inplane_rate,
                          inplane_step, measured_flexural_rate, measured_inplane_rate)
from .timestep import LinearPropagators, StepNoise, scheme_for

RUNAWAY_MEAN_SQUARE = 25.0  # rms slope or in-plane strain of 5: far outside FvK
MEASURE_STAGES = 4  # [acceleration] reference = "measured": stages of the equilibration


class SpectralSolver:
    def __init__(self, scene):
        self.scene = scene
        m, r, sp = scene.model, scene.run, scene.spectral
        numba.set_num_threads(min(r.threads, numba.config.NUMBA_NUM_THREADS))
        nx, ny = scene.domain.n
        self.grid = g = Grid(nx, ny, *scene.grid_spacing, sp.dealias)
        self.dt, self.area = r.dt, g.area
        self.qx, self.qy = g.qx_full, g.qy_full
        self.dc = m.codim
        cplx = np.complex128
        self.order = sp.order  # of the time-stepping scheme (spectral.timestep)
        self.nonlinear = sp.nonlinear
        self.odd = scene.has_odd
        self.noisy = scene.noise.kT > 0
        self.barostat = scene.barostat
        self.kx_d, self.ky_d = g.derivative_wavenumbers()
        half = g.shape_half
        self.accel = scene.acceleration
        self.steps_done = 0
        if self.accel is not None:
            self.a_u = acceleration_factors(inplane_rate(g, scene), self.accel.max_factor)
            self.a_f = acceleration_factors(flexural_rate(g, scene), self.accel.max_factor)
            if self.accel.reference == "measured":  # plain until the first measurement
                self.a_u, self.a_f = np.ones(half), np.ones(half)
                self._measured = {"ff": np.zeros(half), "uu": np.zeros(half + (2, 2), cplx),
                                  "n": 0, "frozen": False}
        self._build_linear_steps()
        self.u = np.zeros((2,) + half, cplx)
        self.f = np.zeros((self.dc,) + half, cplx)
        self.eps0 = 0.0
        self._pressure = -m.sigma0  # P at the start of the last step (barostat's)
        parallel = r.threads > 1  # the row-parallel twins of every numba pass
        self.scheme = scheme_for(sp.order, self.u.shape, self.f.shape, self.dt,
                                 self.nonlinear_terms if self.nonlinear else None,
                                 self.propagators, parallel)
        # counter-based noise (oddmem.counter_noise): the normals of step n are the
        # stream positions n * _noise_per_step + index of their entry (K.noise_row)
        self._key, self._start_key = counter_keys(r.seed, (r.stream,))
        self._noise = StepNoise.allocate(2 + self.dc, *half, self._key)
        self._noise.mode = K.NOISE_DRAW if self.noisy else K.NOISE_NONE
        self._z = self._noise.z
        self._noise_per_step = self._noise.zr.size
        self._linear_passes = K.linear_passes(parallel)
        self.transforms = None  # (slopes, stresses) FieldTransforms once planned
        self._passes = K.nonlinear_passes(self.dc, parallel=parallel)
        self.slaved = self.nonlinear and sp.slaved_phonons
        self.kx_pad, self.ky_pad = g.padded_wavenumbers()  # for the slaved phonons
        self.kx_parts = np.repeat(self.kx_pad, 2)  # per float of a row (re, im)
        if self.nonlinear:
            self._plan()
        w = g.half_weights()
        self._grad_w = w * g.q2()
        if r.initial == "harmonic" and self.noisy:
            self._draw_harmonic_state()

    # --- Fourier acceleration -------------------------------------------------------------
    def _build_linear_steps(self):
        """Exact linear steps and noise factors, with the acceleration factors folded in
        (propagators._per_mode_dt): the nonlinear terms need no change."""
        acc = self.accel
        a_u = self.a_u if acc is not None and acc.inplane else None
        a_f = self.a_f if acc is not None and acc.flexural else None
        self.lin_u = inplane_step(self.grid, self.scene, self.dt, a_u)
        self.lin_f = flexural_step(self.grid, self.scene, self.dt, a_f)
        # kT = 0: no noise is drawn; typed placeholders keep the kernels' signatures
        self.propagators = LinearPropagators(
            self.lin_u, self.lin_f,
            self.lin_u.noise if self.noisy else np.zeros((1, 1, 2, 2)),
            self.lin_f.noise if self.noisy else np.zeros((1, 1)), self.noisy)
        if hasattr(self, "scheme"):  # rebuilt factors (reference = "measured")
            self.scheme.linear = self.propagators

    def _measure_reference(self):
        """reference = "measured": [run] equilibrate is split into MEASURE_STAGES equal
        stages. The first runs plain (a = 1); at the end of each stage a(q) is rebuilt from
        C_ff and the in-plane covariance sampled (every sample_every steps) over that
        stage's second half, and the last stage's factors are frozen for production.
        A mode still short of equilibrium looks stiffer than it is, so its factor is too
        small rather than too large: the refinement never over-accelerates, and each
        stage multiplies the slow modes' progress (about r_max x stage time)."""
        r, meas = self.scene.run, self._measured
        if meas["frozen"]:
            return
        n, length = self.steps_done, r.equilibrate / MEASURE_STAGES
        stage = min(int((n - 1) // length), MEASURE_STAGES - 1)
        if n - stage * length > length / 2 and n % r.sample_every == 0:
            K.accumulate_spectra(self.u, self.f, meas["ff"], meas["uu"])
            meas["n"] += 1
        if n >= (stage + 1) * length and meas["n"]:
            self._refine_measured(frozen=stage == MEASURE_STAGES - 1)

    def _refine_measured(self, frozen):
        meas, mf, g = self._measured, self.accel.max_factor, self.grid
        ff, uu = meas["ff"] / meas["n"], meas["uu"] / meas["n"]
        self.a_f = acceleration_factors(measured_flexural_rate(self.scene, self.area, ff), mf,
                                        fastest=flexural_rate(g, self.scene).max())
        self.a_u = acceleration_factors(measured_inplane_rate(self.scene, self.area, uu), mf,
                                        fastest=inplane_rate(g, self.scene).max())
        meas["ff"][...], meas["uu"][...], meas["n"] = 0.0, 0.0, 0
        meas["frozen"] = frozen
        self._build_linear_steps()

    def run_datasets(self):
        """Datasets for the run file beyond the spectra: the acceleration factors used
        (DESIGN 4.1), (ny, nx) in the store's layout; empty without [acceleration]."""
        if self.accel is None:
            return {}
        g = self.grid
        return {"acceleration/a_f": g.full_from_half(self.a_f, conjugate=False),
                "acceleration/a_u": g.full_from_half(self.a_u, conjugate=False)}

    def _draw_harmonic_state(self):
        """Start from the exact harmonic equal-time distribution (Lyapunov covariance of
        the in-plane modes, kT L_f / (area D_f (kappa q^4 + sigma0 q^2)) for f) instead of a
        flat sheet: the slow small-q modes then start near their equilibrium amplitude.
        Its normals come from the run's second key (no step's noise reuses them)."""
        self._draw_noise(self._start_key, 0)
        z, c = self._z, self.lin_u.stationary
        self.u[0] = c[..., 0, 0] * z[0]
        self.u[1] = c[..., 1, 0] * z[0] + c[..., 1, 1] * z[1]
        self.f[...] = self.lin_f.stationary * z[2:]
        if self.barostat is not None:
            # start at the barostat's balance: P = target with tr<s> = <|grad f|^2> / 2
            m = self.scene.model
            tr_s = 0.5 * K.weighted_power(self.f, self._grad_w)
            self.eps0 = -0.5 * tr_s - (m.sigma0 + self.barostat.target) / (2 * (m.lam + m.mu))

    # --- FFT plans ------------------------------------------------------------------------
    def _plan(self, wisdom=None):
        """Estimate plans depend only on the problem, provided FFTW sees no wisdom (it
        would use measured wisdom even for FFTW_ESTIMATE): forget it first. Measured
        plans load the machine's wisdom cache, or the checkpoint's wisdom on resume."""
        planner, g = self.scene.spectral.planner, self.grid
        if planner == "estimate":
            forget_wisdom()
        elif wisdom is None:
            load_cached_wisdom()
        else:
            import_wisdom_array(wisdom)
        threads = self.scene.run.threads
        n_stress = 4 if self.scene.model.A_odd != 0 else 3  # A_odd: sigma not symmetric
        band_columns = g.nx // 2  # the slopes' nonzero, the fluxes' needed columns
        slopes = FieldTransforms(2 * self.dc, g.my, g.mx, threads, planner,
                                 columns=band_columns)
        stresses = FieldTransforms(n_stress, g.my, g.mx, threads, planner, n_forward=3)
        self.transforms = (slopes, stresses)
        if planner != "estimate" and wisdom is None:
            save_cached_wisdom()

    # --- dynamics -------------------------------------------------------------------------
    @property
    def transforms_per_evaluation(self):
        """Real 2-D transforms of the padded grid per evaluation of the nonlinear terms."""
        if self.transforms is None:
            return 0
        return sum(t.n_forward + t.n_inverse for t in self.transforms)

    def nonlinear_terms(self, u, f, out):
        """N_u, N_f of Eqs. 3-4 beyond the exactly integrated linear parts; returns tr<s>.

        4 d_c + 6 transforms (+1 with A_odd), the steps of `spectral.kernels`: slopes ->
        s -> the whole stress in Fourier space (slaved phonons outside the band, N_u from
        k . sigma inside it) -> sigma -> fluxes -> N_f (the slopes' and the fluxes'
        transforms pruned to the band's columns: `FieldTransforms`)."""
        m, (G, S), P = self.scene.model, self.transforms, self._passes
        scale = 1.0 / G.sites
        P.fill_slopes(f, self.kx_d, self.ky_d, G.spec)
        G.inverse()
        P.membrane_strain(G.padded, S.padded, self.grid.mx)
        S.forward()
        tr_s = (S.spec[0, 0, 0].real + S.spec[2, 0, 0].real) * scale
        P.stress_spectrum(S.spec, u, self.kx_d, self.ky_d, self.kx_parts, self.ky_pad,
                          m.lam, m.mu, m.K_odd, m.A_odd, self.odd, self.eps0, scale,
                          self.slaved, self.scene.noise.D, out[0])
        S.inverse()
        P.flexural_flux(S.padded[:S.n_inverse], G.padded, self.grid.mx)
        G.forward()
        P.flexural_rhs(G.spec, self.kx_d, self.ky_d, self.scene.noise.D_f, scale, out[1])
        return tr_s

    def _draw_noise(self, key=None, step=None):
        """The normals of `step` (default: the next step's) of stream `key` (default: the
        steps' key) into self._z, alone; the step draws its own inside the linear stage
        (the same numbers)."""
        n = self._noise
        key = n.key if key is None else key
        step = self.steps_done if step is None else step
        self._linear_passes.draw_noise(n.z, n.zr, n.miss, np.uint64(key),
                                       np.uint64(step * self._noise_per_step))

    def step(self):
        self._noise.base = np.uint64(self.steps_done * self._noise_per_step)
        self.u, self.f, tr_s = self.scheme.step(self.u, self.f, self._noise)
        if tr_s is not None:
            self._barostat(tr_s)
        self.steps_done += 1
        if self.accel is not None and self.accel.reference == "measured":
            self._measure_reference()

    def _barostat(self, tr_s):
        m = self.scene.model
        self._pressure = -(m.lam + m.mu) * (2 * self.eps0 + tr_s) - m.sigma0
        if self.barostat is not None:
            gain = -np.expm1(-self.dt / self.barostat.tau)
            self.eps0 += gain * (self._pressure - self.barostat.target) / (2 * (m.lam + m.mu))

    # --- observables ----------------------------------------------------------------------
    def pressure(self):
        """Mean pressure P = -tr<sigma>/2 of the state at the start of the last step (the
        value the barostat used; -sigma0 before the first step or without the nonlinear
        coupling)."""
        return self._pressure

    def new_accumulator(self):
        half = self.grid.shape_half
        return {"ff": np.zeros(half), "uu": np.zeros(half + (2, 2), np.complex128),
                "pressure": np.zeros(1)}

    def accumulate(self, acc):
        K.accumulate_spectra(self.u, self.f, acc["ff"], acc["uu"])
        acc["pressure"][0] += self._pressure

    def full_spectra(self, acc, n):
        g = self.grid
        ff = g.full_from_half(acc["ff"] / n, conjugate=False)
        uu = g.full_from_half(acc["uu"] / n, conjugate=True)
        ff[0, 0] = 0.0
        uu[0, 0] = 0.0
        return ff, uu

    def mean_square_slope(self):
        return K.weighted_power(self.f, self._grad_w) / self.dc

    def mean_square_strain(self):
        return K.weighted_power(self.u, self._grad_w)

    def check(self):
        slope, strain = self.mean_square_slope(), self.mean_square_strain()
        if not (np.isfinite(slope) and np.isfinite(strain) and np.isfinite(self.eps0)):
            return (f"non-finite fields; dt = {self.dt:g} is probably beyond the stability "
                    "limit of the explicit nonlinear terms (see docs/spectral.md)")
        if slope > RUNAWAY_MEAN_SQUARE or strain > RUNAWAY_MEAN_SQUARE:
            return (f"runaway fields (mean |grad f|^2 = {slope:.3g}, mean |grad u|^2 = "
                    f"{strain:.3g}); dt = {self.dt:g} is probably too large for the "
                    "nonlinear terms, or kT/kappa too high for the small-slope model")
        return None

    # --- checkpoint -----------------------------------------------------------------------
    def state(self):
        arrays = {"u": self.u, "f": self.f}
        if self.transforms is not None:
            arrays["fftw_wisdom"] = wisdom_to_array()
        attrs = {"eps0": float(self.eps0), "pressure": float(self._pressure),
                 "rng": {"kind": COUNTER_GENERATOR, "key": str(int(self._noise.key)),
                         "seed": int(self.scene.run.seed),
                         "stream": int(self.scene.run.stream),
                         "position": int(self.steps_done * self._noise_per_step)},
                 "solver_steps": int(self.steps_done)}
        if self.accel is not None and self.accel.reference == "measured":
            meas = self._measured
            arrays.update(accel_ff=meas["ff"], accel_uu=meas["uu"], accel_a_f=self.a_f,
                          accel_a_u=self.a_u)
            attrs.update(accel_n=int(meas["n"]), accel_frozen=bool(meas["frozen"]))
        return arrays, attrs

    def set_state(self, arrays, attrs):
        self.u[...] = arrays["u"]
        self.f[...] = arrays["f"]
        self.eps0 = float(attrs["eps0"])
        self._pressure = float(attrs["pressure"])
        self.steps_done = int(attrs.get("solver_steps", attrs.get("step", 0)))
        self._resume_noise(attrs.get("rng"))
        if self.accel is not None and self.accel.reference == "measured":
            meas = self._measured
            meas["ff"][...], meas["uu"][...] = arrays["accel_ff"], arrays["accel_uu"]
            meas["n"], meas["frozen"] = int(attrs["accel_n"]), bool(attrs["accel_frozen"])
            self.a_f, self.a_u = np.array(arrays["accel_a_f"]), np.array(arrays["accel_a_u"])
            self._build_linear_steps()
        if self.nonlinear and "fftw_wisdom" in arrays:
            self._plan(arrays["fftw_wisdom"])

    def _resume_noise(self, rng):
        """The noise continues at the checkpoint's step: a counter-based stream needs only
        its key. A checkpoint of an earlier oddmem version holds the state of a numpy SFC64
        generator instead: it is read, and the run goes on with the counter-based stream of
        its seed and stream from that step (statistically the same noise, not the bitwise
        continuation of the old stream; said once as a warning)."""
        if isinstance(rng, dict) and rng.get("kind") == COUNTER_GENERATOR:
            self._noise.key = np.uint64(int(rng["key"]))
        elif self.noisy:
            warnings.warn(f"checkpoint at step {self.steps_done} holds the numpy SFC64 noise "
                          "state of an earlier oddmem version: the run continues with the "
                          "counter-based noise of its seed and stream (statistically the "
                          "same, not bitwise the old stream)", stacklevel=3)

    def snapshot(self):
        """Real-space fields u (2, ny, nx) and f (dc, ny, nx) on the unpadded grid."""
        g = self.grid
        n = g.nx * g.ny
        u = np.fft.irfft2(self.u, s=(g.ny, g.nx)) * n
        f = np.fft.irfft2(self.f, s=(g.ny, g.nx)) * n
        return {"u": u, "f": f, "eps0": np.array(self.eps0)}


def memory_estimate(scene):
    """Bytes that SpectralSolver(scene) and the driver will hold, counted from the buffers
    __init__ allocates (keep the two in step; tests/test_bad_inputs.py compares this with
    tracemalloc's peak while a solver is built), without allocating anything. The command
    line refuses a scene whose estimate exceeds the available memory (oddmem.limits)."""
    c16, f8 = 16, 8
    nx, ny = scene.domain.n
    dc, sp = scene.model.codim, scene.spectral
    half = ny * (nx // 2 + 1)                    # rfft half plane (Grid.shape_half)
    # u, f, _z and the scheme's buffers (spectral.timestep): ETD1 N; ETD2 N, N(a), a
    total = (6 if sp.order == 2 else 4) * (2 + dc) * half * c16
    total += 2 * half                            # the noise draw's miss rows (uint8)
    total += 5 * half * 4 * f8                   # lin_u: E, phi1, phi2, noise, stationary
    total += 5 * half * f8                       # lin_f: the same, scalar per q
    total += 2 * half * f8                       # _grad_w and Grid.q2's product
    if sp.nonlinear:
        my, mx = padded_size(ny, sp.dealias), padded_size(nx, sp.dealias)
        per_field = my * (mx // 2 + 1) * c16    # FieldTransforms: in place
        n_stress = 4 if scene.model.A_odd != 0 else 3
        total += (2 * dc + n_stress) * per_field  # the slopes and stresses transforms
    if scene.acceleration is not None:
        total += 2 * half * f8                   # a_u, a_f
        if scene.acceleration.reference == "measured":
            total += half * (f8 + 4 * c16)       # _measured ff, uu
    return total + driver_spectra_bytes(half, nx * ny)
