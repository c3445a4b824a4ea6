"""What the experiments record of the clock table's episodes: the trainer's recorder for the clock.

The learner knows no clock (:mod:`famula_lib.learner.recording` says what it tells a recorder); this module reads what
the clock table reports in ``info`` (:mod:`famula_lib.world.env`) and turns each training episode of R runs into its
readings:

* ``scores`` ``(R,)``: the paper's score, the percentage of the episode's steps in which a hand moved
  (``info["moving"]``), by :func:`famula_lib.world.env.episode_score` -- the one place the score is computed;
* ``positions`` ``(R, B, B)`` int: visits of the fingertip (``info["fingertip_position"]``, m) to the cells of a
  ``B x B`` grid over the operating area (``info["area_size"]``, m), ``B`` = :data:`POSITION_BINS`, one count per
  state acted in;
* ``entropy_near`` and ``entropy_far`` ``(R,)``: the mean eq. 11 entropy of the Q-values in the states acted in with
  the fingertip's rim near a hand (``info["near_hand"]``, within :data:`famula_lib.world.env.NEAR_HAND`), and in all
  others (nan where there was none).

A greedy evaluation episode has its score alone. An environment whose ``info`` lacks the position or the near-hand
flag (a toy environment) gets its score alone too.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from famula_lib.world.env import episode_score

__all__ = ["POSITION_BINS", "ClockRecorder", "position_cell"]

POSITION_BINS = 8  # the fingertip-position histogram is POSITION_BINS x POSITION_BINS cells over the operating area


def position_cell(position: Sequence[float], scale: tuple[float, float], bins: int = POSITION_BINS) -> tuple[int, int]:
    """The grid cell ``(ix, iy)`` of a fingertip ``position`` (x, y in m), ``scale`` = (bins / width, bins / height) in
    cells per m; a position on or beyond the area's edge falls into the edge's cell."""
    x, y = position
    return min(max(int(x * scale[0]), 0), bins - 1), min(max(int(y * scale[1]), 0), bins - 1)


class ClockRecorder:
    """The clock table's recorder (the protocol of :class:`famula_lib.learner.recording.Recorder`): a trainer of R runs
    on the clock table is given one, and every record of the experiments holds its readings (module docstring)."""

    def __init__(self) -> None:
        self._infos: list[dict] = []
        self._moving: list[list[bool]] = []
        self._greedy = False
        self._tracked = False

    def begin(self, infos: Sequence[dict], greedy: bool = False) -> None:
        n = len(infos)
        self._infos = [dict(info) for info in infos]  # the info of the state each run acts in next
        self._moving = [[] for _ in range(n)]
        self._greedy = bool(greedy)
        self._tracked = not greedy and all("fingertip_position" in i and "near_hand" in i for i in self._infos)
        if self._tracked:
            width, height = self._infos[0]["area_size"]
            self._scale = (POSITION_BINS / width, POSITION_BINS / height)
            self._positions = np.zeros((n, POSITION_BINS, POSITION_BINS), dtype=np.int64)
            self._near = np.zeros(n, dtype=bool)
            self._near_sum, self._near_n = np.zeros(n), np.zeros(n)
            self._far_sum, self._far_n = np.zeros(n), np.zeros(n)

    def act(self, entropy: np.ndarray) -> None:
        """Where the fingertip is, and whether it is near a hand, in the state acted in; its Q-entropy near or far."""
        if not self._tracked:
            return
        positions, near = self._positions, self._near
        for i, info in enumerate(self._infos):
            positions[i][position_cell(info["fingertip_position"], self._scale)] += 1
            near[i] = info["near_hand"]
        self._near_sum += np.where(near, entropy, 0.0)
        self._near_n += near
        self._far_sum += np.where(near, 0.0, entropy)
        self._far_n += ~near

    def step(self, index: int, info: dict, terminated: bool, truncated: bool) -> None:
        self._infos[index] = info
        self._moving[index].append(bool(info.get("moving", False)))

    def restart(self, index: int, info: dict) -> None:
        self._infos[index] = dict(info)

    def end(self) -> dict[str, np.ndarray]:
        readings = {"scores": np.array([episode_score(m) for m in self._moving], dtype=np.float64)}
        if self._tracked:
            with np.errstate(invalid="ignore", divide="ignore"):
                readings["positions"] = self._positions
                readings["entropy_near"] = np.where(self._near_n > 0, self._near_sum / np.maximum(self._near_n, 1),
                                                    np.nan)
                readings["entropy_far"] = np.where(self._far_n > 0, self._far_sum / np.maximum(self._far_n, 1),
                                                   np.nan)
        return readings
