"""Counter-based random streams: R runs draw their replay indices and exploration uniforms together, without a
Python loop over runs, and a checkpoint needs only the counter. Every run's streams derive from its seed alone.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from famula_lib.checks import check_int

__all__ = ["CounterStreams", "run_stream_seeds"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix64(z: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser on uint64 arrays (wrapping arithmetic)."""
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


class CounterStreams:
    """R counter-based random streams: number k of run r's stream is ``splitmix64(key_r + (k + 1) * golden)``,
    53 bits of it as a double in [0, 1). All runs draw together (same counter), without a loop over runs; the state is
    the counter alone.
    """

    def __init__(self, keys: Sequence[int]) -> None:
        self.keys = np.asarray([int(k) & 0xFFFFFFFFFFFFFFFF for k in keys], dtype=np.uint64)
        self.counter = 0

    def uniforms(self, n: int) -> np.ndarray:
        """The next ``n`` numbers of every stream, ``(R, n)`` float64 in [0, 1)."""
        k = np.arange(self.counter + 1, self.counter + 1 + n, dtype=np.uint64)
        self.counter += n
        with np.errstate(over="ignore"):
            x = _mix64(self.keys[:, None] + k[None, :] * _GOLDEN)
        return (x >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def run_stream_seeds(seed: int) -> dict[str, int]:
    """The independent seeds of one run's streams, derived from the run's seed alone."""
    check_int(seed, "a run's seed", 0)
    words = np.random.SeedSequence(int(seed)).generate_state(4, dtype=np.uint64)
    return {
        "init": int(words[0]) & 0x7FFFFFFFFFFFFFFF,
        "dropout": int(words[1]) & 0x7FFFFFFFFFFFFFFF,
        "replay": int(words[2]),
        "explore": int(words[3]),
    }
