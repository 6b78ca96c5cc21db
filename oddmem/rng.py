"""Random streams: one numpy Generator (SFC64) per run from a SeedSequence, so sweep
points and ensemble members get independent, reproducible streams; state round-trips
through JSON for bitwise resume."""
from __future__ import annotations

import numpy as np


def stream(seed, spawn_key=()):
    """Generator for `seed`; `spawn_key` (tuple of ints) selects an independent child."""
    return np.random.Generator(np.random.SFC64(np.random.SeedSequence(seed,
                                                                      spawn_key=spawn_key)))


def _plain(obj):
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return {"__uint64__": [int(x) for x in obj]}
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _restore(obj):
    if isinstance(obj, dict):
        if set(obj) == {"__uint64__"}:
            return np.array(obj["__uint64__"], dtype=np.uint64)
        return {k: _restore(v) for k, v in obj.items()}
    return obj


def rng_state_to_json(rng):
    return _plain(rng.bit_generator.state)


def rng_state_from_json(rng, state):
    rng.bit_generator.state = _restore(state)
