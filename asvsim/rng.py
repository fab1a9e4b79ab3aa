"""Random streams: one independent numpy Generator per (seed, vessel, purpose).

A scenario seed fixes a whole run bit for bit, and vessel i's stream does not depend on how
many vessels run beside it: each stream is a SeedSequence keyed by (vessel index, purpose).
"""

from __future__ import annotations

import numpy as np

STREAMS: dict[str, int] = {
    "environment": 0,
    "magnetometer": 1,
    "attitude": 2,
    "gnss": 3,
    "world": 4,
    "navigation": 5,
    "mission": 6,
    "env": 7,
}


def stream(seed: int, vessel: int, purpose: str) -> np.random.Generator:
    """The Generator for ``purpose`` of vessel ``vessel`` under scenario seed ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(vessel), STREAMS[purpose])))
