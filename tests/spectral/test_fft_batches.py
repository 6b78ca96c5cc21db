"""FieldTransforms on several threads: an odd batch of fields is split into an even
batch and one field (FFTW's threads split a batch across its fields first, so 3 fields
on 2 threads ran 2 + 1: 1.40x at 512^2 against 1.85-1.91x for 2 or 4 fields), and the
split plans transform exactly what the one batched plan does."""
import numpy as np
import pytest

from spectral.fft import FieldTransforms


@pytest.mark.parametrize("n_fields, threads, plans", [(3, 2, 2), (3, 1, 1), (4, 2, 1),
                                                      (2, 2, 1), (1, 2, 1)])
def test_odd_batches_on_threads_are_split(n_fields, threads, plans):
    T = FieldTransforms(n_fields, 16, 16, threads=threads, planner="estimate")
    assert len(T._fwd) == len(T._inv) == plans


def test_split_plans_transform_like_one_batch():
    rng = np.random.default_rng(4)
    fields = rng.normal(size=(3, 32, 32))
    out = {}
    for threads in (1, 2):
        T = FieldTransforms(3, 32, 32, threads=threads, planner="estimate")
        T.real[...] = fields
        T.forward()
        spec = T.spec.copy()
        T.inverse()
        out[threads] = spec, T.real / T.sites
    np.testing.assert_allclose(out[2][0], out[1][0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[2][1], fields, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[1][0], np.fft.rfft2(fields), rtol=0, atol=1e-11)
