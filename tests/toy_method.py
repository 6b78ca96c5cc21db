"""A method that lives in the tests only: overdamped harmonic Fourier modes, described by
one `oddmem.methods.Method` with its own scene section `[toy]`. Registered with
`oddmem.methods.register`, it runs through `oddmem.run` and the conformance suite
(tests/test_conformance.py) without any edit of the core: what a new method needs."""
from __future__ import annotations

import json

import numpy as np

from oddmem.methods import Method
from oddmem.rng import seed_sequence
from oddmem.scene import FLOAT, SceneError, _positive

NAME = "toy"


class ToySolver:
    """Each Fourier mode of f and of u_x, u_y relaxes as an exact Ornstein-Uhlenbeck
    process: rate r_f = D_f s kappa q^4 and r_u = D s mu q^2 (s = [toy] stiffness),
    stationary variances kT / (s kappa q^4) and kT / (s mu q^2) per mode (in units of
    the unnormalised DFT's N); q = 0 stays at rest."""

    def __init__(self, scene):
        m, nz, r = scene.model, scene.noise, scene.run
        (self.nx, self.ny), (lx, ly) = scene.domain.n, scene.box_lengths
        self.dt, self.area = r.dt, lx * ly
        self.qx = 2 * np.pi * np.fft.fftfreq(self.nx, lx / self.nx)
        self.qy = 2 * np.pi * np.fft.fftfreq(self.ny, ly / self.ny)
        QX, QY = np.meshgrid(self.qx, self.qy)
        q2 = QX ** 2 + QY ** 2
        q2[0, 0] = np.inf                    # q = 0: no decay and no noise
        s = scene.toy.stiffness
        self.mu = s * m.mu
        bend = s * m.kappa * q2 ** 2
        self.decay_f, self.amp_f = self._ou(nz.D_f * bend, bend, nz.kT)
        self.decay_u, self.amp_u = self._ou(nz.D * self.mu * q2, self.mu * q2, nz.kT)
        self.rng = np.random.default_rng(seed_sequence(r.seed, (r.stream,)))
        self.f = np.zeros((self.ny, self.nx))
        self.u = np.zeros((2, self.ny, self.nx))

    def _ou(self, rate, stiffness, kT):
        decay = np.exp(-rate * self.dt)
        decay[0, 0] = 1.0
        amp = np.sqrt(kT * (1.0 - decay ** 2) / stiffness)
        return decay, amp

    def _relax(self, field, decay, amp):
        noise = np.fft.fft2(self.rng.standard_normal(field.shape))
        return np.fft.ifft2(np.fft.fft2(field) * decay + amp * noise).real

    def step(self):
        self.f = self._relax(self.f, self.decay_f, self.amp_f)
        self.u = self._relax(self.u, self.decay_u, self.amp_u)

    def new_accumulator(self):
        return {"ff": np.zeros((self.ny, self.nx)),
                "uu": np.zeros((self.ny, self.nx, 2, 2), complex), "pressure": np.zeros(1)}

    def accumulate(self, acc):
        n = self.nx * self.ny
        fq = np.fft.fft2(self.f) / n
        uq = np.moveaxis(np.fft.fft2(self.u) / n, 0, -1)
        acc["ff"] += (fq * fq.conj()).real
        acc["uu"] += uq[..., :, None] * uq[..., None, :].conj()
        acc["pressure"][0] += self.pressure()

    def full_spectra(self, acc, n):
        ff, uu = acc["ff"] / n, acc["uu"] / n
        ff[0, 0] = 0.0
        uu[0, 0] = 0.0
        return ff, uu

    def pressure(self):
        """A strain-like mean, -s mu <|u|^2>: it fluctuates, and is 0 at rest."""
        return float(-self.mu * np.mean(self.u ** 2))

    def check(self):
        if not (np.isfinite(self.f).all() and np.isfinite(self.u).all()):
            return "non-finite toy field"
        return None

    def state(self):
        return ({"f": self.f.copy(), "u": self.u.copy()},
                {"rng": json.dumps(self.rng.bit_generator.state)})

    def set_state(self, arrays, attrs):
        self.f[...] = arrays["f"]
        self.u[...] = arrays["u"]
        self.rng.bit_generator.state = json.loads(attrs["rng"])

    def snapshot(self):
        return {"f": self.f.copy(), "u": self.u.copy()}


def check(scene):
    if scene.model.codim != 1:
        raise SceneError("[model] codim", "the toy method has one height field")


def memory_bytes(scene):
    nx, ny = scene.domain.n
    return 64 * nx * ny


def dt_warning(scene):
    """The fastest mode's decay exponent per step: beyond 50 the step resolves no
    dynamics of the grid's shortest modes (they are redrawn from equilibrium)."""
    m, nz = scene.model, scene.noise
    q_max = np.pi / min(scene.grid_spacing)
    fastest = nz.D_f * scene.toy.stiffness * m.kappa * q_max ** 4 * scene.run.dt
    if fastest > 50.0:
        return ("warning: [run] dt resolves no toy dynamics (fastest decay "
                f"{fastest:.3g} per step)")
    return None


TOY = Method(
    name=NAME,
    solver=ToySolver,
    memory_bytes=memory_bytes,
    schema={"stiffness": (FLOAT, 1.0, _positive)},
    section_doc="Settings of the toy method (tests only).",
    key_docs={"stiffness": ("-", "Factor on every restoring rate and stiffness.")},
    check=check,
    dt_warning=dt_warning,
    run_summary=lambda path: "toy: every mode relaxed exactly",
)
