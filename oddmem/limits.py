"""The pre-run checks every method shares: its dt limit, warning and accuracy note (each
method's own, through its `oddmem.methods.Method` hooks: spectral.limits, mesh.limits;
docs/validation/dt_warning.md), and the memory check before anything is allocated.
"""
from __future__ import annotations

import os
import resource

from .errors import SceneError
from .methods import method_of


def dt_limit(scene):
    """Estimated dt stability limit of the scene's method (None: none known)."""
    return method_of(scene).dt_limit(scene)


def accuracy_note(scene):
    """One-line note if the scene's dt biases its statistics (the method's), else None."""
    return method_of(scene).accuracy_note(scene)


def dt_warning(scene):
    """One-line prediction of a blow-up before the run, else None: what the runs of the
    calibration matrix (docs/validation/dt_warning.md, benchmarks/dt_warning_matrix.py)
    did at such a scene (the method's `dt_warning`)."""
    return method_of(scene).dt_warning(scene)


def run_time(scene):
    r = scene.run
    return (r.equilibrate + r.steps) * r.dt


# --- memory ------------------------------------------------------------------------------
SPECTRA_BYTES_PER_MODE = 8 + 4 * 16   # ff (float64) + uu (2 x 2 complex128), one q


def driver_spectra_bytes(accumulator_modes, full_modes):
    """Bytes the driver holds for spectra (oddmem.driver): the total and block
    accumulators and the running sum of a flush, in the solver's layout
    (`accumulator_modes` q's), plus the flushed mean and one finished block in the store's
    full (ny, nx) layout. Blocks buffered between commits add one full set each."""
    return (3 * accumulator_modes + 2 * full_modes) * SPECTRA_BYTES_PER_MODE


def _meminfo_available():
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return None


def _cgroup_available():
    """Room left under a cgroup v2 memory limit (containers, batch jobs), or None."""
    try:
        with open("/sys/fs/cgroup/memory.max") as fh:
            limit = fh.read().strip()
        if limit == "max":
            return None
        with open("/sys/fs/cgroup/memory.current") as fh:
            return int(limit) - int(fh.read().strip())
    except (OSError, ValueError):
        return None


def _rlimit_available():
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    return None if soft == resource.RLIM_INFINITY else soft


def available_memory():
    """Bytes this process may still allocate: the smallest of the kernel's MemAvailable,
    the room under a cgroup memory limit and the address-space limit (ulimit -v); None
    if none is known."""
    known = [b for b in (_meminfo_available(), _cgroup_available(), _rlimit_available())
             if b is not None]
    return min(known) if known else None


def _bytes_text(b):
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= size:
            return f"{b / size:.3g} {unit}"
    return f"{b / 1e3:.3g} kB"


def check_memory(scene, estimate, available=None):
    """SceneError naming [domain] n (exit 2, before anything is allocated or written)
    when `estimate` bytes (the solver module's memory_estimate) exceed what is available."""
    available = available_memory() if available is None else available
    if available is None or estimate <= available:
        return
    raise SceneError("[domain] n", f"{list(scene.domain.n)} needs about "
                     f"{_bytes_text(estimate)} for the {scene.run.method} solver "
                     f"(estimate), more than the {_bytes_text(available)} of memory "
                     "available; use a smaller grid")
