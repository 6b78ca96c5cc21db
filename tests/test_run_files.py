"""Run-file integrity: each test checks one promise of DESIGN 4.2 / 6.

1 export never writes to its input, frames are geometry with physical time (mesh and
  spectral); 2 a resume under another scene is refused naming the keys; 3 checksums of
  every object, verified on resume and read, `.prev` recovery; 4 no Python-serialised
  FFTW wisdom; 5 files readable by HDF5 1.10+; 6 unwritable --out; 7 seeds >= 2**64;
  8 file-size limit or full disk during a commit: exit 4, last commit kept, no temporary
  file; 9 runs without samples.

Most checks run `python -m oddmem.cli` in a subprocess and assert the exit code, a
fragment of the one-line message and the directory listing.
"""
import json
import os
import pickle
import re
import resource
import shutil
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest

from oddmem import driver, store
from oddmem.solvers import build as make_solver
from oddmem.scene import Scene, load_scene

from .scenes import BASE
from .scenes import MESH as BASE_MESH

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SPECTRAL = BASE.replace({
    "model.lam": 20.0, "model.mu": 20.0, "noise.kT": 1.0, "run.dt": 0.002,
    "run.steps": 40, "run.sample_every": 5, "run.block_samples": 2,
    "spectral.planner": "estimate"})

MESH = BASE_MESH.replace({
    "noise.kT": 0.1, "run.steps": 40, "run.sample_every": 5, "run.block_samples": 2,
    "run.snapshot_every": 10, "run.seed": 3})


def spectral(tmp_path, name="s.toml", kappa=1.0, n=8, steps=40, sample_every=5, every=0,
             snap=0, planner="estimate"):
    path = tmp_path / name
    path.write_text(SPECTRAL.replace({
        "model.kappa": kappa, "domain.n": [n, n], "run.steps": steps,
        "run.sample_every": sample_every, "run.checkpoint_steps": every,
        "run.snapshot_every": snap, "spectral.planner": planner}).to_toml())
    return path


@pytest.fixture(autouse=True)
def private_wisdom_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ODDMEM_CACHE", str(tmp_path / "cache"))


def oddmem(*args, cwd=None, preexec_fn=None):
    """`python -m oddmem.cli ARGS` in a subprocess: (exit code, stderr)."""
    env = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""),
               NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "oddmem.cli", *map(str, args)], cwd=cwd,
                       env=env, capture_output=True, text=True, preexec_fn=preexec_fn,
                       timeout=300)
    return p.returncode, p.stderr


def one_line(err):
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("oddmem: "), err
    return lines[0]


def listing(folder):
    return sorted(os.listdir(folder))


def interrupted_run(scene_path, out):
    """A run stopped at its first check (status 'interrupted'; .prev = the start commit),
    in this process."""
    scene = load_scene(scene_path)
    with pytest.raises(driver.Interrupted):
        driver.run(make_solver(scene), scene, str(out), progress=False,
                   log=lambda *a, **k: None, should_stop=lambda: True)
    assert os.path.exists(store.prev_name(out))


def flip_byte(path, dataset, index=3):
    """Flip one bit of the stored data of `dataset` (its first chunk if chunked)."""
    with h5py.File(path, "r") as f:
        dsid = f[dataset].id
        offset = dsid.get_offset() if f[dataset].chunks is None else (
            dsid.get_chunk_info(0).byte_offset)
    with open(path, "r+b") as fh:
        fh.seek(offset + index)
        byte = fh.read(1)
        fh.seek(offset + index)
        fh.write(bytes([byte[0] ^ 0x01]))


