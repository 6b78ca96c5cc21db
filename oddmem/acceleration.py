"""What `oddmem run` tells a user whose scene asks for `[acceleration]`.

The numbers are measurements (docs/validation/acceleration.md), not bounds; each line
names where it was measured so a user can judge how far it carries to their scene.
"""
from __future__ import annotations

import math

from .methods import method_of

# [barostat] with [acceleration]: the equilibration must last this many barostat times
# (docs/validation/acceleration_barostat.md: 32^2, kappa/kT = 1, lam = mu = 20, dt = 8e-5,
# 8000 equilibration steps = 0.64 time units: with tau = 10 the production's block
# pressures drifted from -2.2 to -0.57 and eta came out 0.41 +- 0.25; with tau = 0.002
# they were zero from the first block, C_ff(q_min) steady, eta 0.88 +- 0.01)
BAROSTAT_EQUILIBRATION_TIMES = 10.0


def run_notes(scene):
    """Lines (without the 'oddmem: ' prefix) for `oddmem run` about [acceleration]: the
    method's own (`acceleration_notes`: spectral.limits, mesh.limits), then the
    barostat's (`barostat_equilibration_warning`)."""
    if scene.acceleration is None:
        return []
    return method_of(scene).acceleration_notes(scene) + barostat_equilibration_warning(scene)


def barostat_equilibration_warning(scene):
    """The warning, as a list of one line, that [run] equilibrate lasts fewer than
    BAROSTAT_EQUILIBRATION_TIMES barostat times tau ([] otherwise, or without
    [barostat]). The box strain is not accelerated: it relaxes the pressure as
    exp(-t / tau) in physical time, from the tension (lam + mu) <|grad f|^2> / 2 a box
    held at its start strain takes up as the sheet fluctuates, while an accelerated run
    spans few time units. Until it has relaxed the production samples a sheet under a
    decaying tension, and the "measured" factors are built from spectra stiffened by it
    (too small at small q, which then relax slowly)."""
    baro, r = scene.barostat, scene.run
    if baro is None:
        return []
    t_eq = r.equilibrate * r.dt
    if t_eq >= BAROSTAT_EQUILIBRATION_TIMES * baro.tau:
        return []
    n = BAROSTAT_EQUILIBRATION_TIMES
    return [f"warning: [barostat] tau = {baro.tau:g} is not short against the equilibration "
            f"([run] equilibrate x dt = {t_eq:.3g} time units, {t_eq / baro.tau:.2g} tau): "
            "the box is not accelerated and relaxes the pressure only as exp(-t/tau), so "
            "the production samples a sheet under a decaying tension and fitted exponents "
            "are biased (measured at 32^2, kappa/kT = 1, tau = 10: block pressures -2.2 "
            "to -0.57, eta 0.41 +- 0.25 against 0.88 +- 0.01 with tau = 0.002; "
            "docs/validation/acceleration_barostat.md); use tau <= "
            f"{t_eq / n:.2g} or equilibrate >= {math.ceil(n * baro.tau / r.dt)} steps"]


def odd_moduli_warning(scene, finding):
    """The warning that odd moduli with [acceleration] need not sample Boltzmann,
    followed by what the method measured there (`finding`, with its reference), as a
    list of one line; [] for even moduli."""
    if not scene.has_odd:
        return []
    return ["warning: odd moduli with [acceleration]: the anharmonic steady state is not "
            "Boltzmann and may depend on the mobility; " + finding]
