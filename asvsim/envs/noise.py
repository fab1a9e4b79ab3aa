"""Counter-based Gaussian noise for the numba step kernels.

Drawing from N separate ``numpy.random.Generator`` objects inside a batched step would cost a
Python call per environment. Instead each environment draws one 64-bit key from its own
Generator at reset (so the stream is fixed by that environment's seed and does not depend on
how many environments run beside it) and the kernel turns (key, counter) into standard normal
deviates: SplitMix64 hashing of the counter gives two uniforms, Box-Muller one normal.
"""

from __future__ import annotations

import math

import numpy as np

from asvsim.jit import kernel

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TWO = np.uint64(2)
_ONE = np.uint64(1)
_INV_2_53 = 1.0 / 9007199254740992.0


@kernel(inline="always")
def splitmix64(z):
    """SplitMix64 finaliser of a uint64 (a bijective, well-mixed hash)."""
    z = z + _GOLDEN
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@kernel
def normal_at(key, counter):
    """Standard normal deviate number ``counter`` (uint64) of the stream ``key`` (uint64)."""
    a = splitmix64(key ^ splitmix64(_TWO * counter))
    b = splitmix64(key ^ splitmix64(_TWO * counter + _ONE))
    u1 = (float(a >> _S11) + 0.5) * _INV_2_53  # (0, 1): log is finite
    u2 = float(b >> _S11) * _INV_2_53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def draw_key(rng: np.random.Generator) -> np.uint64:
    """A fresh stream key from ``rng``."""
    return np.uint64(rng.integers(0, 2**63 - 1, dtype=np.int64))
