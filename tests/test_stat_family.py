"""tests/stat_family.py judges a family by its chi-square, its largest |z| and its mean
ratio: an error confined to one mode of many, which the chi-square over all modes
dilutes, fails the family through the max |z| sub-test."""
import numpy as np
import pytest

from tests.stat_family import ALPHA, assert_family, family_p_values

MODES, BLOCKS = 2000, 40


def spectrum_blocks(seed, wrong_mode_factor=1.0):
    """Block means of a spectrum with theory 1 at every mode (scatter 0.5 per block);
    mode 7 measures wrong_mode_factor times its theory (a variance 2x: factor 2)."""
    rng = np.random.default_rng(seed)
    truth = np.ones(MODES)
    truth[7] *= wrong_mode_factor
    return truth + 0.5 * rng.standard_normal((BLOCKS, MODES)), np.ones(MODES)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_one_mode_with_twice_its_variance_fails_the_family_the_chi_square_passes(seed):
    """C(q) 2x at one mode of 2000 (40 blocks, t ~ 13, z ~ 7): the chi-square moves by
    ~50 on 2000 dof (sd 63) and the mean ratio by 5e-4 (se 2e-3), both pass; max |z|
    fails (the Sidak bound for alpha / 3 over 2000 modes is 5.6)."""
    p = family_p_values(*spectrum_blocks(seed, 2.0), "C")
    without_max = {k: v for k, v in p.items() if "max |z|" not in k}
    assert len(without_max) == 2 and len(p) == 3
    assert_family(without_max, ALPHA)
    with pytest.raises(AssertionError, match="max"):
        assert_family(p, ALPHA)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_correct_spectrum_passes_the_family(seed):
    assert_family(family_p_values(*spectrum_blocks(seed), "C"), ALPHA)
