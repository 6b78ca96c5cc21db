"""`oddmem export RUN.h5 OUT.pvd`: a run file's field snapshots as a ParaView time series.

OUT.pvd is a VTK collection (one `DataSet` per snapshot, `timestep` = physical time
step * dt) of unstructured-grid files OUT-000000.vtu, OUT-000001.vtu, ... written next
to it (meshio). Every frame carries its own geometry, with the height as the third
coordinate, as the run's method draws it (its `export_frames`, oddmem.methods):
* mesh runs: the vertices' positions (x, y, z), triangles of `mesh.lattice.build_faces`
  without those that cross the periodic seam; point data `z` (mesh.method);
* spectral runs: the unpadded grid as a surface of quads, points (x_i, y_j, f_1), point
  data `u` (the in-plane displacement, z component 0) and `f` (all co-dimensions)
  (spectral.method).

The export only reads RUN.h5 (after verifying its checksums) and writes nothing but OUT
and its frames, all in OUT's folder; it refuses an OUT or a frame name that resolves to
the run file (or its `.prev`, `.lock`), and existing outputs unless `force`. Files are
written under temporary names and renamed at the end; on any error none is left.
"""
from __future__ import annotations

import contextlib
import os
from xml.sax.saxutils import quoteattr

from .errors import InputError, StorageError
from .methods import method_of
from .paths import same_file
from .scene import parse_scene
from .store import _attr, check_output_path, open_verified, prev_name

SUFFIXES = (".pvd",)


def frame_paths(out, n_frames):
    """The .vtu file of each frame: OUT's stem plus a 6-digit index, in OUT's folder."""
    stem, _ = os.path.splitext(out)
    return [f"{stem}-{i:06d}.vtu" for i in range(n_frames)]


def check_targets(run_path, targets, force):
    """Refuse (exit 2) outputs that are the run file, its companions, or that exist."""
    protected = [run_path, prev_name(run_path), f"{run_path}.lock"]
    for target in targets:
        if any(same_file(target, p) for p in protected):
            raise InputError("OUT", f"{target} would overwrite the run file {run_path}")
        check_output_path(target, key="OUT", exists_ok=force)


@contextlib.contextmanager
def open_snapshots(run_path):
    """(scene, the /snapshots group) of a verified run file, open for reading frame by
    frame; InputError if it is no run file or has no snapshots."""
    with open_verified(run_path) as f:
        scene = parse_scene(str(_attr(f.attrs["scene"])))
        if "snapshots" not in f or not len(f["snapshots/step"]):
            raise InputError(str(run_path), "has no snapshots (set [run] snapshot_every)")
        yield scene, f["snapshots"]


def collection_xml(frames, times):
    """The .pvd text: one DataSet per frame (file names relative to the .pvd)."""
    rows = "\n".join(f'    <DataSet timestep="{t!r}" part="0" file={quoteattr(name)}/>'
                     for name, t in zip(frames, times))
    return ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
            f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")


def export(run_path, out_path, force=False):
    """Write OUT.pvd and its frames from RUN.h5's snapshots; returns the frame count."""
    run_path, out_path = os.fspath(run_path), os.fspath(out_path)
    if same_file(out_path, run_path):
        raise InputError("OUT", f"{out_path} would overwrite the run file {run_path}")
    if os.path.splitext(out_path)[1].lower() not in SUFFIXES:
        raise InputError("OUT", f"{out_path}: unknown suffix (supported: "
                         f"{', '.join(SUFFIXES)})")
    with open_snapshots(run_path) as (scene, snaps):
        frames = frame_paths(out_path, len(snaps["step"]))
        check_targets(run_path, [out_path] + frames, force)
        frames_of = method_of(scene).export_frames
        if frames_of is None:
            raise InputError(str(run_path), f"the {scene.run.method} method has no export")
        times = [float(step) * scene.run.dt for step in snaps["step"][...]]
        _write_frames(out_path, frames, frames_of(scene, snaps), times)
    return len(frames)


def _write_frames(out_path, frames, contents, times):
    """Each frame and then the collection under temporary names, renamed at the end; on
    any error every file written is removed (StorageError for a disk error)."""
    import meshio
    written = []
    try:
        for path, (points, cells, point_data) in zip(frames, contents):
            tmp = f"{path}.tmp-{os.getpid()}"
            written.append(tmp)
            meshio.write(tmp, meshio.Mesh(points, cells, point_data=point_data),
                         file_format="vtu")
        tmp = f"{out_path}.tmp-{os.getpid()}"
        written.append(tmp)
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(collection_xml([os.path.basename(p) for p in frames], times))
        for tmp, path in zip(written, frames + [out_path]):
            os.replace(tmp, path)
    except BaseException as err:
        for tmp in written:
            with contextlib.suppress(OSError):
                os.remove(tmp)
        if isinstance(err, OSError):
            raise StorageError(f"{out_path}: cannot write the export "
                               f"({err.strerror or err})") from None
        raise
