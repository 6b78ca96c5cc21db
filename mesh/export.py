"""Export mesh snapshots of a run file to XDMF (ParaView) with meshio.

    python -m mesh.export RUN.h5 OUT.xdmf

Connectivity is a pure function of [domain] n (`mesh.lattice.build_faces`), so snapshots
store positions and the box scale only; faces crossing the periodic seam are left out so
the exported sheet is drawn without wrap-around triangles. Point data: height z.
"""
from __future__ import annotations

import sys

import h5py
import meshio
import numpy as np

from oddmem.scene import parse_scene

from .lattice import build_faces, build_lattice


def seam_free_faces(positions, faces, box):
    e1 = positions[faces[:, 1], :2] - positions[faces[:, 0], :2]
    e2 = positions[faces[:, 2], :2] - positions[faces[:, 0], :2]
    keep = (np.abs(e1) < 0.5 * box).all(1) & (np.abs(e2) < 0.5 * box).all(1)
    return faces[keep]


def export(run_path, out_path):
    with h5py.File(run_path, "r") as f:
        scene = parse_scene(f.attrs["scene"])
        g = f["snapshots"]
        steps, positions, scales = g["step"][...], g["positions"][...], g["box_scale"][...]
    lat = build_lattice(*scene.domain.n)
    faces = build_faces(*scene.domain.n)
    box0 = np.array(lat.box)
    with meshio.xdmf.TimeSeriesWriter(out_path) as writer:
        writer.write_points_cells(positions[0], [("triangle", seam_free_faces(
            positions[0], faces, box0 * scales[0]))])
        for step, pos in zip(steps, positions):
            writer.write_data(int(step), point_data={"z": pos[:, 2]})
    return len(steps)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m mesh.export RUN.h5 OUT.xdmf", file=sys.stderr)
        return 2
    n = export(*argv)
    print(f"{n} snapshots written to {argv[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
