"""The mesh method as the core sees it (`oddmem.methods.Method`): its `[mesh]` scene
section, its scene checks and its box fixed by the lattice, the continuum lambda
lam + 8 C2, its dt limit, warnings and notes (mesh.limits), the exact dt limit a run is
held to (mesh.stability), its export frames and its fold summary. The solver
(mesh.solver, with its compiled kernels) is imported when a solver is built.
"""
from __future__ import annotations

import numpy as np

from oddmem.methods import Method
from oddmem.scene import FLOAT, STR, SceneError, _nonneg, _one_of

from . import limits
from .folds import fold_summary
from .lattice import ROW_HEIGHT, build_faces, build_lattice

SCHEMA = {
    "C2": (FLOAT, 0.0, _nonneg),
    "force": (STR, "conservative", _one_of("conservative", "paper")),
    "integrator": (STR, "baoab", _one_of("baoab", "euler")),
    # in-plane drift: explicit (the scheme's), or its linear part integrated exactly
    # per lattice mode (mesh.exponential; large K_odd, docs/mesh.md)
    "inplane": (STR, "explicit", _one_of("explicit", "exponential")),
}

MODULUS = "energy / length^2"
KEY_DOCS = {  # key -> (units, meaning): docs/scene-keys.md
    "C2": (MODULUS, "Area potential; adds 8 C2 to the sheet's continuum lambda."),
    "force": ("-", "conservative: exactly -grad E for even moduli; paper: the T-scheme "
              "force as printed (DESIGN 3.4)."),
    "integrator": ("-", "BAOAB-limit or Euler-Maruyama (O(dt) bias)."),
    "inplane": ("-", "In-plane drift stepped explicitly, or its linear part integrated "
                "exactly per lattice mode (large K_odd)."),
}


def box_lengths(scene):
    """The lattice's box (n_x, n_y sqrt(3)/2): spacing 1, rows sqrt(3)/2 apart (DESIGN 3.4)."""
    nx, ny = scene.domain.n
    return (float(nx), float(ny * ROW_HEIGHT))


def lam_shift(scene):
    """The area potential's 8 C2 in the continuum lambda (DESIGN 3.4)."""
    return 8.0 * scene.mesh.C2


def check(scene):
    """What the lattice fixes (codim 1, spacing 1, the box), no homogeneous stress, and
    the exponential in-plane step without [acceleration]."""
    m = scene.model
    if m.codim != 1:
        raise SceneError("[model] codim", "the mesh method supports codim = 1 only")
    if scene.domain.spacing != 1.0:
        raise SceneError("[domain] spacing", "the mesh lattice spacing is 1")
    given, box = scene.domain.length, scene.box_lengths
    if given is not None and any(abs(g - b) > 1e-9 * b for g, b in zip(given, box)):
        raise SceneError("[domain] length", "a mesh's box is fixed by its lattice: "
                         f"[{box[0]!r}, {box[1]!r}] for n = {list(scene.domain.n)} "
                         f"(got {list(given)})")
    if m.sigma0 != 0.0:
        raise SceneError("[model] sigma0", "the mesh method has no homogeneous stress; "
                         "use [barostat] target")
    if scene.mesh.inplane == "exponential" and scene.acceleration is not None:
        raise SceneError("[mesh] inplane", "'exponential' cannot be combined with "
                         "[acceleration] (remove one of them)")


def seam_free_faces(positions, faces, box):
    """The faces whose edges are shorter than half the box (no wrap-around triangles)."""
    e1 = positions[faces[:, 1], :2] - positions[faces[:, 0], :2]
    e2 = positions[faces[:, 2], :2] - positions[faces[:, 0], :2]
    keep = (np.abs(e1) < 0.5 * box).all(1) & (np.abs(e2) < 0.5 * box).all(1)
    return faces[keep]


def export_frames(scene, snaps):
    """(points, cells, point_data) per mesh snapshot: the vertices' positions, the
    triangles of the lattice without those across the periodic seam, point data z."""
    nx, ny = scene.domain.n
    faces = build_faces(nx, ny)
    box0 = np.array(build_lattice(nx, ny).box)
    for pos, scale in zip(snaps["positions"], snaps["box_scale"]):
        yield (pos, [("triangle", seam_free_faces(pos, faces, box0 * scale))],
               {"z": pos[:, 2].copy()})


METHOD = Method(
    name="mesh",
    solver="mesh.solver:MeshSolver",
    memory_bytes="mesh.solver:memory_estimate",
    schema=SCHEMA,
    section_doc="Settings of the triangulated-sheet solver (docs/mesh.md).",
    key_docs=KEY_DOCS,
    check=check,
    # the exact linear dt limit of the lattice (docs/mesh.md)
    check_run="mesh.stability:check_linear_dt",
    box_lengths=box_lengths,
    lam_shift=lam_shift,
    lam_shift_text="8 C2",
    dt_limit=limits.mesh_linear_dt_limit,
    dt_warning=limits.mesh_dt_warning,
    acceleration_notes=limits.acceleration_notes,
    export_frames=export_frames,
    run_summary=fold_summary,   # thermal folds: counted (mesh.folds)
    compile_seconds=30,  # typical CPU seconds (README, "First run")
)