# --- 1 export ----------------------------------------------------------------------------
def test_export_never_writes_its_input_and_frames_are_geometry(tmp_path):
    scene = tmp_path / "m.toml"
    scene.write_text(MESH.to_toml())
    run = tmp_path / "m.h5"
    assert oddmem("run", scene, "--out", run, "--quiet")[0] == 0
    before = run.read_bytes()
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    (tmp_path / "link.pvd").symlink_to(run)
    (tmp_path / "trap-000002.vtu").symlink_to(run)  # a frame name that is the run file
    for target in (run, tmp_path / "link.pvd", tmp_path / "trap.pvd"):
        code, err = oddmem("export", run, target, cwd=elsewhere)
        assert code == 2 and "would overwrite the run file" in one_line(err), err
    code, err = oddmem("export", run, tmp_path / "m.xdmf", cwd=elsewhere)
    assert code == 2 and "unknown suffix" in one_line(err)
    out = tmp_path / "frames" / "sheet.pvd"
    out.parent.mkdir()
    code, err = oddmem("export", run, out, cwd=elsewhere)
    assert code == 0, err
    assert run.read_bytes() == before and listing(elsewhere) == []
    assert listing(out.parent) == sorted(["sheet.pvd"] + [f"sheet-{i:06d}.vtu" for i in range(4)])
    assert oddmem("export", run, out, cwd=elsewhere)[0] == 2  # exists: needs --force
    import meshio
    with h5py.File(run) as f:
        positions, steps = f["snapshots/positions"][...], f["snapshots/step"][...]
    times = [float(t) for t in re.findall(r'timestep="([^"]+)"', out.read_text())]
    assert np.allclose(times, steps * 0.01) and len(set(times)) == 4
    for i in range(4):
        mesh = meshio.read(out.parent / f"sheet-{i:06d}.vtu")
        assert np.array_equal(mesh.points, positions[i])  # z is a coordinate
        assert np.array_equal(mesh.point_data["z"], positions[i][:, 2])
        assert 0 < len(mesh.cells_dict["triangle"]) < 2 * 64  # seam faces left out
    assert not (positions[0] == positions[-1]).all()


def test_export_of_spectral_snapshots_is_the_grid_surface(tmp_path):
    import meshio
    scene = spectral(tmp_path, snap=10)
    run = tmp_path / "s.h5"
    assert oddmem("run", scene, "--out", run, "--quiet")[0] == 0
    code, err = oddmem("export", run, tmp_path / "s.pvd", cwd=tmp_path)
    assert code == 0, err
    with h5py.File(run) as f:
        u, fz = f["snapshots/u"][...], f["snapshots/f"][...]
    assert len(u) == 4
    mesh = meshio.read(tmp_path / "s-000003.vtu")
    x, y = np.meshgrid(np.arange(8.0), np.arange(8.0))
    assert np.array_equal(mesh.points, np.stack([x.ravel(), y.ravel(), fz[3, 0].ravel()], 1))
    assert np.array_equal(mesh.point_data["u"][:, :2], u[3].reshape(2, -1).T)
    assert mesh.cells_dict["quad"].shape == (49, 4)


# --- 2 resume under another scene --------------------------------------------------------
def test_resume_under_another_scene_is_refused_naming_the_keys(tmp_path):
    a = spectral(tmp_path, "a.toml", steps=400)
    out = tmp_path / "A.h5"
    interrupted_run(a, out)
    before, files = out.read_bytes(), listing(tmp_path)
    cases = [(spectral(tmp_path, "kappa.toml", kappa=0.5, steps=400), "[model] kappa 1.0 -> 0.5"),
             (spectral(tmp_path, "n.toml", n=12, steps=400), "[domain] n (8, 8) -> (12, 12)"),
             (tmp_path / "dt.toml", "[run] dt 0.002 -> 0.001"),
             (tmp_path / "mesh.toml", "[run] method 'spectral' -> 'mesh'")]
    a_scene = Scene.from_toml(a.read_text())
    cases[2][0].write_text(a_scene.replace({"run.dt": 0.001}).to_toml())
    cases[3][0].write_text(MESH.replace({"run.steps": 400}).to_toml())
    files += ["kappa.toml", "n.toml", "dt.toml", "mesh.toml"]
    for scene, fragment in cases:
        code, err = oddmem("run", scene, "--out", out, "--resume", "--quiet")
        assert code == 2 and "--resume with another scene" in one_line(err), err
        assert fragment in err, err
        assert out.read_bytes() == before and listing(tmp_path) == sorted(files)
    # keys that cannot change the physics: steps, threads and checkpointing
    same = tmp_path / "b.toml"
    same.write_text(a_scene.replace({"run.steps": 600, "run.check_every": 20,
                                     "run.threads": 2,
                                     "run.checkpoint_seconds": 60.0}).to_toml())
    code, err = oddmem("run", same, "--out", out, "--resume", "--quiet")
    assert code == 0, err
    with h5py.File(out) as f:
        assert f.attrs["status"] == "done" and f.attrs["steps_done"] == 600


