"""Per-env random streams for the numba kernels: one SplitMix64 counter per (env, stream), so env i's draws do not
depend on how many envs run beside it or in what order the threads step them."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0  # 2 ** -53
NEVER = 1 << 62  # "no change in this run" (a geometric run with success probability 0)


def seed_states(seeds: list[int], streams: int) -> np.ndarray:
    """(len(seeds), streams) uint64 start states: env i's from ``SeedSequence(seeds[i])`` alone."""
    return np.stack([np.random.SeedSequence(int(s)).generate_state(streams, np.uint64) for s in seeds])


@njit(cache=True, _nrt=False, inline="always")
def next_u64(state: np.ndarray, k: int) -> np.uint64:
    s = state[k] + _GOLDEN
    state[k] = s
    z = s
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(cache=True, _nrt=False, inline="always")
def uniform(state: np.ndarray, k: int) -> float:
    """A float in [0, 1) with 53 random bits."""
    return float(next_u64(state, k) >> _S11) * _INV53


@njit(cache=True, _nrt=False)
def normal(state: np.ndarray, k: int, mean: float, std: float) -> float:
    """Box-Muller (one of the pair; simplicity over speed: fill times are drawn once per tray)."""
    u1 = 1.0 - uniform(state, k)  # (0, 1]
    u2 = uniform(state, k)
    return mean + std * math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True, _nrt=False)
def exponential(state: np.ndarray, k: int, scale: float) -> float:
    return -math.log(1.0 - uniform(state, k)) * scale


@njit(cache=True, _nrt=False, inline="always")
def geometric(state: np.ndarray, k: int, log_stay: float) -> int:
    """Run length L >= 1 with P(L = l) = stay^(l-1) (1 - stay), given log(stay) (-inf: stay = 0; 0: stay = 1)."""
    if log_stay == 0.0:
        return NEVER
    if log_stay == -np.inf:
        return 1
    u = 1.0 - uniform(state, k)  # (0, 1]
    n = math.floor(math.log(u) / log_stay)
    return 1 + int(min(n, NEVER - 1))


class SplitMixGenerator:
    """One kernel stream in plain Python with the ``numpy.random.Generator`` methods the world and the replay
    source call, drawing exactly what the kernels draw (same bits, same transforms): fed these, the single env
    replays a vector world step for step (``tests/envs/test_vector_streams.py``)."""

    _MASK = (1 << 64) - 1

    def __init__(self, state: int) -> None:
        self.state = int(state)

    def _uniform(self) -> float:
        self.state = (self.state + int(_GOLDEN)) & self._MASK
        z = self.state
        z = ((z ^ (z >> 30)) * int(_MIX1)) & self._MASK
        z = ((z ^ (z >> 27)) * int(_MIX2)) & self._MASK
        return ((z ^ (z >> 31)) >> 11) * _INV53

    def random(self, size: int | None = None) -> float | np.ndarray:
        return self._uniform() if size is None else np.array([self._uniform() for _ in range(int(size))])

    def uniform(self, low: float = 0.0, high: float = 1.0) -> float:
        return low + (high - low) * self._uniform()

    def normal(self, loc: float = 0.0, scale: float = 1.0) -> float:
        u1 = 1.0 - self._uniform()
        u2 = self._uniform()
        return loc + scale * math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)

    def exponential(self, scale: float = 1.0) -> float:
        return -math.log(1.0 - self._uniform()) * scale


class VectorWorldStreams:
    """Stand-in for a single env's ``np_random``: ``spawn(2)`` gives vector world ``seed``'s (world, source)
    streams, which ``TrayDispatchEnv.reset()`` (no seed) hands to its world and observation source."""

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)

    def spawn(self, n: int) -> list[SplitMixGenerator]:
        return [SplitMixGenerator(int(s)) for s in seed_states([self.seed], n)[0]]
