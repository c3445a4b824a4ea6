"""What a learner tells the task about the episodes it runs: the recorder (Stable-Baselines3's callbacks are the model).

The learner knows an environment only through Gymnasium's API (``reset``, ``step``, ``action_space``); what an
episode *means* -- the paper's score, where the fingertip went, whether it was near a hand -- is the task's, read from
the environment's ``info`` by a recorder that the task's side supplies (the clock table's:
:class:`famula_lib.world.recording.ClockRecorder`). Both learners call it at the same points:

* ``begin(infos, greedy)``: a block of steps starts (one per run: a training episode, or with ``greedy`` a greedy
  evaluation episode); ``infos`` are the runs' ``reset`` infos, in the order of the runs;
* ``act(entropy)``: before each training step, the eq. 11 entropy of each run's Q-values in the state acted in
  (``(R,)`` float32);
* ``step(index, info, terminated, truncated)``: after run ``index``'s environment step;
* ``restart(index, info)``: run ``index``'s environment was reset within the block (its own episode ended first);
* ``end()``: the block is over; returns its readings, each an array with one entry per run along its first axis.
  ``"scores"``, if present, is the task's score of the block (the trainer's ``EpisodeRecord.scores``, or
  ``greedy_scores`` for a greedy block); the others are kept as they are (``EpisodeRecord.readings``).

:class:`Recorder` is that protocol with nothing recorded: subclass it, or write any object with these methods (the
world's recorder does, so that the world and the learner know nothing of each other).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["Recorder"]


class Recorder:
    """The recorder protocol (module docstring), recording nothing: its ``end`` returns no readings."""

    def begin(self, infos: Sequence[dict], greedy: bool = False) -> None:
        """A block of steps starts; ``infos``: the runs' reset infos."""

    def act(self, entropy: np.ndarray) -> None:
        """Before a training step: the eq. 11 entropy ``(R,)`` of each run's Q-values in the state acted in."""

    def step(self, index: int, info: dict, terminated: bool, truncated: bool) -> None:
        """After run ``index``'s environment step."""

    def restart(self, index: int, info: dict) -> None:
        """Run ``index``'s environment was reset within the block; ``info``: its reset info."""

    def end(self) -> dict[str, np.ndarray]:
        """The block's readings, one entry per run each (``"scores"``: the task's score)."""
        return {}
