"""Provenance: what every run file records, and reproducibility: the same seed and
threads give identical files apart from times and host; streams are independent."""
import json

import h5py
import numpy as np
import pytest

from oddmem import rng, store
from oddmem.cli import main
from tests.test_faults import scene_text, write_scene


@pytest.fixture(autouse=True)
def private_wisdom_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ODDMEM_CACHE", str(tmp_path / "cache"))


def run_file(tmp_path, name, steps=300, extra_args=(), text=None):
    scene = tmp_path / f"{name}.toml"
    scene.write_text(text or scene_text(steps=steps, every=100))
    out = tmp_path / f"{name}.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet", *extra_args]) == 0
    return out


def test_file_records_scene_versions_seed_stream_host_threads_times_history(tmp_path):
    out = run_file(tmp_path, "a")
    with h5py.File(out) as f:
        a = f.attrs
        assert a["scene"] == (tmp_path / "a.toml").read_text()
        assert a["oddmem_version"] and a["host"] and a["git_describe"]
        versions = json.loads(a["versions"])
        for dep in ("numpy", "numba", "pyfftw", "fftw", "h5py", "hdf5", "scipy", "python"):
            assert versions[dep] and versions[dep] != "unknown", dep
        assert a["seed"] == 5 and a["stream"] == 0
        assert json.loads(a["rng"]) == rng.describe_stream(5, (0,))
        threads = json.loads(a["thread_counts"])
        assert threads["run_threads"] == threads["fftw_threads"] == 1
        assert threads["numba_threads"] >= 1
        assert a["wall_seconds"] > 0 and a["cpu_seconds"] > 0
        assert a["steps_done"] == 400 and a["status"] == "done"
        hist = f["checkpoint_history"]
        assert json.loads(hist.attrs["columns"]) == list(store.HISTORY_COLUMNS)
        assert list(hist[:, 0]) == [0, 100, 200, 300, 400]
        reasons = [store.REASONS[k] for k in ("start", "periodic", "periodic", "periodic",
                                               "end")]
        assert list(hist[:, -1]) == reasons
        assert np.all(np.diff(hist[:, 1]) >= 0)  # wall time grows


def dereferenced(f, v):
    """An attribute value with HDF5 object references replaced by the names of the
    objects they point to (the dimension-scale attributes DIMENSION_LIST and
    REFERENCE_LIST hold references, which are file addresses, not comparable values)."""
    if isinstance(v, h5py.Reference):
        return f[v].name
    if isinstance(v, np.ndarray) and v.dtype.kind in "OV":
        v = v.tolist()
    if isinstance(v, (list, tuple, np.void)):
        return [dereferenced(f, x) for x in v]
    return v


def walk(f):
    """{path: dataset or group} of the whole file."""
    items = {"/": f}
    f.visititems(lambda name, obj: items.__setitem__(name, obj))
    return items


def test_same_seed_and_threads_give_identical_files_apart_from_times_and_host(tmp_path):
    a, b = run_file(tmp_path, "a"), run_file(tmp_path, "b")
    with h5py.File(a) as fa, h5py.File(b) as fb:
        ia, ib = walk(fa), walk(fb)
        assert sorted(ia) == sorted(ib)
        for name, obj in ia.items():
            other = ib[name]
            keys = set(obj.attrs) - set(store.VOLATILE_ATTRS)
            assert keys == set(other.attrs) - set(store.VOLATILE_ATTRS), name
            for k in keys:
                x, y = dereferenced(fa, obj.attrs[k]), dereferenced(fb, other.attrs[k])
                assert (x == y) if isinstance(x, list) else np.array_equal(x, y), (name, k)
            if isinstance(obj, h5py.Dataset):
                x, y = obj[...], other[...]
                if name == "checkpoint_history":  # step and reason columns; rest are times
                    x, y = x[:, [0, -1]], y[:, [0, -1]]
                assert np.array_equal(x, y), name


def test_streams_of_one_seed_are_independent_children_of_a_seed_sequence():
    children = np.random.SeedSequence(11).spawn(3)
    for k, child in enumerate(children):
        mine = rng.stream(11, (k,)).standard_normal(4)
        theirs = np.random.Generator(np.random.SFC64(child)).standard_normal(4)
        assert np.array_equal(mine, theirs)
    draws = [rng.stream(11, (k,)).standard_normal(20000) for k in range(3)]
    assert abs(np.corrcoef(draws)[0, 1]) < 0.05


def test_different_streams_give_different_runs(tmp_path):
    a = run_file(tmp_path, "a")
    b = run_file(tmp_path, "b",
                 text=scene_text(steps=300, every=100, changes={"run.stream": 1}))
    with h5py.File(a) as fa, h5py.File(b) as fb:
        assert fb.attrs["stream"] == 1
        assert not np.array_equal(fa["spectra/ff"][...], fb["spectra/ff"][...])


def test_resume_records_the_event_and_accumulates_time(tmp_path):
    out = run_file(tmp_path, "a", extra_args=("--steps", "200"))
    with h5py.File(out) as f:
        wall, cpu = f.attrs["wall_seconds"], f.attrs["cpu_seconds"]
    scene = write_scene(tmp_path, steps=400, every=100, name="a.toml")
    assert main(["run", str(scene), "--out", str(out), "--quiet", "--resume"]) == 0
    with h5py.File(out) as f:
        events = json.loads(f.attrs["events"])
        assert [e["kind"] for e in events] == ["resume"]
        assert events[0]["step"] == 300 and events[0]["host"] == f.attrs["host"]
        assert f.attrs["wall_seconds"] > wall and f.attrs["cpu_seconds"] >= cpu
        assert store.REASONS["resume"] in f["checkpoint_history"][:, -1]
        assert f.attrs["steps_done"] == 500
