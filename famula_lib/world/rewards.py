"""The reward signals of Section V-A: goal-derived, tutoring and penalty rewards, each switchable.

The paper's words, and where each lives here:

* **Goal-derived reward** (r = 1) "is given every time-step the robot achieves to move a clock hand". A hand moves
  when its mean angular speed over the time-step exceeds ``ClockParams.moving_threshold`` (actively, pushed by the
  fingertip, or passively, coasting on its inertia). This is exactly the per-step event the score counts.
* **Tutoring reward** (r = 0.15) "is given with 10 % chance when the robot moves towards one of the clock hands".
  *Towards* (the paper leaves it open): during the time-step the gap between the fingertip's rim and at least one
  hand's surface shrank by more than ``towards_min_approach`` (default 0.5 mm, i.e. 5 mm/s). The 10 % coin is tossed
  every step from the environment's own random stream, whether or not the fingertip approached, so switching the
  tutoring reward on or off never shifts the other random draws.
* **Penalty rewards**: r = -1 "when the robot tries to leave its operating area": the fingertip touches the boundary
  and the action pushes outwards (its force has a component out of the area); r = -0.15 "when the robot stalls for
  more than 10 time-steps": *stalled* means the fingertip's speed stayed below ``stall_speed`` (default 1 cm/s) for
  more than ``stall_steps`` consecutive time-steps; the penalty is given on every such step until it moves again.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

__all__ = ["REWARD_TERMS", "RewardEvents", "RewardParams", "normalise_terms", "reward_from_events"]

REWARD_TERMS: tuple[str, ...] = ("goal", "tutoring", "penalty")
"""Names of the switchable reward signals, in the paper's order (Table I's first three rows add them up)."""


@dataclass(frozen=True)
class RewardParams:
    """Magnitudes and definitions of the reward signals; the defaults are the paper's numbers (Section V-A)."""

    goal_reward: float = 1.0  # "Goal derived reward with magnitude r = 1"
    tutoring_reward: float = 0.15  # "Tutoring reward (r = 0.15)"
    tutoring_probability: float = 0.1  # "is given with 10% chance"
    towards_min_approach: float = 5e-4  # m per time-step; open choice: what "moves towards a hand" means
    boundary_penalty: float = -1.0  # "tries to leave its operating area on the table (r = -1)"
    stall_penalty: float = -0.15  # "when the robot stalls for more than 10 time-steps (r = -0.15)"
    stall_steps: int = 10  # "more than 10 time-steps"
    stall_speed: float = 0.01  # m/s; open choice: below this fingertip speed the robot counts as stalled

    def __post_init__(self) -> None:
        if not 0.0 <= self.tutoring_probability <= 1.0:
            raise ValueError(f"tutoring_probability must lie in [0, 1], got {self.tutoring_probability}")
        if not isinstance(self.stall_steps, int) or self.stall_steps < 0:
            raise ValueError(f"stall_steps must be an integer >= 0, got {self.stall_steps!r}")
        for name in ("goal_reward", "tutoring_reward", "boundary_penalty", "stall_penalty"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"RewardParams.{name} must be finite")
        if self.towards_min_approach < 0 or self.stall_speed < 0:
            raise ValueError("towards_min_approach and stall_speed must be >= 0")


@dataclass(frozen=True)
class RewardEvents:
    """What happened in one time-step, as far as the rewards care. Computed by the environment."""

    moving: bool  # a clock hand moved (the goal event and the score's event)
    towards_hand: bool  # the fingertip moved towards at least one hand
    tutoring_coin: bool  # the 10 % coin came up this step
    pushed_boundary: bool  # the fingertip pushed against the boundary of the operating area
    stalled: bool  # the fingertip has stalled for more than stall_steps time-steps


def normalise_terms(terms: Iterable[str] | str) -> tuple[str, ...]:
    """Validate a selection of reward terms, returned in canonical order. A bad name lists the valid ones."""
    if isinstance(terms, str):
        terms = (terms,)
    chosen = tuple(terms)
    unknown = [t for t in chosen if t not in REWARD_TERMS]
    if unknown:
        raise ValueError(f"unknown reward term(s) {unknown}; valid terms are {list(REWARD_TERMS)}")
    return tuple(t for t in REWARD_TERMS if t in chosen)


def reward_from_events(
    events: RewardEvents, terms: tuple[str, ...], params: RewardParams
) -> tuple[float, dict[str, bool]]:
    """The scalar reward of one time-step and which reward events fired (only the enabled terms can fire).

    Returns ``(reward, fired)`` where ``fired`` has the keys ``goal``, ``tutoring``, ``boundary_penalty`` and
    ``stall_penalty``.
    """
    goal = "goal" in terms and events.moving
    tutoring = "tutoring" in terms and events.towards_hand and events.tutoring_coin
    penalty = "penalty" in terms
    boundary = penalty and events.pushed_boundary
    stall = penalty and events.stalled
    reward = (
        params.goal_reward * goal
        + params.tutoring_reward * tutoring
        + params.boundary_penalty * boundary
        + params.stall_penalty * stall
    )
    return float(reward), {"goal": goal, "tutoring": tutoring, "boundary_penalty": boundary, "stall_penalty": stall}
