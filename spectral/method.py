"""The spectral method as the core sees it (`oddmem.methods.Method`): its `[spectral]`
scene section, its scene checks, its dt limit, warnings and notes (spectral.limits), its
export frames and its sweep warm-up. The solver (spectral.solver, with its FFTW plans and
compiled kernels) is imported when a solver is built.
"""
from __future__ import annotations

import numpy as np

from oddmem.methods import Method
from oddmem.scene import BOOL, INT, STR, SceneError, _one_of

from . import limits

SCHEMA = {
    "dealias": (STR, "2x", _one_of("2x", "3/2", "none")),
    "nonlinear": (BOOL, True, None),
    "order": (INT, 2, _one_of(1, 2)),
    "slaved_phonons": (BOOL, True, None),
    "planner": (STR, "estimate", _one_of("estimate", "measure", "patient")),
}

KEY_DOCS = {  # key -> (units, meaning): docs/scene-keys.md
    "dealias": ("-", "Dealiasing of the nonlinear terms (2x: exact for the cubic term)."),
    "nonlinear": ("-", "false: the harmonic (linear) equations only."),
    "order": ("-", "Time-stepping order: 1 exponential Euler, 2 the second-order scheme."),
    "slaved_phonons": ("-", "In-plane modes beyond the grid's band relax quasi-statically "
                       "instead of being absent."),
    "planner": ("-", "FFTW planner; estimate gives the same plans, hence bitwise the same "
                "files, in any process."),
}


def check(scene):
    """A box given twice, and a barostat on the linear equations (no pressure)."""
    if scene.domain.length is not None and scene.domain.spacing != 1.0:
        raise SceneError("[domain] length", "give length or spacing, not both")
    if scene.barostat is not None and not scene.spectral.nonlinear:
        raise SceneError("[barostat]", "a barostat needs the nonlinear coupling "
                         "([spectral] nonlinear = true)")


def decoupled(scene):
    """The linear equations: u and f do not couple."""
    return not scene.spectral.nonlinear


def warm_up_key(scene):
    """The FFTW plans of a nonlinear scene: built once per configuration in a sweep's
    parent process, so that every local worker loads the same plans (same bits)."""
    if not scene.spectral.nonlinear:
        return None
    return (scene.domain.n, scene.spectral.dealias, scene.spectral.planner,
            scene.run.threads, scene.model.codim)


def grid_quads(nx, ny):
    """Quads of an ny x nx point grid (points numbered j * nx + i), no periodic seam."""
    j, i = np.meshgrid(np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
    p = (j * nx + i).ravel()
    return np.stack([p, p + 1, p + nx + 1, p + nx], axis=1)


def export_frames(scene, snaps):
    """(points, cells, point_data) per spectral snapshot: the unpadded grid as a surface
    of quads, points (x_i, y_j, f_1), point data u (z component 0) and f."""
    nx, ny = scene.domain.n
    hx, hy = scene.grid_spacing
    y, x = np.meshgrid(np.arange(ny) * hy, np.arange(nx) * hx, indexing="ij")
    quads = [("quad", grid_quads(nx, ny))]
    for u, f in zip(snaps["u"], snaps["f"]):
        points = np.stack([x.ravel(), y.ravel(), f[0].ravel()], axis=1)
        u3 = np.stack([u[0].ravel(), u[1].ravel(), np.zeros(nx * ny)], axis=1)
        f_data = f.reshape(f.shape[0], -1).T
        yield points, quads, {"u": u3, "f": f_data[:, 0] if f.shape[0] == 1 else f_data}


METHOD = Method(
    name="spectral",
    solver="spectral.solver:SpectralSolver",
    memory_bytes="spectral.solver:memory_estimate",
    schema=SCHEMA,
    section_doc="Settings of the pseudo-spectral solver (docs/spectral.md).",
    key_docs=KEY_DOCS,
    check=check,
    decoupled=decoupled,
    dt_limit=limits.spectral_dt_limit,
    dt_warning=limits.spectral_dt_warning,
    accuracy_note=limits.accuracy_note,
    acceleration_notes=limits.acceleration_notes,
    export_frames=export_frames,
    warm_up_key=warm_up_key,
    compile_seconds=10,  # typical CPU seconds (README, "First run")
)
