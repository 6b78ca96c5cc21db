"""Provenance of a run file: the root attributes that make it reproducible (scene,
versions, seed and stream, host, threads, git describe) and which of them differ between
two otherwise identical runs."""
from __future__ import annotations

import json
import os
import platform
import socket
import subprocess
import time

import h5py
import numba
import numpy as np
import pyfftw
import scipy

from ..version import __version__
from ..rng import describe_stream

# Attributes that differ between two otherwise identical runs (same seed and threads);
# `checksums` covers the others and the history's clock columns.
VOLATILE_ATTRS = ("created", "updated", "host", "wall_seconds", "cpu_seconds",
                  "git_describe", "checksums")
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMBA_NUM_THREADS")


def dependency_versions():
    """Versions of everything that can change a run's numbers."""
    versions = {"numpy": np.__version__, "scipy": scipy.__version__,
                "numba": numba.__version__, "pyfftw": pyfftw.__version__,
                "fftw": getattr(pyfftw, "fftw_version", "unknown"),
                "h5py": h5py.__version__, "hdf5": h5py.version.hdf5_version,
                "python": platform.python_version()}
    return versions


def thread_counts(threads):
    """Thread settings in force: the scene's, numba's, FFTW's and the BLAS environment."""
    counts = {"run_threads": int(threads), "fftw_threads": int(threads),
              "numba_threads": int(numba.get_num_threads()),
              "numba_max_threads": int(numba.config.NUMBA_NUM_THREADS),
              "cpu_count": os.cpu_count()}
    counts.update({k.lower(): os.environ[k] for k in THREAD_ENV if k in os.environ})
    return counts


def provenance(scene, threads):
    """Attributes that make a file reproducible: scene, versions, seed/stream, host,
    threads, git describe."""
    r = scene.run
    return {"scene": scene.text, "method": r.method, "oddmem_version": __version__,
            "seed": r.seed, "stream": r.stream,
            "rng": json.dumps(describe_stream(r.seed, (r.stream,))),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "git_describe": _git_describe(), "versions": json.dumps(dependency_versions()),
            "host": socket.gethostname(), "platform": platform.platform(),
            "threads": int(threads), "thread_counts": json.dumps(thread_counts(threads)),
            "status": "created", "steps_done": 0, "wall_seconds": 0.0, "cpu_seconds": 0.0}


def _git_describe():
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--tags"], cwd=here,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"
