"""The one reader of run files: `open_run_file` opens one (plain words for a file that is
missing, a folder, not HDF5, unreadable or not an oddmem run file), `open_verified` also
verifies its checksums, and `read_run` returns its contents as one `RunFile`: what
`oddmem.open_run` returns and what `compare`, the fit, the plots, the paper pipeline
and the export read. A file whose data do not match its checksums raises RunFileDamaged
(a RunFileError, exit 2) naming the object."""
from __future__ import annotations

import contextlib
import json
import os
from dataclasses import dataclass, field

import h5py
import numpy as np

from ..errors import InputError, OddmemError
from ..scene import Scene, SceneError, parse_scene
from .attrs import _attr
from .checksums import verify_checksums
from .labels import SPECTRA_LABELS

# groups that `RunFile.datasets` leaves out: the spectra (its own fields), the writer's
# checkpoint and history, and the snapshots (read frame by frame, `open_verified`)
NOT_RUN_DATASETS = ("spectra", "checkpoint", "checkpoint_history", "snapshots")
# root attributes stored as JSON text, decoded in `RunFile.provenance`
JSON_ATTRS = ("versions", "thread_counts", "rng", "events")


def open_run_file(path):
    """The run file at `path` open for reading (an h5py.File), or InputError (exit 2)
    naming the file in plain words, never HDF5's internals: no such file, a folder, not
    an HDF5 file, an HDF5 file that cannot be read (truncated or damaged), or one that
    is not an oddmem run file (no /spectra group or no valid `scene` attribute)."""
    path = os.fspath(path)
    if not os.path.lexists(path):
        raise InputError(path, "no such file")
    if os.path.isdir(path):
        raise InputError(path, "is a folder, not a run file")
    try:
        if not h5py.is_hdf5(path):
            raise InputError(path, "not an HDF5 file (an oddmem run file is HDF5)")
        f = h5py.File(path, "r")
    except OSError as err:
        reason = err.strerror if isinstance(err.errno, int) and err.strerror else (
            "truncated or damaged")
        raise InputError(path, f"cannot read the HDF5 file ({reason})") from None
    try:
        if "spectra" not in f or "scene" not in f.attrs:
            raise InputError(path, "not a complete oddmem run file (no /spectra group or "
                             "no scene attribute): another HDF5 file")
        try:
            parse_scene(str(_attr(f.attrs["scene"])))
        except (SceneError, TypeError):
            raise InputError(path, "not an oddmem run file (its scene attribute is no "
                             "scene this oddmem reads)") from None
    except BaseException:
        f.close()
        raise
    return f


@contextlib.contextmanager
def open_verified(path, warn=None):
    """The run file open for reading (open_run_file) after verifying its checksums
    (verify_checksums: RunFileDamaged names the object that does not match; `warn`
    takes the line for a file of an oddmem without checksums)."""
    with open_run_file(path) as f:
        verify_checksums(f, os.fspath(path), warn=warn)
        yield f


