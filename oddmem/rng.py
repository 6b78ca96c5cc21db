"""Random streams: one numpy Generator (SFC64) per run from a SeedSequence, so sweep
points and ensemble members get independent, reproducible streams; state round-trips
through JSON for bitwise resume.

A run's stream is `SeedSequence(seed, spawn_key=(stream,))`, i.e. exactly the child
`SeedSequence(seed).spawn(stream + 1)[stream]`: different `[run] stream` values of one
seed are statistically independent children of one root. `oddmem sweep` gives point i
`stream = i` unless the point sets `run.stream` itself.
"""
from __future__ import annotations

import numpy as np

BIT_GENERATOR = "SFC64"


def seed_sequence(seed, spawn_key=()):
    """The SeedSequence of `seed` and `spawn_key` (tuple of ints)."""
    return np.random.SeedSequence(seed, spawn_key=tuple(int(k) for k in spawn_key))


def stream(seed, spawn_key=()):
    """Generator for `seed`; `spawn_key` (tuple of ints) selects an independent child."""
    return np.random.Generator(np.random.SFC64(seed_sequence(seed, spawn_key)))


def describe_stream(seed, spawn_key=()):
    """What a run file records about its stream (enough to rebuild it)."""
    return {"bit_generator": BIT_GENERATOR, "seed_sequence": "numpy.random.SeedSequence",
            "entropy": int(seed), "spawn_key": [int(k) for k in spawn_key],
            "numpy": np.__version__}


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
    """The generator's state as plain JSON data."""
    return _plain(rng.bit_generator.state)


def rng_state_from_json(rng, state):
    """Restore a state from `rng_state_to_json` (bitwise continuation)."""
    rng.bit_generator.state = _restore(state)
