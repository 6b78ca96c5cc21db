"""Random streams: the keys of a run's counter-based noise (`oddmem.counter_noise`, both
solvers) from a SeedSequence, so sweep points and ensemble members get independent,
reproducible streams. A counter-based draw depends only on (key, position): a checkpoint
needs the step index, no generator state, to resume bitwise.

A run's stream is `SeedSequence(seed, spawn_key=(stream,))`, i.e. exactly the child
`SeedSequence(seed).spawn(stream + 1)[stream]`: different `[run] stream` values of one
seed are statistically independent children of one root. `oddmem sweep` gives point i
`stream = i` unless the point sets `run.stream` itself.
"""
from __future__ import annotations

import numpy as np

COUNTER_GENERATOR = "splitmix64-counter-ziggurat"
BIT_GENERATOR = "SFC64"  # `stream`: numpy Generators (no solver draws its noise with them)


def seed_sequence(seed, spawn_key=()):
    """The SeedSequence of `seed` and `spawn_key` (tuple of ints)."""
    return np.random.SeedSequence(seed, spawn_key=tuple(int(k) for k in spawn_key))


def stream(seed, spawn_key=()):
    """Generator for `seed`; `spawn_key` (tuple of ints) selects an independent child."""
    return np.random.Generator(np.random.SFC64(seed_sequence(seed, spawn_key)))


def counter_keys(seed, spawn_key=()):
    """The two uint64 keys of a run's counter-based noise: the first for the noise of
    every step, the second for draws outside the step sequence (the mesh's R_0, the
    spectral harmonic initial state), so that no two uses share a stream position."""
    return seed_sequence(seed, spawn_key).generate_state(2, np.uint64)


def describe_stream(seed, spawn_key=()):
    """What a run file records about its stream (enough to rebuild it)."""
    return {"generator": COUNTER_GENERATOR, "seed_sequence": "numpy.random.SeedSequence",
            "keys": "SeedSequence(entropy, spawn_key).generate_state(2, uint64)",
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


# numpy Generator state as JSON: spectral checkpoints of earlier oddmem versions store the SFC64
# state of their noise this way (SpectralSolver.set_state reads them)
def rng_state_to_json(rng):
    """The generator's state as plain JSON data."""
    return _plain(rng.bit_generator.state)


def rng_state_from_json(rng, state):
    """Restore a state from `rng_state_to_json` (bitwise continuation)."""
    rng.bit_generator.state = _restore(state)
