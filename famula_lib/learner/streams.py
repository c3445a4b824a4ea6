"""Every seed of a run, and the counter-based random streams drawn from them.

**Seeds.** Run ``run_id`` of a setting trained with ``seed`` gets its own seed ``run_seed(seed, run_id)`` for the
agent's streams, and its environment is reset at the start of episode e with ``env_seed(seed, run_id, e)`` (a greedy
evaluation episode with its own ``eval_seed``). So run 7 of a batch of 25 is the same run as run 7 trained alone, and
every episode starts from a state that depends only on (seed, run, episode). Both learners (the reference loop and the
lock-step trainer) take their seeds from here.

**Streams.** R runs draw their replay indices and exploration uniforms together, without a Python loop over runs, and
a checkpoint needs only the counter. Every run's streams derive from its seed alone (:func:`run_stream_seeds`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from famula_lib.checks import check_int

__all__ = ["CounterStreams", "env_seed", "eval_seed", "run_seed", "run_stream_seeds"]

_STREAM_AGENT, _STREAM_ENV, _STREAM_EVAL = 0, 1, 2

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _derive(seed: int, *key: int) -> int:
    check_int(seed, "seed", 0)
    return int(np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key)).generate_state(1)[0])


def run_seed(seed: int, run_id: int) -> int:
    """The seed of run ``run_id``'s agent (weights, replay, exploration, dropout streams)."""
    return _derive(seed, run_id, _STREAM_AGENT)


def env_seed(seed: int, run_id: int, episode: int, reset: int = 0) -> int:
    """The reset seed of run ``run_id``'s environment at training episode ``episode`` (``reset`` > 0 for the k-th
    reset within the episode of an environment whose own episodes end earlier, such as setting the clock)."""
    return _derive(seed, run_id, _STREAM_ENV, episode, reset)


def eval_seed(seed: int, run_id: int, episode: int) -> int:
    """The reset seed of run ``run_id``'s greedy evaluation episode after training episode ``episode``."""
    return _derive(seed, run_id, _STREAM_EVAL, episode, 0)  # the key's 0: the first (and only) reset of the episode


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
