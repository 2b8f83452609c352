"""Independent, reproducible random streams derived from one experiment seed."""

from __future__ import annotations

import numpy as np

#: every consumer of randomness has its own stream; adding a name never shifts the others
STREAMS = {"errors": 0, "poses": 1, "split": 2, "tracker": 3, "model": 4, "trajectory": 5}


def rng_for(seed: int, stream: str) -> np.random.Generator:
    """``Generator`` for ``stream`` of experiment ``seed`` (``SeedSequence(seed, spawn_key)``)."""
    if stream not in STREAMS:
        raise ValueError(f"unknown random stream {stream!r}; known: {sorted(STREAMS)}")
    if not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(STREAMS[stream],)))


def model_seed(seed: int) -> int:
    """A 32-bit integer seed for estimators (``random_state``) drawn from the model stream."""
    return int(rng_for(seed, "model").integers(0, 2**31 - 1))
