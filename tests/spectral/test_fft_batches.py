"""FieldTransforms: one batched 2-D plan per direction, or, pruned to the columns that
hold data, a column and a row pass; on several threads an odd batch of fields is split
into an even batch and one field (FFTW's threads split a batch across its fields first,
so 3 fields on 2 threads ran 2 + 1: 1.40x at 512^2 against 1.85-1.91x for 2 or 4
fields). Each variant transforms what one 2-D plan of the whole batch does."""
import numpy as np
import pyfftw
import pytest

from spectral.fft import FieldTransforms, forget_wisdom


@pytest.mark.parametrize("n_fields, threads, plans", [(3, 2, 2), (3, 1, 1), (4, 2, 1),
                                                      (2, 2, 1), (1, 2, 1)])
def test_odd_batches_on_threads_are_split(n_fields, threads, plans):
    T = FieldTransforms(n_fields, 16, 16, threads=threads, planner="estimate")
    assert len(T._fwd) == len(T._inv) == plans
    pruned = FieldTransforms(n_fields, 16, 16, threads=threads, planner="estimate",
                             columns=8)
    assert len(pruned._fwd) == len(pruned._inv) == 2 * plans  # column and row passes


def two_d(fields):
    """The forward transform of one batched 2-D FFTW estimate plan."""
    n, my, mx = fields.shape
    real = pyfftw.empty_aligned(fields.shape)
    spec = pyfftw.empty_aligned((n, my, mx // 2 + 1), dtype=np.complex128)
    plan = pyfftw.FFTW(real, spec, axes=(-2, -1), flags=("FFTW_ESTIMATE",))
    real[...] = fields
    plan.execute()
    return spec.copy()


@pytest.mark.parametrize("threads", [1, 2])
def test_split_plans_transform_like_one_batch(threads):
    rng = np.random.default_rng(4)
    fields = rng.normal(size=(3, 32, 32))
    T = FieldTransforms(3, 32, 32, threads=threads, planner="estimate")
    T.real[...] = fields
    T.forward()
    spec = T.spec.copy()
    T.inverse()
    np.testing.assert_allclose(spec, two_d(fields), rtol=0, atol=1e-12)
    np.testing.assert_allclose(spec, np.fft.rfft2(fields), rtol=0, atol=1e-11)
    np.testing.assert_allclose(T.real / T.sites, fields, rtol=0, atol=1e-12)


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("n_fields", [2, 3])
def test_pruned_columns_are_exact_where_they_are_used(threads, n_fields):
    """columns = c: the inverse of a spectrum that is zero beyond column c is the whole
    inverse; the forward transform equals one 2-D plan's in the first c columns (and not
    beyond: the pruning is real)."""
    rng = np.random.default_rng(6)
    spec = np.fft.rfft2(rng.normal(size=(n_fields, 32, 24)))
    spec[..., 12:] = 0.0
    T = FieldTransforms(n_fields, 32, 24, threads=threads, planner="estimate", columns=12)
    T.spec[...] = spec
    T.inverse()
    np.testing.assert_allclose(T.real / T.sites, np.fft.irfft2(spec, s=(32, 24)), rtol=0,
                               atol=1e-12)
    T.real[...] = fields = rng.normal(size=(n_fields, 32, 24))
    T.forward()
    want = two_d(fields)
    np.testing.assert_allclose(T.spec[..., :12], want[..., :12], rtol=0, atol=1e-12)
    assert np.abs(T.spec[..., 12:] - want[..., 12:]).max() > 1.0


def test_measured_pruned_plans_transform_like_estimated_ones():
    """planner = "measure" may pick other algorithms for the 1-D column and row plans:
    the same transforms to roundoff (the pruned slopes' and fluxes' transforms and an
    unpruned batch of 3)."""
    rng = np.random.default_rng(8)
    spec = np.fft.rfft2(rng.normal(size=(2, 64, 64)))
    spec[..., 32:] = 0.0
    fields = rng.normal(size=(3, 64, 64))
    out = {}
    try:
        for planner in ("estimate", "measure"):
            G = FieldTransforms(2, 64, 64, planner=planner, columns=32)
            G.spec[...] = spec
            G.inverse()
            S = FieldTransforms(3, 64, 64, planner=planner)
            S.real[...] = fields
            S.forward()
            out[planner] = G.real.copy(), S.spec.copy()
    finally:
        forget_wisdom()  # later estimate plans in this process see no measured wisdom
    for a, b in zip(out["estimate"], out["measure"]):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * np.abs(a).max())
