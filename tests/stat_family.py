"""Statistical checks shared by the tests: one *family* of sub-tests per test, judged at
a stated family-wise false-alarm rate by Bonferroni (tests/README.md).

Block means are treated as independent Gaussian samples (blocks much longer than the
slowest relaxation time); per-q z-scores come from Student t with n_blocks - 1 dof.
"""
import numpy as np
from scipy import stats

ALPHA = 1e-4  # family-wise false-alarm rate of one statistical test (tests/README.md)


def z_scores(blocks, theory):
    """Per-q z-scores from block means: Student t with n_b - 1 dof mapped to normal."""
    nb = blocks.shape[0]
    mean, se = blocks.mean(0), blocks.std(0, ddof=1) / np.sqrt(nb)
    exact = se == 0  # e.g. the imaginary part of a self-conjugate mode
    assert np.all(mean[exact] == theory[exact])
    mean, se, theory = mean[~exact], se[~exact], theory[~exact]
    return t_to_z((mean - theory) / se, nb - 1)


def max_z_p_value(z, label):
    """{label: p-value} of the largest |z| of n independent standard normal z (Sidak):
    P(max |z| >= observed) = 1 - (1 - 2 Phi(-max |z|))^n. An error confined to a few of
    the n modes, which the chi-square over all n dilutes, shows here; the sub-test fails
    (p < alpha / m) exactly when max |z| exceeds the Sidak bound for alpha / m."""
    z = np.asarray(z, float)
    z_max = float(np.abs(z).max())
    return {f"{label} max |z| = {z_max:.2f} of {z.size}":
            -np.expm1(z.size * np.log1p(-2 * stats.norm.sf(z_max)))}


def family_p_values(blocks, theory, label):
    """Three p-values for one observable: chi-square of its z-scores over all q, their
    largest |z| (an error in a few modes), and a Student-t test of its mean ratio to
    theory over the blocks (sensitive to a common scale error, e.g. kT -> 2 kT, that
    spreads thinly over many q)."""
    z = z_scores(blocks, theory)
    chi2 = float(np.sum(z ** 2))
    out = {f"{label} chi2 = {chi2:.1f} / {z.size} q": stats.chi2.sf(chi2, z.size)}
    out.update(max_z_p_value(z, label))
    nz = np.abs(theory) > 1e-3 * np.abs(theory).max()
    if nz.any():
        per_block = (blocks[:, nz] / theory[nz]).mean(1)
        mean, err = per_block.mean(), per_block.std(ddof=1) / np.sqrt(per_block.size)
        t = (mean - 1) / err
        out[f"{label} mean ratio {mean:.4f} +- {err:.4f}"] = 2 * stats.t.sf(
            abs(t), per_block.size - 1)
    return out


def assert_family(p_values, alpha=ALPHA):
    """Bonferroni: the family fails by chance with probability <= alpha."""
    bad = {k: p for k, p in p_values.items() if p < alpha / len(p_values)}
    assert not bad, f"{len(bad)} of {len(p_values)} sub-tests below alpha/m: {bad}"


def mean_p_value(blocks, expected, label):
    """{label: two-sided Student-t p-value} of the mean of scalar block means."""
    b = np.asarray(blocks, float)
    mean, err = b.mean(), b.std(ddof=1) / np.sqrt(b.size)
    t = (mean - expected) / err
    return {f"{label} {mean:.5g} +- {err:.2g} (expected {expected:.5g})":
            2 * stats.t.sf(abs(t), b.size - 1)}


def t_to_z(t, dof):
    """A Student-t statistic mapped to the standard normal with the same tail (through
    the upper tail of |t|, which keeps far tails finite where the cdf rounds to 1)."""
    t = np.asarray(t, float)
    return np.sign(t) * stats.norm.isf(stats.t.sf(np.abs(t), dof))


def chi2_p_value(z, label):
    """{label: p-value} of the sum of squares of independent standard normal z."""
    z = np.asarray(z, float)
    chi2 = float(np.sum(z ** 2))
    return {f"{label} chi2 = {chi2:.1f} / {z.size}": stats.chi2.sf(chi2, z.size)}


def block_means(solver, n_blocks, per_block, burn=200):
    """Per-block mean spectra (ff, uu) of a solver after `burn` steps: the samples whose
    block statistics the families test."""
    for _ in range(burn):
        solver.step()
    ff, uu = [], []
    for _ in range(n_blocks):
        acc = solver.new_accumulator()
        for _ in range(per_block):
            solver.step()
            solver.accumulate(acc)
        f, u = solver.full_spectra(acc, per_block)
        ff.append(f)
        uu.append(u)
    return np.array(ff), np.array(uu)
