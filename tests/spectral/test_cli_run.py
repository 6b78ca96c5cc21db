"""`oddmem run` contracts for the spectral method: bad scenes exit 2 and write nothing,
a forced blow-up exits 3 with no NaN in the file, resume is bitwise."""
import h5py
import numpy as np
import pytest

from oddmem.cli import main

GOOD = """
[model]
lam = 20.0
mu = 20.0
kappa = 1.0
K_odd = 2.0
[noise]
kT = 1.0
[domain]
n = [16, 16]
[run]
dt = 0.005
steps = 600
equilibrate = 100
sample_every = 10
block_samples = 5
check_every = 50
seed = 5
[barostat]
tau = 5.0
"""


def write(tmp_path, text, name="scene.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BAD = [
    (GOOD.replace("kappa = 1.0", "kappa = 1.0\nfoo = 2"), "[model] foo", "unknown key"),
    ("[model]\nlam = 1.0\nmu = 1.0\nkappa = 1.0\n", "[noise]", "missing"),
    (GOOD.replace("kappa = 1.0", "kappa = -1.0"), "[model] kappa", "> 0"),
    (GOOD.replace("kappa = 1.0", 'kappa = "stiff"'), "[model] kappa", "must be a number"),
    (GOOD.replace("kT = 1.0", "kT = -0.1"), "[noise] kT", ">= 0"),
    (GOOD.replace("kT = 1.0", "kT = 1.0\nD = 0.0"), "[noise] D", "> 0"),
    (GOOD.replace("kT = 1.0", "kT = 1.0\nD_f = -2.0"), "[noise] D_f", "> 0"),
    (GOOD.replace("dt = 0.005", "dt = 0.0"), "[run] dt", "> 0"),
    (GOOD.replace("K_odd = 2.0", "K_odd = 2.0\ncodim = 0"), "[model] codim", ">= 1"),
    (GOOD.replace("K_odd = 2.0", "K_odd = 0.0\nA_odd = 100.0\nlam = -61.0")
         .replace("lam = 20.0\n", ""), "unstable", "trace"),
    (GOOD.replace("K_odd = 2.0", "K_odd = 20.0\nA_odd = -100.0"), "[model] K_odd/A_odd",
     "determinant"),
    (GOOD.replace("[barostat]", "[barostt]"), "[barostt]", "unknown section"),
    (GOOD.replace("n = [16, 16]", "n = [16, 15]"), "[domain] n", "even"),
    (GOOD.replace("n = [16, 16]", "n = [16, 16]\nlength = [16.0, 0.0]"), "[domain] length",
     "> 0"),
    (GOOD.replace("n = [16, 16]", "n = [16, 16]\nlength = [16.0]"), "[domain] length",
     "two numbers"),
    (GOOD.replace("n = [16, 16]", "n = [16, 16]\nlength = [16.0, 14.0]\nspacing = 0.5"),
     "[domain] length", "not both"),
]


@pytest.mark.parametrize("text,key,why", BAD)
def test_bad_scene_exits_2_with_message_and_writes_nothing(tmp_path, capsys, text, key, why):
    scene = write(tmp_path, text)
    out = tmp_path / "out.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert key in err and why in err, err
    assert err.count("\n") == 1  # one clear line
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [scene]


def test_forced_blow_up_exits_3_and_writes_no_nan(tmp_path, capsys):
    # kT/kappa = 50 at dt = 0.05 is far beyond the nonlinear stability limit
    scene = write(tmp_path, GOOD.replace("kT = 1.0", "kT = 50.0").replace("dt = 0.005",
                                                                           "dt = 0.05"))
    out = tmp_path / "out.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "numerical failure" in err and "dt" in err
    with h5py.File(out) as f:
        for name in ("spectra/ff", "spectra/uu", "spectra/blocks/ff", "spectra/blocks/uu",
                     "checkpoint/u", "checkpoint/f"):
            assert np.all(np.isfinite(f[name][...])), name
        assert f["checkpoint"].attrs["step"] >= 0


def test_resume_is_bitwise_identical(tmp_path):
    scene = write(tmp_path, GOOD)
    one, two = tmp_path / "one.h5", tmp_path / "two.h5"
    assert main(["run", str(scene), "--out", str(one), "--quiet", "--steps", "600"]) == 0
    assert main(["run", str(scene), "--out", str(two), "--quiet", "--steps", "300"]) == 0
    assert main(["run", str(scene), "--out", str(two), "--quiet", "--steps", "600",
                 "--resume"]) == 0
    with h5py.File(one) as a, h5py.File(two) as b:
        assert a["checkpoint"].attrs["step"] == b["checkpoint"].attrs["step"] == 700
        for name in ("spectra/ff", "spectra/uu", "spectra/blocks/ff", "spectra/blocks/uu",
                     "checkpoint/u", "checkpoint/f"):
            assert np.array_equal(a[name][...], b[name][...]), name
        assert a["spectra"].attrs["n_samples"] == b["spectra"].attrs["n_samples"] == 60
        assert a["checkpoint"].attrs["eps0"] == b["checkpoint"].attrs["eps0"]


def test_existing_output_is_not_overwritten_without_force(tmp_path, capsys):
    scene = write(tmp_path, GOOD.replace("steps = 600", "steps = 10"))
    out = tmp_path / "o.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
    assert "--resume" in capsys.readouterr().err


def test_field_snapshots_are_written_in_real_space(tmp_path):
    scene = write(tmp_path, GOOD.replace("seed = 5", "seed = 5\nsnapshot_every = 200"))
    out = tmp_path / "snap.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    with h5py.File(out) as f:
        g = f["snapshots"]
        assert g["f"].shape == (3, 1, 16, 16) and g["u"].shape == (3, 2, 16, 16)
        assert list(g["step"][...]) == [300, 500, 700]
        # the last snapshot is the final state, transformed to real space
        f_hat = np.fft.rfft2(g["f"][-1, 0]) / 256
        assert np.allclose(f_hat, f["checkpoint/f"][0], atol=1e-14)