# a finished point's scene with every optional section present, and a new value for each
# scene key (on the scenes of `finished_scene` where FINISHED cannot take it)
FINISHED = BASE.replace({"barostat": {"target": 0.0, "tau": 10.0}, "spectral": {},
                         "acceleration": {"reference": "bare", "max_factor": 4.0},
                         "run.equilibrate": 16})
PHYSICS_CHANGES = {
    "model.lam": 1.5, "model.mu": 1.2, "model.kappa": 0.5, "model.K_odd": 0.3,
    "model.A_odd": 0.3, "model.codim": 2, "model.sigma0": 0.1,
    "noise.kT": 0.2, "noise.D": 2.0, "noise.D_f": 2.0, "noise.L": 2.0, "noise.L_f": 2.0,
    "domain.n": [8, 12], "domain.spacing": 0.5, "domain.length": [9.0, 9.0],
    "run.method": "mesh", "run.dt": 0.01, "run.equilibrate": 20, "run.sample_every": 4,
    "run.block_samples": 5, "run.seed": 6, "run.stream": 1, "run.initial": "harmonic",
    "run.snapshot_every": 10,
    "barostat.target": 0.1, "barostat.tau": 5.0,
    "spectral.dealias": "3/2", "spectral.nonlinear": False, "spectral.order": 1,
    "spectral.slaved_phonons": False, "spectral.planner": "measure",
    "acceleration.max_factor": 8.0, "acceleration.inplane": False,
    "acceleration.flexural": False, "acceleration.reference": "measured",
    "mesh.C2": 0.2, "mesh.force": "paper", "mesh.integrator": "euler",
    "mesh.inplane": "exponential"}
# the tables whose presence changes the ensemble or the dynamics
SECTION_CHANGES = {"barostat": None, "acceleration": None}
RERUN_CHANGES = {"run.steps": 100, "run.threads": 2, "run.checkpoint_seconds": 60.0,
                 "run.checkpoint_steps": 50, "run.check_every": 20}


def finished_scene(key):
    """FINISHED, or the scene that can hold the key's new value: a mesh for the [mesh]
    keys, no barostat for [spectral] nonlinear = false (a barostat needs it)."""
    if key.startswith("mesh."):
        return BASE_MESH.replace({"mesh": {}})
    if key == "spectral.nonlinear":
        return FINISHED.replace({"barostat": None})
    return FINISHED


def finished_point(tmp_path, scene, changes):
    """A sweep point whose file holds `scene` finished (status done, every step), with
    the point's scene `scene` changed by `changes`."""
    from types import SimpleNamespace
    path = tmp_path / "point.h5"
    with h5py.File(path, "w") as f:
        f.attrs.update({"status": "done", "scene": scene.to_toml(),
                        "steps_done": scene.run.equilibrate + scene.run.steps})
    return SimpleNamespace(path=str(path), scene=scene.replace(changes))


