"""What `oddmem run` tells a user whose scene asks for `[acceleration]`.

The numbers are measurements (docs/validation/acceleration.md), not bounds; each line
names where it was measured so a user can judge how far it carries to their scene.
"""
from __future__ import annotations

from .methods import method_of


def run_notes(scene):
    """Lines (without the 'oddmem: ' prefix) for `oddmem run` about [acceleration]: the
    method's own (`acceleration_notes`: spectral.limits, mesh.limits)."""
    if scene.acceleration is None:
        return []
    return method_of(scene).acceleration_notes(scene)


def odd_moduli_warning(scene, finding):
    """The warning that odd moduli with [acceleration] need not sample Boltzmann,
    followed by what the method measured there (`finding`, with its reference), as a
    list of one line; [] for even moduli."""
    if not scene.has_odd:
        return []
    return ["warning: odd moduli with [acceleration]: the anharmonic steady state is not "
            "Boltzmann and may depend on the mobility; " + finding]
