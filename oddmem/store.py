"""The run file (HDF5 via h5py, DESIGN.md 4.2), written by both solvers, read by `compare`.

Layout:
    /                   attrs: scene, method, oddmem_version, seed, created, git_describe,
                        versions (JSON), host, threads
    /spectra/qx, qy     wavevectors, numpy fftfreq order
    /spectra/ff         (ny, nx) <|f_q|^2> per co-dimension (running mean)
    /spectra/uu         (ny, nx, 2, 2) <u_i(q) u_j(q)^*>
    /spectra            attrs: n_samples, area, sample_interval_time, n_blocks
    /spectra/blocks/ff, /spectra/blocks/uu   per-block means, first axis = block
    /checkpoint         the solver's state, accumulators and RNG state (attrs: step ...)
    /checkpoint_history (k, 3) rows [step, wall time (s), unix time]
    /snapshots/...      optional field snapshots, first axis = snapshot

Every flush writes data in place (fixed-shape datasets, appended block rows), updates
the attributes and closes the file, so the file on disk is complete after each flush.
"""
from __future__ import annotations

import json
import os
import platform
import socket
import subprocess
import time
from dataclasses import dataclass

import h5py
import numpy as np

from . import __version__


def provenance(scene, threads):
    """Attributes that make a file reproducible: versions, host, seed, git describe."""
    import numba
    import pyfftw
    import scipy
    versions = {"numpy": np.__version__, "scipy": scipy.__version__,
                "numba": numba.__version__, "pyfftw": pyfftw.__version__,
                "h5py": h5py.__version__, "hdf5": h5py.version.hdf5_version,
                "python": platform.python_version()}
    try:
        fftw = pyfftw.pyfftw._get_fftw_version() if hasattr(pyfftw.pyfftw, "_get_fftw_version") else None
    except Exception:  # pragma: no cover - optional introspection
        fftw = None
    if fftw:
        versions["fftw"] = fftw
    return {"scene": scene.text, "method": scene.run.method, "oddmem_version": __version__,
            "seed": scene.run.seed, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "git_describe": _git_describe(), "versions": json.dumps(versions),
            "host": socket.gethostname(), "threads": threads}


def _git_describe():
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--tags"], cwd=here,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


