import pytest

from compare import synthetic as sy
from compare.theory import Moduli

CROSSOVER = dict(q_c=1.0, eta=0.8, eta_u=0.4, theta=2.4)


@pytest.fixture(scope="session")
def crossover_run(tmp_path_factory):
    """A synthetic A_odd run file: harmonic above q_c = 1, power laws below."""
    path = tmp_path_factory.mktemp("syn") / "crossover.h5"
    m = Moduli(20.0, 20.0, 1.0, 0.0, 2.0)
    ff, frame = sy.crossover_spectra(m, 64.0 ** 2, **CROSSOVER)
    sy.write_synthetic_run(path, sy.scene_text(A_odd=2.0), ff, frame, n_blocks=64,
                           block_samples=20, seed=11)
    return path
