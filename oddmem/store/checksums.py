"""Integrity of a run file. Every commit stores in the root attribute `checksums` a sha256
per object of the file (each group's and dataset's attributes, each dataset's dtype,
shape and data; for chunked fletcher32 datasets the chunk table and each chunk's
fletcher32, which HDF5 checks on every read), found by walking the file, so objects added
later are covered without a list to keep. `verify_checksums` names the object that does
not match."""
from __future__ import annotations

import hashlib
import json
import warnings

import h5py
import numpy as np

from ..errors import RunFileDamaged
from .attrs import _attr

CHECKSUM_ATTR = "checksums"
# how `checksums` was computed (object_digest); a file with another scheme is not verified
CHECKSUM_SCHEME_ATTR, CHECKSUM_SCHEME = "checksum_scheme", "oddmem-sha256-1"


def _stable(value, f):
    """A value with object references (dimension scales) replaced by the names of the
    objects they point to: stable across processes, unlike the references' bytes."""
    if isinstance(value, h5py.Reference):
        return f[value].name if value else None
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_stable(v, f) for v in value]
    return _attr(value)


def _attr_bytes(value, f):
    arr = np.asarray(value)
    if arr.dtype.hasobject or arr.dtype.kind in "OUS":
        return f"obj|{arr.dtype.str}|{_stable(value, f)!r}".encode()
    return f"{arr.dtype.str}|{arr.shape}|".encode() + arr.tobytes()


def object_digest(obj):
    """sha256 of one object: its attributes (but `checksums`) and, for a dataset, its
    dtype, shape and data."""
    h = hashlib.sha256()
    for key in sorted(obj.attrs):
        if key != CHECKSUM_ATTR:
            h.update(key.encode() + b"=" + _attr_bytes(obj.attrs[key], obj.file) + b";")
    if isinstance(obj, h5py.Dataset):
        h.update(f"data|{obj.dtype.str}|{obj.shape}|".encode())
        _hash_data(h, obj)
    return h.hexdigest()


def _hash_data(h, dataset):
    """The dataset's data. Chunked datasets with fletcher32 (blocks, snapshots): the chunk
    table and each chunk's stored fletcher32, not its bytes (a commit then costs O(chunks),
    not O(file)); HDF5 checks each chunk against its fletcher32 on every read and
    verify_checksums reads them all. Other chunked datasets: each chunk's stored bytes."""
    if dataset.chunks is None:
        h.update(memoryview(np.ascontiguousarray(dataset[...])).cast("B"))
        return
    dsid = dataset.id
    trailer_only = dataset.fletcher32
    for i in range(dsid.get_num_chunks()):
        info = dsid.get_chunk_info(i)
        mask, raw = dsid.read_direct_chunk(info.chunk_offset)
        h.update(f"{info.chunk_offset}|{mask}|{len(raw)}|".encode())
        h.update(raw[-4:] if trailer_only and not mask else raw)


def file_digests(f):
    """{object name: sha256} for the root and every group and dataset of the file."""
    digests = {"/": object_digest(f)}
    f.visititems(lambda name, obj: digests.__setitem__(name, object_digest(obj)))
    return digests


def store_checksums(f):
    f.attrs[CHECKSUM_SCHEME_ATTR] = CHECKSUM_SCHEME
    f.attrs[CHECKSUM_ATTR] = json.dumps(file_digests(f), sort_keys=True)


def verify_checksums(f, path, warn=None):
    """Raise RunFileDamaged naming the first object whose data or attributes do not match
    the stored checksums (or that is missing or extra). A file without checksums (older
    oddmem) is accepted with a warning."""
    scheme = _attr(f.attrs.get(CHECKSUM_SCHEME_ATTR, ""))
    if CHECKSUM_ATTR not in f.attrs or scheme != CHECKSUM_SCHEME:
        why = ("no checksums" if CHECKSUM_ATTR not in f.attrs
               else f"checksums of scheme {scheme or 'none'!r}")
        message = f"oddmem: {path}: {why} (another oddmem version); not verified"
        warn(message) if warn else warnings.warn(message, stacklevel=3)
        return
    stored = json.loads(_attr(f.attrs[CHECKSUM_ATTR]))
    try:
        actual = file_digests(f)
    except Exception as err:  # an unreadable dataset (truncated chunk)
        raise RunFileDamaged(f"{path}: unreadable data ({err})") from None
    checked = []
    f.visititems(lambda name, obj: checked.append(name) if isinstance(obj, h5py.Dataset)
                 and obj.fletcher32 else None)
    for name in checked:
        dataset = f[name]
        try:
            for chunk in dataset.iter_chunks() if dataset.size else ():
                dataset[chunk]  # noqa: B018 - each chunk against its fletcher32
        except Exception:
            raise RunFileDamaged(f"{path}: {name}: checksum mismatch (fletcher32 of a "
                                 "chunk; the file was changed or damaged)") from None
    for name in sorted(set(stored) | set(actual)):
        if stored.get(name) != actual.get(name):
            what = ("missing" if name not in actual else
                    "not in the checksums" if name not in stored else "checksum mismatch")
            raise RunFileDamaged(f"{path}: {name}: {what} (the file was changed or damaged)")
