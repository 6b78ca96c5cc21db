"""The continuum moduli and noise of a scene: the one place that maps a method's
parameters to the continuum theory (DESIGN 3.4: a mesh's area stiffness C2 adds 8 C2 to
lam, `Scene.lam_continuum`). `compare` (theory, fits, agreement) reads scenes only
through `Moduli.from_scene`."""
from __future__ import annotations


class Moduli:
    """Bare moduli and noise of a scene, the continuum values (mesh: lam + 8 C2)."""

    def __init__(self, lam, mu, kappa, K_odd=0.0, A_odd=0.0, kT=1.0, D=1.0, D_f=1.0,
                 L=None, L_f=None, codim=1, sigma0=0.0):
        self.lam, self.mu, self.kappa = float(lam), float(mu), float(kappa)
        self.K_odd, self.A_odd = float(K_odd), float(A_odd)
        self.kT, self.D, self.D_f = float(kT), float(D), float(D_f)
        self.L = self.D if L is None else float(L)
        self.L_f = self.D_f if L_f is None else float(L_f)
        self.codim, self.sigma0 = int(codim), float(sigma0)

    @classmethod
    def from_scene(cls, scene):
        m, n = scene.model, scene.noise
        return cls(scene.lam_continuum, m.mu, m.kappa, m.K_odd, m.A_odd, n.kT, n.D, n.D_f,
                   scene.L, scene.L_f, m.codim, m.sigma0)

    @property
    def fd(self):
        """Fluctuation-dissipation holds (L = D and L_f = D_f)."""
        return self.L == self.D and self.L_f == self.D_f

    def inplane(self):
        return dict(lam=self.lam, mu=self.mu, K_odd=self.K_odd, A_odd=self.A_odd)

    def noise(self):
        return dict(kT=self.kT, D=self.D, L=self.L)

    def replace(self, **kw):
        d = dict(vars(self))
        d.update(kw)
        return Moduli(**d)

    def __repr__(self):
        return "Moduli(" + ", ".join(f"{k}={v!r}" for k, v in vars(self).items()) + ")"
