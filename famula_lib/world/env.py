"""The clock table of Section II as a Gymnasium environment, ``famula/ClockTable-v0`` (:data:`famula_lib.ENV_ID`,
registered by ``import famula_lib``).

* **Actions** (Section II-A), ``Discrete(6)``: actions 0..4 accelerate the fingertip with the force
  ``ClockParams.fingertip_force`` towards 0, 72, 144, 216 and 288 degrees; action 5 does nothing.
* **Observations** (Section II-B and eq. 8): a star-shaped scan of ``n_rays`` distances (m) from the fingertip's rim to
  the first hand or boundary, rays at angles 2 pi k / n_rays; the observation is the previous and the current scan
  concatenated, ``s_t = o_{t-1} (+) o_t``, a float32 vector of length ``2 * n_rays``. At reset ``o_{-1} = o_0``.
  The paper says 10 rays in Fig. 2 and 5 in Fig. 3 (whose 10 inputs are 2 frames x 5 rays); we take 5 by default.
* **Episodes**: ``max_steps`` = 1500 time-steps of ``ClockParams.step_duration`` seconds, ended by truncation.
* **Rewards**: see :mod:`famula_lib.world.rewards`; the ``rewards`` argument switches terms on.
* **Score** (Section V): :func:`episode_score`, the percentage of an episode's steps in which a hand moved.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from famula_lib.checks import check_int
from famula_lib.world.clock import ClockParams, ClockWorld
from famula_lib.world.render import render_scene
from famula_lib.world.rewards import REWARD_TERMS, RewardEvents, RewardParams, normalise_terms, reward_from_events

__all__ = ["ACTION_ANGLES_DEG", "NOTHING", "N_ACTIONS", "ClockTableEnv", "episode_score"]

ACTION_ANGLES_DEG: tuple[int, ...] = (0, 72, 144, 216, 288)  # Section II-A, "5 equally partitioned directions"
NOTHING = 5  # the sixth action "does nothing"
N_ACTIONS = 6
_RESET_OPTIONS = frozenset({"fingertip_position", "hand_angles"})
_START_CLEARANCE = 0.01  # m; a random start keeps the fingertip at least this far from either hand
NEAR_HAND = 0.03  # m; a state is "opportunistic" (Section V-C) when the fingertip's rim is this close to a hand


def episode_score(moving: Iterable[bool] | np.ndarray) -> float:
    """The paper's score: the percentage (0..100) of an episode's time-steps in which a clock hand moved."""
    flags = np.asarray(list(moving) if not isinstance(moving, np.ndarray) else moving, dtype=bool)
    if flags.ndim != 1 or flags.size == 0:
        raise ValueError(f"episode_score needs a non-empty 1-d sequence of per-step flags, got shape {flags.shape}")
    return float(100.0 * flags.mean())


class ClockTableEnv(gym.Env):
    """A fingertip on a table with a toy clock; the task is to keep the clock's hands moving.

    Args:
        n_rays: rays per distance scan (>= 1); the observation has ``2 * n_rays`` entries.
        rewards: which reward signals are on, any of ``("goal", "tutoring", "penalty")``.
        max_steps: time-steps per episode (the paper: 1500).
        params: the physical world's constants (:class:`~famula_lib.world.clock.ClockParams`).
        reward_params: magnitudes and definitions of the rewards (:class:`~famula_lib.world.rewards.RewardParams`).
        render_mode: ``None`` or ``"rgb_array"`` (the scene with the scan rays drawn).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(
        self,
        n_rays: int = 5,
        rewards: Sequence[str] | str = REWARD_TERMS,
        max_steps: int = 1500,
        params: ClockParams | None = None,
        reward_params: RewardParams | None = None,
        render_mode: str | None = None,
    ) -> None:
        check_int(n_rays, "n_rays", 1)
        check_int(max_steps, "max_steps", 1)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.n_rays = int(n_rays)
        self.max_steps = int(max_steps)
        self.reward_terms = normalise_terms(rewards)
        self.params = params if params is not None else ClockParams()
        self.reward_params = reward_params if reward_params is not None else RewardParams()
        self.render_mode = render_mode
        self.world = ClockWorld(self.params)
        p = self.params
        self.max_distance = float(math.hypot(p.area_width, p.area_height))
        self.action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = spaces.Box(0.0, self.max_distance, shape=(2 * self.n_rays,), dtype=np.float32)
        f = p.fingertip_force
        self._forces = [(f * math.cos(math.radians(a)), f * math.sin(math.radians(a))) for a in ACTION_ANGLES_DEG]
        self._forces.append((0.0, 0.0))
        self._scan = np.zeros(self.n_rays, dtype=np.float32)
        self._steps = 0
        self._stall_count = 0
        self._gaps = (0.0, 0.0)

    # ------------------------------------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode. ``options`` may hold ``fingertip_position`` (x, y in m) and ``hand_angles`` (long, short,
        in rad); what it leaves out is drawn from ``self.np_random``: hand angles uniform on [0, 2 pi), the fingertip
        uniform over the operating area at least 1 cm from either hand."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - _RESET_OPTIONS
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; valid options are {sorted(_RESET_OPTIONS)}")
        rng = self.np_random
        angles = options.get("hand_angles")
        if angles is None:
            angles = tuple(float(a) for a in rng.uniform(0.0, 2 * math.pi, size=2))
        elif len(angles) != 2:
            raise ValueError(f"hand_angles must be (long, short) in radians, got {angles!r}")
        position = options.get("fingertip_position")
        if position is not None:
            if len(position) != 2:
                raise ValueError(f"fingertip_position must be (x, y) in metres, got {position!r}")
            self.world.reset(position, angles)
        else:
            self._reset_random_fingertip(angles)
        self._steps = 0
        self._stall_count = 0
        self._gaps = (self.world.surface_distance_to_hand(0), self.world.surface_distance_to_hand(1))
        self._scan = self.world.scan(self.n_rays)
        obs = np.concatenate((self._scan, self._scan))
        return obs, {"moving": False, "active": False, **self._where()}

    def _where(self) -> dict[str, Any]:
        """Where the fingertip is (m), the area's size (m), and whether its rim is within ``NEAR_HAND`` of a hand:
        what the experiments record of each state (visit histograms; Q-entropy near and far from the hands)."""
        p = self.params
        return {"fingertip_position": tuple(self.world.fingertip.position), "area_size": (p.area_width, p.area_height),
                "near_hand": bool(min(self._gaps) < NEAR_HAND)}

    def _reset_random_fingertip(self, angles: tuple[float, float]) -> None:
        p, rng = self.params, self.np_random
        margin = p.fingertip_radius + p.wall_radius
        for _ in range(1000):
            xy = (rng.uniform(margin, p.area_width - margin), rng.uniform(margin, p.area_height - margin))
            try:
                self.world.reset(xy, angles)
            except ValueError:  # the draw overlaps a hand
                continue
            if min(self.world.surface_distance_to_hand(0), self.world.surface_distance_to_hand(1)) > _START_CLEARANCE:
                return
        raise RuntimeError("could not place the fingertip off the clock in 1000 draws")  # pragma: no cover

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance one time-step. ``action`` is an integer 0..5 (see the module docstring)."""
        if isinstance(action, np.ndarray) and action.shape == ():
            action = action.item()
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            raise TypeError(f"action must be an integer in 0..{N_ACTIONS - 1}, got {action!r} ({type(action).__name__})")
        if not 0 <= action < N_ACTIONS:
            raise ValueError(f"action must be an integer in 0..{N_ACTIONS - 1}, got {action}")
        world, rp = self.world, self.reward_params
        physics = world.advance(self._forces[action])
        self._steps += 1

        gaps = (world.surface_distance_to_hand(0), world.surface_distance_to_hand(1))
        towards = (self._gaps[0] - gaps[0] > rp.towards_min_approach) or (
            self._gaps[1] - gaps[1] > rp.towards_min_approach
        )
        self._gaps = gaps
        self._stall_count = self._stall_count + 1 if world.fingertip_speed < rp.stall_speed else 0
        coin = bool(self.np_random.random() < rp.tutoring_probability)
        moving = physics.hand_moving[0] or physics.hand_moving[1]
        tol = self.params.contact_tolerance
        active = (physics.hand_moving[0] and gaps[0] <= tol) or (physics.hand_moving[1] and gaps[1] <= tol)
        events = RewardEvents(moving, towards, coin, physics.pushed_boundary, self._stall_count > rp.stall_steps)
        reward, fired = reward_from_events(events, self.reward_terms, rp)

        previous = self._scan
        self._scan = world.scan(self.n_rays)
        obs = np.concatenate((previous, self._scan))
        info = {"moving": moving, "active": active, "hand_moving": physics.hand_moving, **fired, **self._where()}
        return obs, reward, False, self._steps >= self.max_steps, info

    def render(self) -> np.ndarray | None:
        """The scene as an RGB image (H, W, 3) uint8 with the current scan's rays drawn, for ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' to gymnasium.make")
            return None
        return render_scene(self.world, self._scan)