class RunWriter:
    """Owns one run file. Create with `create`, or reopen for `--resume` with `reopen`."""

    def __init__(self, path):
        self.path = str(path)

    @classmethod
    def create(cls, path, scene, qx, qy, area, sample_interval_time, threads):
        tmp = f"{path}.tmp-{os.getpid()}"
        ny, nx = len(qy), len(qx)
        with h5py.File(tmp, "w", libver="latest") as f:
            for k, v in provenance(scene, threads).items():
                f.attrs[k] = v
            sp = f.create_group("spectra")
            sp.create_dataset("qx", data=np.asarray(qx, float))
            sp.create_dataset("qy", data=np.asarray(qy, float))
            sp.create_dataset("ff", data=np.zeros((ny, nx)))
            sp.create_dataset("uu", data=np.zeros((ny, nx, 2, 2), complex))
            sp.attrs.update(n_samples=0, n_blocks=0, area=float(area),
                            sample_interval_time=float(sample_interval_time))
            bl = sp.create_group("blocks")
            bl.create_dataset("ff", shape=(0, ny, nx), maxshape=(None, ny, nx), dtype=float,
                              chunks=(1, ny, nx))
            bl.create_dataset("uu", shape=(0, ny, nx, 2, 2), maxshape=(None, ny, nx, 2, 2),
                              dtype=complex, chunks=(1, ny, nx, 2, 2))
            f.create_dataset("checkpoint_history", shape=(0, 3), maxshape=(None, 3), dtype=float)
        os.replace(tmp, path)  # a half-created file never carries the final name
        return cls(path)

    def flush(self, mean_ff, mean_uu, n_samples, new_blocks, checkpoint, wall_time):
        """Write the running means, append finished blocks, replace the checkpoint."""
        with h5py.File(self.path, "a", libver="latest") as f:
            sp = f["spectra"]
            sp["ff"][...] = mean_ff
            sp["uu"][...] = mean_uu
            bff, buu = sp["blocks/ff"], sp["blocks/uu"]
            for block_ff, block_uu in new_blocks:
                k = bff.shape[0]
                bff.resize(k + 1, axis=0)
                buu.resize(k + 1, axis=0)
                bff[k], buu[k] = block_ff, block_uu
            sp.attrs["n_samples"] = int(n_samples)
            sp.attrs["n_blocks"] = int(bff.shape[0])
            _write_checkpoint(f, checkpoint)
            hist = f["checkpoint_history"]
            hist.resize(hist.shape[0] + 1, axis=0)
            hist[-1] = (checkpoint["attrs"]["step"], wall_time, time.time())
            f.attrs["wall_seconds"] = float(wall_time)
            f.attrs["cpu_seconds"] = float(time.process_time())
            f.attrs["steps_done"] = int(checkpoint["attrs"]["step"])

    def append_snapshot(self, fields, step):
        with h5py.File(self.path, "a", libver="latest") as f:
            g = f.require_group("snapshots")
            if "step" not in g:
                g.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64)
                for name, arr in fields.items():
                    arr = np.asarray(arr)
                    g.create_dataset(name, shape=(0,) + arr.shape, maxshape=(None,) + arr.shape,
                                     dtype=arr.dtype, chunks=(1,) + arr.shape)
            k = g["step"].shape[0]
            for name, arr in list(fields.items()) + [("step", step)]:
                g[name].resize(k + 1, axis=0)
                g[name][k] = arr

    def read_checkpoint(self):
        with h5py.File(self.path, "r") as f:
            if "checkpoint" not in f:
                return None
            g = f["checkpoint"]
            arrays = {k: g[k][...] for k in g}
            attrs = {k: _attr(v) for k, v in g.attrs.items()}
            return {"arrays": arrays, "attrs": attrs}


def _attr(v):
    if isinstance(v, (bytes, np.bytes_)):
        v = v.decode()
    if isinstance(v, str) and v.startswith("json:"):
        return json.loads(v[5:])
    if isinstance(v, np.generic):
        return v.item()
    return v


def _write_checkpoint(f, checkpoint):
    g = f.require_group("checkpoint")
    for name, arr in checkpoint["arrays"].items():
        arr = np.asarray(arr)
        if name in g and g[name].shape == arr.shape and g[name].dtype == arr.dtype:
            g[name][...] = arr
        else:
            if name in g:
                del g[name]
            g.create_dataset(name, data=arr)
    for k, v in checkpoint["attrs"].items():
        g.attrs[k] = v if isinstance(v, (int, float, str, bool)) else "json:" + json.dumps(v)


@dataclass
class RunData:
    """A run file as `compare` sees it (either method)."""
    path: str
    attrs: dict
    qx: np.ndarray
    qy: np.ndarray
    ff: np.ndarray
    uu: np.ndarray
    blocks_ff: np.ndarray
    blocks_uu: np.ndarray
    n_samples: int
    area: float
    sample_interval_time: float

    @property
    def scene_text(self):
        return self.attrs["scene"]


def read_run(path) -> RunData:
    with h5py.File(path, "r") as f:
        sp = f["spectra"]
        return RunData(path=str(path), attrs={k: _attr(v) for k, v in f.attrs.items()},
                       qx=sp["qx"][...], qy=sp["qy"][...], ff=sp["ff"][...],
                       uu=sp["uu"][...], blocks_ff=sp["blocks/ff"][...],
                       blocks_uu=sp["blocks/uu"][...], n_samples=int(sp.attrs["n_samples"]),
                       area=float(sp.attrs["area"]),
                       sample_interval_time=float(sp.attrs["sample_interval_time"]))
