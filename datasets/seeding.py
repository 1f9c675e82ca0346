"""Seeds of random streams, derived from an experiment seed so that one stream (a simulated
recording, a closed-loop episode, a fold) does not depend on how many other streams are drawn or in
which order. Every seed in the code base comes from one of the two functions here."""

from __future__ import annotations

import hashlib

SEED_STRIDE = 1_000_003  # a prime larger than any weighted index sum, so base seeds do not overlap


def indexed_seed(base_seed: int, *terms: tuple[int, int]) -> int:
    """``base_seed * 1_000_003 + sum(weight * index)`` over ``terms`` = (weight, index) pairs.

    Each stream kind picks its own prime weights (e.g. user x 10_007 + trial x 31), so streams of
    different indices get different seeds; the value is a plain integer for ``numpy.random.default_rng``."""
    return int(base_seed) * SEED_STRIDE + sum(int(w) * int(i) for w, i in terms)


def named_seed(base_seed: int, name: str) -> int:
    """A seed in [0, 2**31 - 1) from the experiment seed and a stream's name (e.g. a fold's name):
    SHA-1 of ``'<seed>:<name>'``, so it is stable across processes and Python's hash seeds."""
    digest = hashlib.sha1(f"{int(base_seed)}:{name}".encode()).digest()
    return int.from_bytes(digest[:4], "little") % (2**31 - 1)