def test_the_tables_name_every_scene_key():
    from oddmem.scene import SCHEMA
    keys = {f"{section}.{key}" for section, table in SCHEMA.items() for key in table}
    assert set(PHYSICS_CHANGES) | set(RERUN_CHANGES) == keys
    assert {k.split(".")[1] for k in RERUN_CHANGES} == store.RERUN_MAY_CHANGE


@pytest.mark.parametrize("key", sorted(PHYSICS_CHANGES) + sorted(SECTION_CHANGES))
def test_a_finished_sweep_point_under_a_changed_physics_key_is_refused(tmp_path, key):
    """The sweep (sweep.point_state) and a resume (store.scene_differences) refuse a file
    of another scene; catches a key dropped from their comparison (a finished point kept
    silently after the base's kappa changed)."""
    from oddmem import sweep
    scene = finished_scene(key)
    value = PHYSICS_CHANGES.get(key, SECTION_CHANGES.get(key))
    point = finished_point(tmp_path, scene, {key: value})
    assert sweep.point_state(point)[0] == "mismatch"
    section, _, name = key.partition(".")
    assert any(d.startswith(f"[{section}]" + (f" {name}" if name else ""))
               for d in store.scene_differences(scene.to_toml(), point.scene))


@pytest.mark.parametrize("key", sorted(RERUN_CHANGES))
def test_a_finished_sweep_point_is_kept_under_a_rerun_key(tmp_path, key):
    """store.RERUN_MAY_CHANGE, the one list of keys a rerun may change: the finished
    point is kept (steps shrunk: a run never goes back), and grown steps resume it."""
    from oddmem import sweep
    point = finished_point(tmp_path, FINISHED, {key: RERUN_CHANGES[key]})
    assert sweep.point_state(point)[0] == "skip"
    assert store.scene_differences(FINISHED.to_toml(), point.scene) == []
    if key == "run.steps":
        grown = finished_point(tmp_path, FINISHED, {key: 400})
        assert sweep.point_state(grown)[0] == "resume"


# --- 3 checksums -------------------------------------------------------------------------
def test_every_object_is_checksummed_and_a_flipped_byte_is_named(tmp_path):
    scene = spectral(tmp_path, steps=400, sample_every=1, snap=1)
    out = tmp_path / "a.h5"
    interrupted_run(scene, out)
    with h5py.File(out) as f:
        names = {"/"}
        f.visit(names.add)
        assert set(json.loads(f.attrs["checksums"])) == names
        assert {"spectra/qx", "spectra/blocks/uu", "checkpoint/u"} <= names
    # a dataset added later (as /acceleration/a_f will be) is covered without a list
    writer = store.RunWriter(str(out))
    with writer._commit() as f:
        f["acceleration/a_f"] = np.ones((8, 8))
    store.read_run(out)
    for name in ("acceleration/a_f", "spectra/blocks/uu", "snapshots/u"):
        damaged = tmp_path / "damaged.h5"
        shutil.copyfile(out, damaged)
        flip_byte(damaged, name)
        with pytest.raises(store.RunFileDamaged, match=f"{name}: checksum mismatch"):
            store.read_run(damaged)
    shutil.copyfile(out, tmp_path / "copy.h5")
    flip_byte(tmp_path / "copy.h5", "spectra/qx")
    with pytest.raises(store.RunFileDamaged, match="spectra/qx: checksum mismatch"):
        store.read_run(tmp_path / "copy.h5")
    # the current commit damaged: resume falls back to .prev, with a message
    flip_byte(out, "spectra/qx")
    code, err = oddmem("run", scene, "--out", out, "--resume", "--quiet")
    assert code == 0 and "spectra/qx" in err and "previous commit" in err, err
    store.read_run(out)
    # the same damage without a previous commit: exit 2 naming the dataset
    flip_byte(tmp_path / "copy.h5", "spectra/qy")  # two damaged datasets: the first named
    os.replace(tmp_path / "copy.h5", tmp_path / "b.h5")
    code, err = oddmem("run", scene, "--out", tmp_path / "b.h5", "--resume", "--quiet")
    assert code == 2 and "spectra/qx: checksum mismatch" in one_line(err)
    assert not [p for p in listing(tmp_path) if ".tmp-" in p]


