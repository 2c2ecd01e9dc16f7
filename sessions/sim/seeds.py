"""The simulator's random streams: ``numpy.random.default_rng([seed, TAG])``, one tag per purpose.

The same seed number can serve the corridor, the survey, the person and the walk without coupling them.
"""

from __future__ import annotations

import numpy as np

# Seed-stream tags: default_rng([seed, TAG]) keeps the purposes independent for the same seed.
TAG_CORRIDOR = 0x636F72
TAG_SURVEY = 0x737572
TAG_PERSON = 0x706572
TAG_WALK = 0x77616C


def rng_for(seed_or_rng: int | np.random.Generator, tag: int) -> np.random.Generator:
    """The stream for ``tag`` drawn from an integer seed; a Generator passed in is used as it is."""
    if isinstance(seed_or_rng, np.random.Generator):
        return seed_or_rng
    return np.random.default_rng([int(seed_or_rng), tag])


__all__ = ["TAG_CORRIDOR", "TAG_PERSON", "TAG_SURVEY", "TAG_WALK", "rng_for"]
