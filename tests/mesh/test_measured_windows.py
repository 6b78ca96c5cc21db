"""reference = "measured" on the mesh: the last equilibration window absorbs the
remainder of `equilibrate`, so the frozen factors come from a window that holds samples.

Bug caught (docs/validation/acceleration_mesh.md 6): with `equilibrate` not a
multiple of 8 the remainder formed a last window of a few steps without a sample step;
its empty spectra gave a = 1 everywhere and froze it, so the run went on unaccelerated
without a message (equilibrate 74369: a_f(q_min) = 1, tau_ff 1.85e4 steps; 74400: 378)."""
import numpy as np

from mesh.precondition import factors_of_scene
from mesh.solver import MeshSolver

from .test_acceleration import HARMONIC, MEASURED, accelerated


def test_a_remainder_of_equilibrate_does_not_freeze_the_plain_factors():
    # the harmonic sheet of test_measured_factors_equal_bare_ones_for_the_harmonic_sheet
    # (its bounds); window 1000 steps, remainder 3 steps (8001-8003) with no step divisible by 5
    s = MeshSolver(accelerated(MEASURED, **HARMONIC, dt=0.02, equilibrate=8003,
                               sample_every=5))
    assert s.measured.window_ends(7000) and not s.measured.window_ends(8000)
    assert s.measured.window_ends(8003)
    s.advance(8003)
    _, bare_f = factors_of_scene(s.scene)
    ratio = s.precond.a_f / bare_f
    assert np.median(ratio) > 0.85, np.median(ratio)   # measured, not a = 1
    assert s.precond.a_f.max() > 10.0
