"""The relaxation-time estimate of benchmarks/relaxation_table.py against an exact OU mode.

A complex Ornstein-Uhlenbeck mode z of rate r (exact discretisation) has |z|^2
exponentially distributed, with autocorrelation exp(-2 r t): emcee's tau_int of |z|^2 is
1/r. Block means of |z|^2 over blocks shorter and longer than 1/r must give 1/r back.
Seeded; 40 independent chains of 2000/r each. Measured (seeds 15-17): blocks of 1/4 of
1/r give 1.94-1.98 (spread 10-13 % per chain, 2 % on the mean over 40: the test asks
for 10 %, 5 sigma); blocks of 10/r give 2.04-2.19 (spread 18-38 %, 3-6 % on the mean;
biased high because the block series' tau_b is floored at 1): the test asks for 25 %.
The production runs' blocks are shorter than their tau_int (the first regime).
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from benchmarks.relaxation_table import tau_int_from_blocks

RATE = 0.5
DT = 0.1
CHAINS = 40
LENGTH = 2000.0 / RATE


def ou_power(rng, n, rate=RATE, dt=DT):
    """|z|^2 of a complex OU mode of unit mean square, n samples dt apart (stationary)."""
    a = np.exp(-rate * dt)
    kicks = (rng.standard_normal(n) + 1j * rng.standard_normal(n)) * np.sqrt((1 - a * a) / 2)
    kicks[0] = (rng.standard_normal() + 1j * rng.standard_normal()) / np.sqrt(2)
    z = lfilter([1.0], [1.0, -a], kicks)   # z_i = a z_(i-1) + kick_i
    return np.abs(z) ** 2


@pytest.mark.parametrize("block_time, rel", [(0.5, 0.10), (20.0, 0.25)])  # 1/r = 2
def test_tau_of_an_ou_mode(block_time, rel):
    rng = np.random.default_rng(15)
    per_block = int(round(block_time / DT))
    n = int(LENGTH / DT) // per_block * per_block
    taus = []
    for _ in range(CHAINS):
        blocks = ou_power(rng, n).reshape(-1, per_block).mean(1)
        taus.append(tau_int_from_blocks(blocks[:, None], block_time)[0])
    assert np.mean(taus) == pytest.approx(1.0 / RATE, rel=rel)