def test_checksums_of_dimension_scales_are_stable(tmp_path):
    """Attributes holding object references (h5py dimension scales) are digested by the
    names they point to, not by the references' in-memory bytes."""
    with store.new_memory_file() as f:
        f["q"], f["ff"] = np.arange(4.0), np.zeros(4)
        f["q"].make_scale("q")
        f["ff"].dims[0].attach_scale(f["q"])
        store.store_checksums(f)
        image = store.file_image(f)
    path = tmp_path / "dims.h5"
    path.write_bytes(image)
    with h5py.File(path) as f:
        store.verify_checksums(f, path)


# --- 4 no code execution from FFTW wisdom ------------------------------------------------
class Payload:
    """Unpickling this creates a marker file (what a hostile run file could do)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_no_python_serialisation_anywhere_in_the_package():
    """(numba's own cache files in __pycache__ are not the package's code.)"""
    hits = subprocess.run(["grep", "-rn", "--include=*.py", "pickle", "oddmem", "spectral",
                           "mesh", "compare"], cwd=REPO, capture_output=True, text=True)
    assert hits.returncode == 1 and hits.stdout == ""  # 1: grep found nothing


def test_wisdom_round_trips_as_bytes_and_old_serialised_wisdom_is_never_loaded(
        tmp_path, monkeypatch):
    from spectral import fft
    wisdom = (b"(fftw-3.3.10 fftw_wisdom #x1)\n", b"", b"(fftwl)\n")
    assert fft.decode_wisdom(fft.wisdom_to_array(wisdom).tobytes()) == wisdom
    marker = tmp_path / "executed"
    evil = np.frombuffer(pickle.dumps(Payload(marker)), np.uint8)
    with pytest.warns(UserWarning, match="ignored"):
        fft.import_wisdom_array(evil)
    cache = tmp_path / "cache"
    cache.mkdir()
    for name in ("fftw_wisdom.pkl", "fftw_wisdom.bin"):
        (cache / name).write_bytes(evil.tobytes())
    with pytest.warns(UserWarning, match="ignored"):
        fft.load_cached_wisdom()
    assert not marker.exists()
    shutil.rmtree(cache)
    # a run file whose checkpoint holds it (checksums made valid, as an author would)
    scene = spectral(tmp_path, steps=400, planner="measure")
    out = tmp_path / "w.h5"
    interrupted_run(scene, out)
    with h5py.File(out, "a") as f:
        g = f["checkpoint"]
        del g["fftw_wisdom"]
        g["fftw_wisdom"] = evil
        arrays = {k: g[k][...] for k in g}
        attrs = {k: store._attr(v) for k, v in g.attrs.items() if k != "sha256"}
        g.attrs["sha256"] = store.checkpoint_digest(arrays, attrs)
        store.store_checksums(f)
    code, err = oddmem("run", scene, "--out", out, "--resume", "--quiet")
    assert code == 0 and "FFTW wisdom" in err and "ignored" in err, err
    assert not marker.exists()
    with h5py.File(out) as f:
        assert fft.decode_wisdom(f["checkpoint/fftw_wisdom"][...].tobytes())


# --- 5 readable by HDF5 1.10+ ------------------------------------------------------------
# newest message versions HDF5 1.10 reads (H5Opkg.h of 1.10): datatype 3, layout 4,
# attribute 3, dataspace 2, fill value 3, filter pipeline 2; object header 2, superblock 3
LIMITS_110 = {0x03: 3, 0x08: 4, 0x0C: 3, 0x01: 2, 0x05: 3, 0x0B: 2}


def header_messages(raw, addr):
    """(type, data) of every message of the object header at `addr` (v1 or v2)."""
    out = []
    if raw[addr:addr + 4] == b"OHDR":
        assert raw[addr + 4] == 2
        flags, pos = raw[addr + 5], addr + 6
        pos += 16 if flags & 0x20 else 0
        pos += 4 if flags & 0x10 else 0
        width = 1 << (flags & 0x03)
        size = int.from_bytes(raw[pos:pos + width], "little")
        pos += width
        blocks, version = [(pos, pos + size)], 2
    else:
        version = raw[addr]
        assert version == 1, version
        size = int.from_bytes(raw[addr + 8:addr + 12], "little")
        blocks = [(addr + 16, addr + 16 + size)]
    while blocks:
        start, end = blocks.pop()
        pos = start
        while pos < end:
            if version == 2:
                if end - pos < 4:
                    break
                kind = raw[pos]
                size = int.from_bytes(raw[pos + 1:pos + 3], "little")
                pos += 4 + (2 if flags & 0x04 else 0)
            else:
                kind = int.from_bytes(raw[pos:pos + 2], "little")
                size = int.from_bytes(raw[pos + 2:pos + 4], "little")
                pos += 8
            data = raw[pos:pos + size]
            pos += size
            if kind == 0x10:  # continuation: (offset, length) of the next block
                off = int.from_bytes(data[:8], "little")
                length = int.from_bytes(data[8:16], "little")
                if version == 2:
                    assert raw[off:off + 4] == b"OCHK"
                    blocks.append((off + 4, off + length - 4))
                else:
                    blocks.append((off, off + length))
            elif kind:
                out.append((kind, bytes(data)))
    return out


def message_version(kind, data):
    return data[0] >> 4 if kind == 0x03 else data[0]


def format_versions(path):
    """{'superblock', 'header', message type: newest version} over every object."""
    raw = open(path, "rb").read()
    found = {}
    with h5py.File(path, "r") as f:
        found["superblock"] = f.id.get_create_plist().get_version()[0]
        objects = [f]
        f.visititems(lambda name, obj: objects.append(obj))
        for obj in objects:
            info = h5py.h5o.get_info(obj.id)
            found["header"] = max(found.get("header", 0), info.hdr.version)
            for kind, data in header_messages(raw, info.addr):
                if kind in LIMITS_110:
                    found[kind] = max(found.get(kind, 0), message_version(kind, data))
                if kind == 0x0C and data[0] == 3:  # the attribute's own datatype
                    name_size = int.from_bytes(data[2:4], "little")
                    dt = data[9 + name_size]
                    found[0x03] = max(found.get(0x03, 0), dt >> 4)
    return found


def readable_by_110(found):
    return (found["superblock"] <= 3 and found["header"] <= 2
            and all(found.get(k, 0) <= v for k, v in LIMITS_110.items()))


def test_run_files_use_the_hdf5_110_format(tmp_path):
    assert store.LIBVER == ("v110", "v110")
    with store.new_memory_file() as f:
        v110 = h5py.h5f.LIBVER_V110
        assert f.id.get_access_plist().get_libver_bounds() == (v110, v110)
    scene = spectral(tmp_path, steps=400, snap=10)
    out = tmp_path / "a.h5"
    interrupted_run(scene, out)  # create, start and interrupt commits, snapshots
    found = format_versions(out)
    assert found[0x03] >= 1 and found[0x08] >= 3  # datatypes and layouts were seen
    assert readable_by_110(found), found
    # the check can fail: HDF5 2.0's "latest" format is not readable by 1.10
    with h5py.File(tmp_path / "latest.h5", "w", libver="latest") as f:
        f["c"] = np.zeros((2, 2), complex)
        f.create_dataset("b", shape=(0, 2), maxshape=(None, 2), dtype=complex,
                          chunks=(1, 2))
    if h5py.version.hdf5_version_tuple >= (1, 12):
        assert not readable_by_110(format_versions(tmp_path / "latest.h5"))


@pytest.mark.slow
@pytest.mark.timeout(900)  # pip may take its own 300 s
def test_an_older_hdf5_reads_the_run_file(tmp_path):
    """h5py 3.11 (HDF5 1.14.2, as ParaView and MATLAB ship) reads every dataset."""
    target = tmp_path / "old"
    got = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                          "--only-binary=:all:", "--target", str(target), "h5py==3.11.*"],
                         capture_output=True, text=True, timeout=300)
    if got.returncode:
        pytest.skip(f"h5py 3.11 wheel not available: {got.stderr.strip()[-200:]}")
    scene = spectral(tmp_path, steps=40, snap=10)
    out = tmp_path / "a.h5"
    assert oddmem("run", scene, "--out", out, "--quiet")[0] == 0
    code = ("import h5py, sys; f = h5py.File(sys.argv[1], 'r'); names = [];"
            "f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) "
            "else None); [f[n][...] for n in names];"
            "print(h5py.version.hdf5_version, len(names), *sorted(names))")
    read = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True,
                          text=True, env=dict(os.environ, PYTHONPATH=str(target)))
    assert read.returncode == 0, read.stderr
    assert read.stdout.startswith("1.14") and "spectra/uu" in read.stdout
    assert "snapshots/u" in read.stdout and "spectra/blocks/uu" in read.stdout


# --- 6 unwritable --out ------------------------------------------------------------------
def read_only_folder(tmp_path):
    """A folder on a read-only file system: a private read-only tmpfs mount (needs
    unshare), else /sys (refuses new files even for root), else None."""
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "true"], capture_output=True) \
        if shutil.which("unshare") else None
    if probe is not None and probe.returncode == 0:
        return "unshare"
    try:
        os.close(os.open("/sys/oddmem-probe", os.O_WRONLY | os.O_CREAT | os.O_EXCL))
        os.remove("/sys/oddmem-probe")
    except OSError:
        return "/sys"
    return None


def test_unwritable_out_is_exit_2_with_nothing_left(tmp_path):
    scene = spectral(tmp_path)
    (tmp_path / "dir").mkdir()
    before = listing(tmp_path)
    for out, extra, fragment in [(tmp_path / "missing" / "a.h5", (), "does not exist"),
                                 (tmp_path / "dir", (), "is a directory"),
                                 (tmp_path / "dir", ("--force",), "is a directory")]:
        code, err = oddmem("run", scene, "--out", out, "--quiet", *extra)
        assert code == 2 and fragment in one_line(err) and "--out" in err
        assert listing(tmp_path) == before and listing(tmp_path / "dir") == []
    kind = read_only_folder(tmp_path)
    if kind is None:
        pytest.skip("no read-only file system to test with")
    ro = tmp_path / "ro"
    ro.mkdir()
    if kind == "/sys":
        code, err = oddmem("run", scene, "--out", "/sys/a.h5", "--quiet")
    else:
        env = dict(os.environ, PYTHONPATH=REPO)
        p = subprocess.run(["unshare", "-m", "sh", "-c",
                            f"mount -t tmpfs -o ro tmpfs {ro} && exec {sys.executable} -m "
                            f"oddmem.cli run {scene} --out {ro}/a.h5 --quiet"],
                           env=env, capture_output=True, text=True, timeout=300)
        code, err = p.returncode, p.stderr
    assert listing(tmp_path) == sorted(before + ["ro"])
    assert code == 2 and "cannot create files" in one_line(err), err


# --- 7 seeds a run file cannot hold ------------------------------------------------------
def test_seed_of_2_to_the_64_is_refused_before_anything_is_written(tmp_path):
    scene = spectral(tmp_path)
    before = listing(tmp_path)
    code, err = oddmem("run", scene, "--out", tmp_path / "a.h5", "--seed", 2 ** 64,
                       "--quiet")
    assert code == 2 and "[run] seed" in one_line(err) and "2**64" in err
    assert listing(tmp_path) == before


# --- 8 a file-size limit during a commit -------------------------------------------------
def test_file_size_limit_during_a_commit_is_exit_4_and_keeps_the_last_commit(tmp_path):
    scene = spectral(tmp_path, n=16, steps=200, sample_every=2, every=20)
    probe = tmp_path / "probe.h5"
    interrupted_run(scene, probe)  # .prev = the start commit, probe = one commit later
    # commits every 20 steps add 5 blocks (92 kB): the probe (step 10) + 80 kB lets the
    # commits of steps 0 and 20 through and stops the one of step 40
    limit = os.path.getsize(probe) + 80000
    for p in (probe, store.prev_name(probe)):
        os.remove(p)
    before = listing(tmp_path)

    def limited():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    out = tmp_path / "a.h5"
    code, err = oddmem("run", scene, "--out", out, "--quiet", preexec_fn=limited)
    assert code == 4, err
    assert "cannot write the run file" in one_line(err) and "too large" in err
    assert listing(tmp_path) == sorted(before + ["a.h5", "a.h5.prev"])
    data = store.read_run(out)  # the last commit (step 20): intact and verified
    assert data.n_samples == 10
    last = store.read_verified_checkpoint(out)["attrs"]["step"]
    assert store.read_verified_checkpoint(store.prev_name(out))["attrs"]["step"] < last
    code, err = oddmem("run", scene, "--out", out, "--quiet", "--resume")
    assert code == 0, err


def test_full_disk_during_a_commit_is_exit_4_and_leaves_no_temporary_file(tmp_path):
    """ENOSPC on a private 512 kB tmpfs (needs unshare): the commits of steps 0 and 20 fit
    (file + previous commit + the new copy), the one of step 40 does not."""
    if read_only_folder(tmp_path) != "unshare":
        pytest.skip("needs unshare -m to mount a small file system")
    scene = spectral(tmp_path, n=16, steps=200, sample_every=2, every=20)
    disk, kept = tmp_path / "disk", tmp_path / "kept"
    disk.mkdir()
    kept.mkdir()
    script = (f"mount -t tmpfs -o size=512k tmpfs {disk} && {{ {sys.executable} -m oddmem.cli "
              f"run {scene} --out {disk}/a.h5 --quiet; rc=$?; ls -a {disk} > {kept}/ls; "
              f"cp {disk}/a.h5 {disk}/a.h5.prev {kept}/; exit $rc; }}")
    p = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True,
                       env=dict(os.environ, PYTHONPATH=REPO), timeout=300)
    assert p.returncode == 4, p.stderr
    assert "cannot write the run file (No space left on device)" in one_line(p.stderr)
    assert (kept / "ls").read_text().split() == [".", "..", "a.h5", "a.h5.prev"]
    last = store.read_verified_checkpoint(kept / "a.h5")["attrs"]["step"]
    assert 0 <= last < 200 and store.read_run(kept / "a.h5").n_samples == last // 2
    assert store.read_verified_checkpoint(kept / "a.h5.prev")["attrs"]["step"] < last


# --- 9 runs that take no sample ----------------------------------------------------------
def test_runs_without_samples_are_refused_and_few_samples_warned(tmp_path):
    before = listing(tmp_path)
    for kw, fragment in [(dict(steps=0), "[run] steps"),
                         (dict(steps=4, sample_every=5), "[run] sample_every")]:
        scene = spectral(tmp_path, "bad.toml", **kw)
        code, err = oddmem("run", scene, "--out", tmp_path / "a.h5", "--quiet")
        assert code == 2 and fragment in one_line(err) and "no sample" in err
        assert listing(tmp_path) == sorted(before + ["bad.toml"])
    scene = spectral(tmp_path, "few.toml", steps=10, sample_every=5)
    code, err = oddmem("run", scene, "--out", tmp_path / "a.h5", "--quiet")
    assert code == 0 and "only 2 samples" in err