@dataclass
class RunFile:
    """A run file's contents as arrays (either method; layout in oddmem/store/__init__.py).

    spectra: {"ff": (ny, nx), "uu": (ny, nx, 2, 2)} means over all samples;
    blocks: the same per block (first axis = block); qx, qy: wavevectors (fftfreq
    order); q: |q| on the (ny, nx) grid; area, n_samples, sample_interval_time,
    pressure (mean sampled pressure, NaN if none); scene: the Scene that made it;
    provenance: the root attributes (versions, host, threads, rng, status, ...);
    block_pressures: (n_blocks,) mean pressure per block (empty: the file has none);
    datasets: {name: array} of the datasets the run loop writes beside the spectra
    (e.g. means/area_scale, acceleration/a_f, mesh/fold_events);
    checkpoint_attrs: the attributes of the last checkpoint (step, box_scale, ...).
    """

    path: str
    scene: Scene
    qx: np.ndarray
    qy: np.ndarray
    spectra: dict
    blocks: dict
    area: float
    n_samples: int
    sample_interval_time: float
    pressure: float
    provenance: dict = field(repr=False)
    block_pressures: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    datasets: dict = field(default_factory=dict, repr=False)
    checkpoint_attrs: dict = field(default_factory=dict, repr=False)

    @property
    def method(self):
        return self.scene.run.method

    @property
    def q(self):
        QX, QY = np.meshgrid(self.qx, self.qy)
        return np.hypot(QX, QY)

    @property
    def status(self):
        return self.provenance.get("status")

    @property
    def steps_done(self):
        return int(self.provenance.get("steps_done", 0))

    def to_xarray(self):
        """An xarray.Dataset: ff(qy, qx), uu(qy, qx, i, j), blocks_ff(block, qy, qx),
        blocks_uu(block, qy, qx, i, j), with units and descriptions (needs the optional
        extra: pip install "oddmem[xarray]")."""
        try:
            import xarray as xr
        except ImportError:
            raise ImportError('RunFile.to_xarray needs xarray: pip install "oddmem[xarray]"'
                              ) from None

        def var(name, dims, data):
            units, description = SPECTRA_LABELS[name]
            return xr.Variable(dims, data, {"units": units, "description": description})

        grid, comp = ("qy", "qx"), ("qy", "qx", "i", "j")
        coords = {"qx": var("qx", ("qx",), self.qx), "qy": var("qy", ("qy",), self.qy),
                  "i": var("i", ("i",), np.arange(2)), "j": var("j", ("j",), np.arange(2))}
        coords["block"] = ("block", np.arange(self.blocks["ff"].shape[0]))
        data = {"ff": var("ff", grid, self.spectra["ff"]),
                "uu": var("uu", comp, self.spectra["uu"]),
                "blocks_ff": var("blocks/ff", ("block",) + grid, self.blocks["ff"]),
                "blocks_uu": var("blocks/uu", ("block",) + comp, self.blocks["uu"])}
        attrs = {"path": self.path, "method": self.method, "area": self.area,
                 "n_samples": self.n_samples, "pressure": self.pressure,
                 "sample_interval_time": self.sample_interval_time,
                 "scene": self.scene.text}
        return xr.Dataset(data, coords=coords, attrs=attrs)


def read_run(path, warn=None) -> RunFile:
    """The contents of the run file at `path`, read once after verifying its checksums
    (open_verified). InputError (exit 2) naming the file where it is no run file
    (open_run_file), lacks a dataset (killed before its first commit, or written by
    something else) or cannot be read; RunFileDamaged naming the object that does not
    match its checksum."""
    path = os.fspath(path)
    try:
        with open_verified(path, warn=warn) as f:
            return _contents(f, path)
    except OddmemError:
        raise
    except KeyError:
        raise InputError(path, "not a complete oddmem run file (some of its datasets "
                         "are missing): a run killed before its first commit, or a "
                         "file written by something else") from None
    except (OSError, RuntimeError, ValueError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise InputError(path, f"cannot read the HDF5 file: truncated or damaged "
                         f"({first})") from None


def _contents(f, path):
    """The RunFile of an open run file."""
    sp = f["spectra"]
    prov = {k: _attr(v) for k, v in f.attrs.items()}
    for k in JSON_ATTRS:
        if isinstance(prov.get(k), str):
            prov[k] = json.loads(prov[k])
    pressures = sp.get("blocks/pressure")
    return RunFile(
        path=path, scene=parse_scene(prov["scene"]), qx=sp["qx"][...], qy=sp["qy"][...],
        spectra={"ff": sp["ff"][...], "uu": sp["uu"][...]},
        blocks={"ff": sp["blocks/ff"][...], "uu": sp["blocks/uu"][...]},
        area=float(sp.attrs["area"]), n_samples=int(sp.attrs["n_samples"]),
        sample_interval_time=float(sp.attrs["sample_interval_time"]),
        pressure=float(sp.attrs.get("pressure", np.nan)), provenance=prov,
        block_pressures=np.asarray(pressures[...] if pressures is not None else [], float),
        datasets=_run_datasets(f),
        checkpoint_attrs={k: _attr(v) for k, v in f["checkpoint"].attrs.items()}
        if "checkpoint" in f else {})


def _run_datasets(f):
    """{name: array} of every dataset outside NOT_RUN_DATASETS."""
    out = {}

    def take(name, obj):
        if isinstance(obj, h5py.Dataset) and name.split("/")[0] not in NOT_RUN_DATASETS:
            out[name] = obj[()]
    f.visititems(take)
    return out
