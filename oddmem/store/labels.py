"""Units, descriptions and HDF5 dimension scales of the datasets of /spectra (netCDF-4
readers such as h5netcdf and xarray then see ff(qy, qx), blocks ff(block, qy, qx))."""
from __future__ import annotations

import numpy as np

from .attrs import _attr

# name -> (units, description) of the datasets of /spectra (lengths in the scene's
# units: lattice spacing 1 for the mesh, the grid's length unit for spectral)
SPECTRA_LABELS = {
    "qx": ("1/length", "wavevector x component, numpy fftfreq order"),
    "qy": ("1/length", "wavevector y component, numpy fftfreq order"),
    "i": ("1", "in-plane component index of u (0 = x, 1 = y)"),
    "j": ("1", "in-plane component index of u (0 = x, 1 = y)"),
    "ff": ("length^2", "<|f_q|^2> per co-dimension, f_q = (1/N) sum_r f(r) e^{-i q.r}, "
           "mean over all samples"),
    "uu": ("length^2", "<u_i(q) u_j(q)^*>, mean over all samples"),
    "blocks/ff": ("length^2", "<|f_q|^2> per block of [run] block_samples samples"),
    "blocks/uu": ("length^2", "<u_i(q) u_j(q)^*> per block of [run] block_samples samples"),
    "blocks/pressure": ("energy/length^2", "mean pressure -tr<sigma>/2 per block of [run] "
                        "block_samples samples"),
    "blocks/block": ("1", "block index (0 = the first block of production samples)"),
}
# every axis of every dataset of /spectra and /spectra/blocks has a dimension scale
# (netCDF-4 readers such as h5netcdf refuse a variable with an unlabelled axis)
SPECTRA_DIMS = {"ff": ("qy", "qx"), "uu": ("qy", "qx", "i", "j"),
                "blocks/ff": ("blocks/block", "qy", "qx"),
                "blocks/uu": ("blocks/block", "qy", "qx", "i", "j"),
                "blocks/pressure": ("blocks/block",)}
SPECTRA_SCALES = ("qx", "qy", "i", "j", "blocks/block")


def _block_index_dataset(sp):
    """/spectra/blocks/block: the block axis's dimension scale, 0 .. n_blocks - 1 (grown
    with the blocks at each commit, `_append_block_indices`)."""
    n = sp["blocks/ff"].shape[0]
    return sp.create_dataset("blocks/block", data=np.arange(n, dtype=np.int64),
                             maxshape=(None,), chunks=(256,))


def label_spectra(sp):
    """Units, descriptions and HDF5 dimension scales of the groups /spectra and
    /spectra/blocks; writes only what is missing (a commit calls it: a file written
    before the block scale existed, or whose block pressures a resume added, gets
    them)."""
    if "blocks/block" not in sp:
        _block_index_dataset(sp)
    for name, (units, description) in SPECTRA_LABELS.items():
        if name in sp and _attr(sp[name].attrs.get("units")) != units:
            sp[name].attrs.update(units=units, description=description)
    for name in SPECTRA_SCALES:
        if not sp[name].is_scale:
            sp[name].make_scale(name.rpartition("/")[2])
    for name, dims in SPECTRA_DIMS.items():
        for axis, scale in enumerate(dims if name in sp else ()):
            if sp[scale] not in sp[name].dims[axis].values():
                sp[name].dims[axis].attach_scale(sp[scale])


def _append_block_indices(sp):
    """Grow /spectra/blocks/block to the stored blocks (0 .. n_blocks - 1)."""
    d, n = sp["blocks/block"], sp["blocks/ff"].shape[0]
    if d.shape[0] < n:
        k = d.shape[0]
        d.resize(n, axis=0)
        d[k:] = np.arange(k, n)
