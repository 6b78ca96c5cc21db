"""Counter-based standard normals shared by both solvers: SplitMix64 + ziggurat.

Draw p of a stream is SplitMix64 of (key, position p), mapped to a standard normal by the
ziggurat method (Marsaglia-Tsang, Doornik's 128-layer ZIGNOR tables; exact up to
rounding): the 97.2 % fast path x = u X_i is a branch-free vectorisable sweep, the rest
(wedges, tail) is redone with extra uniforms from a second counter stream keyed by
(p, attempt). A draw depends only on (key, position): reproducible, resumable from the
position alone (no generator state), and independent of the order in which, or the
threads on which, positions are drawn. The keys come from the run's SeedSequence
(`oddmem.rng.counter_keys`); each solver maps (step, site, component) to positions
(mesh.kernels, spectral.kernels).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
MIX1 = np.uint64(0xBF58476D1CE4E5B9)
MIX2 = np.uint64(0x94D049BB133111EB)
EXTRA_KEY = np.uint64(0xD1B54A32D192ED03)  # xor-ed into the key: the slow-path stream
INV_2_53 = 1.0 / 9007199254740992.0
INV_2_52 = 2.0 * INV_2_53


def _ziggurat_tables(layers=128, r=3.442619855899, v=9.91256303526217e-3):
    """Doornik (2005) ZIGNOR: X[i] right edges of the layers (X[0] = v / f(r) is the
    base strip incl. the tail, X[1] = r, X[layers] = 0); RATIO[i] = X[i+1] / X[i]."""
    x = np.zeros(layers + 1)
    f = np.exp(-0.5 * r * r)
    x[0] = v / f
    x[1] = r
    for i in range(2, layers):
        x[i] = np.sqrt(-2.0 * np.log(v / x[i - 1] + f))
        f = np.exp(-0.5 * x[i] * x[i])
    x[layers] = 0.0
    return x, x[1:] / x[:-1]


ZIG_X, ZIG_RATIO = _ziggurat_tables()
ZIG_R = 3.442619855899
ZIG_MASK = np.uint64(127)


@njit(cache=True, inline="always", error_model="numpy")
def splitmix_bits(key, position):
    """64 bits at stream position `position` of SplitMix64 seeded by key."""
    z = key + (position + np.uint64(1)) * GOLDEN
    z = (z ^ (z >> np.uint64(30))) * MIX1
    z = (z ^ (z >> np.uint64(27))) * MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always", error_model="numpy")
def splitmix_uniform(key, position):
    """Uniform in (0, 1) from stream position `position` of SplitMix64 seeded by key."""
    return (np.float64(splitmix_bits(key, position) >> np.uint64(11)) + 0.5) * INV_2_53


@njit(cache=True, error_model="numpy")
def ziggurat_slow(key, position, z):
    """The normal of stream position `position` whose first 64 bits z missed the fast
    path: wedge test / tail, further attempts from the extra stream (position, attempt)."""
    key2 = key ^ EXTRA_KEY
    sub = position * np.uint64(64)
    attempt = np.uint64(0)
    while True:
        layer = z & ZIG_MASK
        u = (np.float64(z >> np.uint64(11)) + 0.5) * INV_2_52 - 1.0  # (-1, 1)
        if abs(u) < ZIG_RATIO[layer]:
            return u * ZIG_X[layer]
        if layer == 0:  # tail beyond r (Marsaglia 1964)
            while True:
                x = -np.log(splitmix_uniform(key2, sub + attempt)) / ZIG_R
                y = -np.log(splitmix_uniform(key2, sub + attempt + np.uint64(1)))
                attempt += np.uint64(2)
                if y + y >= x * x:
                    return -(ZIG_R + x) if u < 0.0 else ZIG_R + x
        x = u * ZIG_X[layer]
        x0 = ZIG_X[layer]
        x1 = ZIG_X[layer + 1]
        f0 = np.exp(-0.5 * (x0 * x0 - x * x))
        f1 = np.exp(-0.5 * (x1 * x1 - x * x))
        if f1 + splitmix_uniform(key2, sub + attempt) * (f0 - f1) < 1.0:
            return x
        z = splitmix_bits(key2, sub + attempt + np.uint64(1))
        attempt += np.uint64(2)


@njit(cache=True, inline="always", error_model="numpy")
def normals_into(flat, miss, key, base, start, stop):
    """flat[p] = standard normal of stream position base + p for start <= p < stop
    (ziggurat): a branch-free vectorisable fast pass over all p, then the 2.8 % misses
    (miss[p - start] != 0, scratch of length >= stop - start) redone by `ziggurat_slow`."""
    out = flat[start:stop]  # row views: indices provably >= 0, so the loop vectorises
    first = base + np.uint64(start)
    for q in range(stop - start):
        z = splitmix_bits(key, first + np.uint64(q))
        layer = z & ZIG_MASK
        u = (np.float64(z >> np.uint64(11)) + 0.5) * INV_2_52 - 1.0
        out[q] = u * ZIG_X[layer]
        miss[q] = abs(u) >= ZIG_RATIO[layer]
    for q in range(stop - start):
        if miss[q]:
            pos = first + np.uint64(q)
            out[q] = ziggurat_slow(key, pos, splitmix_bits(key, pos))


@njit(cache=True, parallel=True, error_model="numpy")
def fill_normals(out, key, step, nx, scratch):
    """out (N, 3) = the standard normals that `update_pass` draws at `step`;
    scratch (n_y, >= 3 n_x) float64 work rows."""
    n = out.shape[0]
    flat = out.reshape(3 * n)
    base = np.uint64(step) * np.uint64(3 * n)
    for j in prange(n // nx):
        normals_into(flat, scratch[j], key, base, 3 * nx * j, 3 * nx * (j + 1))


@njit(cache=True, inline="always", error_model="numpy")
def normal_at(key, position):
    """The standard normal of one stream position: the number `normals_into` writes for
    it (fast path, else `ziggurat_slow`), for a draw out of a sweep's order."""
    z = splitmix_bits(key, position)
    layer = z & ZIG_MASK
    u = (np.float64(z >> np.uint64(11)) + 0.5) * INV_2_52 - 1.0
    if abs(u) < ZIG_RATIO[layer]:
        return u * ZIG_X[layer]
    return ziggurat_slow(key, position, z)
