"""compare.kappa_shells: kappa^R per |q| shell of a run file, the interpolated ratio of
two runs' kappa^R and its pooled mean, on synthetic spectra with a prescribed
kappa^R(q) (compare.synthetic, fixed seeds) and on exact shell tables."""
import numpy as np
import pytest

from compare import synthetic as sy
from compare import theory as th
from compare.kappa_shells import kappa_ratio, kappa_shells, pooled

LAM = 20.0
GAP = 1.35   # prescribed kappa^R ratio of the two synthetic runs


def stiffening(scale):
    """Running moduli with kappa^R = scale (q / 0.2)^(-0.8) (an anharmonic-like power law)."""
    def running(q):
        return {"kappa": scale * (q / 0.2) ** -0.8, "lam": LAM + 0 * q, "mu": LAM + 0 * q,
                "K_odd": 0 * q, "A_odd": 0 * q}
    return running


def synthetic_file(path, scale, method, seed, box_scale=1.0):
    m = th.Moduli(LAM, LAM, 1.0)
    n = 32
    area = sy.grid(n, method=method)[2] * box_scale ** 2
    ff, frame = sy.running_moduli_spectra(m, area, stiffening(scale))
    return str(sy.write_synthetic_run(path, sy.scene_text(n=n, method=method), ff, frame,
                                      n_blocks=64, block_samples=20, seed=seed,
                                      box_scale=box_scale))


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """A spectral-like file with kappa^R GAP times that of a mesh-like file whose box the
    barostat shrank to 0.95 of its reference (kappa^R is read in that box)."""
    tmp = tmp_path_factory.mktemp("shells")
    return (kappa_shells(synthetic_file(tmp / "a.h5", GAP, "spectral", 11), 10),
            kappa_shells(synthetic_file(tmp / "b.h5", 1.0, "mesh", 12, box_scale=0.95), 10))


def test_shell_kappa_is_the_prescribed_running_kappa(pair):
    for run, scale in zip(pair, (GAP, 1.0)):
        q, k, e = (np.array(run[key]) for key in ("q", "kappa", "kappa_error"))
        truth = stiffening(scale)(q)["kappa"]
        assert len(q) == 10 and np.all(np.diff(q) > 0)
        z = (k - truth) / e
        assert np.abs(z).max() < 4.5, z          # 10 shells, fixed seeds
        assert np.abs(np.mean(z) * np.sqrt(z.size)) < 4.0
    assert pair[1]["box_scale"] == pytest.approx(0.95)


def test_pooled_ratio_recovers_the_prescribed_gap(pair):
    rows = kappa_ratio(*pair)
    assert len(rows) >= 8
    p = pooled(rows, "ratio")
    assert p["n"] == len(rows)
    assert abs(p["mean"] - GAP) < 4 * p["error"], p
    assert p["error"] < 0.05 * GAP                   # informative, not a wide error


def shell_table(q, kappa, rel=0.1):
    q = np.asarray(q, float)
    kappa = np.asarray(kappa, float)
    return {"q": q.tolist(), "x": (q / 4).tolist(), "kappa": kappa.tolist(),
            "kappa_error": (rel * kappa).tolist()}


def test_ratio_interpolates_a_power_law_exactly_and_keeps_bs_range():
    qa = np.array([0.1, 0.2, 0.3, 0.5, 0.9])
    qb = np.array([0.15, 0.25, 0.4, 0.6])
    a = shell_table(qa, 2.0 * qa ** -0.8)
    b = shell_table(qb, qb ** -0.8)
    rows = kappa_ratio(a, b)
    # 0.1 < 0.9 * 0.15 and 0.9 > 0.6 lie outside b's range; 0.2-0.5 are kept
    assert [r["q"] for r in rows] == [0.2, 0.3, 0.5]
    assert all(r["ratio"] == pytest.approx(2.0, rel=1e-12) for r in rows)
    assert all(r["ratio_error"] == pytest.approx(2.0 * np.hypot(0.1, 0.1)) for r in rows)


def test_tension_reading_is_constant_for_a_sigma_over_q2_excess():
    q = np.array([0.2, 0.3, 0.4, 0.5])
    a = shell_table(q, 3.0 + 0.25 / q ** 2)
    b = shell_table(q, np.full(4, 3.0))
    rows = kappa_ratio(a, b)
    assert [r["tension"] for r in rows] == pytest.approx([0.25] * 4, rel=1e-12)


def test_pooled_is_the_inverse_variance_mean_in_the_q_window():
    rows = [{"q": q, "ratio": v, "ratio_error": e}
            for q, v, e in ((0.1, 1.0, 0.1), (0.2, 2.0, 0.2), (0.3, 9.0, 0.1))]
    p = pooled(rows, "ratio", q_hi=0.25)
    w = np.array([100.0, 25.0])
    assert p["mean"] == pytest.approx((100 * 1.0 + 25 * 2.0) / w.sum())
    assert p["error"] == pytest.approx(w.sum() ** -0.5)
    assert p["chi2_dof"] == pytest.approx(np.sum(w * (np.array([1.0, 2.0]) - p["mean"]) ** 2))
    assert p["n"] == 2 and p["q_range"] == [0.1, 0.2]
