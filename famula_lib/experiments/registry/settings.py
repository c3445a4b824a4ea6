"""Settings and protocols of Section V: what to train, and how much of it.

A *profile* names the size of a protocol. It is data, not a code path: every notebook and command takes a profile
name and reads its sizes from :data:`PROFILES`.

* ``smoke``: seconds; what the tests and nbval run.
* ``quick``: minutes; the notebooks' defaults for reading, training the first world small.
* ``teach``: minutes; the profile that shows learning: notebooks 05-07 train every setting small in the world where
  the learner learns fast, with the long memory (:data:`TEACH`; ``make reproduce PROFILE=teach``).
* ``full``: the paper's protocol, "each experiment 25 times", "100 episodes", "1500 time-steps".
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass

from famula_lib.checks import check_int
from famula_lib.experiments.registry.multiverse_plan import C2_C3_RUNS
from famula_lib.experiments.registry.trust_plan import rung_variants
from famula_lib.experiments.registry.worlds import clock_env_factory, clock_env_kwargs, get_world
from famula_lib.learner.config import DQNConfig

__all__ = [
    "BEST", "LONG_REPLAY", "PAPER_SETTINGS", "PROFILES", "SCRATCH_PROFILES", "SENSITIVITY_PROFILE", "SETTINGS", "TEACH", "TUNED",
    "VARIANTS", "Protocol", "Setting", "Teach", "get_protocol", "get_setting", "records_profile", "settings_for",
    "variant_setting",
]


@dataclass(frozen=True)
class Protocol:
    """How much to run: runs (independent seeds) x episodes x steps per episode, and the calibration's size."""

    name: str
    runs: int  # independent training runs per setting (the paper: 25)
    episodes: int  # training episodes per run (the paper: 100)
    steps_per_episode: int  # time-steps per episode (the paper: 1500)
    calibration_episodes: int  # episodes of the random and scripted reference policies (notebook 01)

    def __post_init__(self) -> None:
        for name in ("runs", "episodes", "steps_per_episode", "calibration_episodes"):
            value = getattr(self, name)
            check_int(value, f"Protocol.{name}", 1)


PROFILES: dict[str, Protocol] = {
    "smoke": Protocol("smoke", runs=2, episodes=2, steps_per_episode=100, calibration_episodes=2),
    "quick": Protocol("quick", runs=5, episodes=10, steps_per_episode=1500, calibration_episodes=5),
    # the profile that shows learning (TEACH: where and with which learner it trains): 2 runs x 12 episodes
    "teach": Protocol("teach", runs=2, episodes=12, steps_per_episode=1500, calibration_episodes=2),
    "full": Protocol("full", runs=25, episodes=100, steps_per_episode=1500, calibration_episodes=25),
    # the hyperparameter search (famula_lib/experiments/studies/search.py) and the sensitivity study: smaller, on their own seeds
    "search": Protocol("search", runs=6, episodes=15, steps_per_episode=1500, calibration_episodes=5),
    "sensitivity": Protocol("sensitivity", runs=6, episodes=12, steps_per_episode=1500, calibration_episodes=5),
    # the learnability map (notebook 04), on its own seed (MAP_SEED): every point first, the longer one where needed
    "map": Protocol("map", runs=4, episodes=40, steps_per_episode=1500, calibration_episodes=8),
    "map_long": Protocol("map_long", runs=8, episodes=100, steps_per_episode=1500, calibration_episodes=8),
    # the sensitivity study in the chosen world (issue 8: at least 8 runs x 100 episodes)
    "sensitivity_long": Protocol("sensitivity_long", runs=8, episodes=100, steps_per_episode=1500,
                                 calibration_episodes=8),
    # issue "trust": the ladder's rungs (registry/trust_plan.py), and issue "robust": the multiverse's points
    # (registry/multiverse_plan.py): 10 runs x 100 episodes each, fixed before their records
    "trust": Protocol("trust", runs=10, episodes=100, steps_per_episode=1500, calibration_episodes=10),
    "multiverse": Protocol("multiverse", runs=10, episodes=100, steps_per_episode=1500, calibration_episodes=10),
}
SENSITIVITY_PROFILE: dict[str, str] = {"full": "sensitivity", "quick": "smoke", "smoke": "smoke"}
"""The (smaller) profile of the sensitivity study that goes with a main profile."""

SCRATCH_PROFILES: frozenset[str] = frozenset({"smoke", "quick", "teach"})
"""Profiles whose records a reader makes and git ignores (``.gitignore``): never part of the committed reproduction."""


@dataclass(frozen=True)
class Teach:
    """Where the ``teach`` profile trains the section notebooks' settings (05-07), and with which learner: the
    world and the variant of :data:`VARIANTS` (the learner's changes to the paper's)."""

    world: str
    variant: str
    reason: str


TEACH = Teach("drive_100mN", "teach",
              "the learnability map's fastest learner (notebook 04), the world of notebook 03's reference run, with "
              "the long memory under which the paper's levels appear and the temperature annealed over 5 episodes "
              "instead of 10: the curves leave the random policy's band (about 20 % there) for good from episode 4-10 (dropout's never)")
"""The ``teach`` profile's world and learner (:class:`Teach`)."""


def records_profile(profile: str) -> str:
    """The profile whose records a notebook reads for the tables that it does not train at ``profile``: ``full`` for
    ``teach`` (which trains only :data:`TEACH`'s small records and reads the committed ones beside them), else
    ``profile`` itself. An unknown profile lists the valid ones."""
    get_protocol(profile)
    return "full" if profile == "teach" else profile


def get_protocol(profile: str) -> Protocol:
    """The protocol of a profile name; an unknown name lists the valid ones."""
    try:
        return PROFILES[profile]
    except KeyError:
        raise ValueError(f"unknown profile {profile!r}; valid profiles are {sorted(PROFILES)}") from None


@dataclass(frozen=True)
class Setting:
    """What to train: the reward signals, and the learner's hyperparameters as changes to ``DQNConfig()``.

    ``learner=False`` is the uniformly random policy, the baseline that learns nothing.
    """

    name: str
    label: str  # the method's name in Table I
    rewards: tuple[str, ...] = ("goal", "tutoring", "penalty")
    dqn: tuple[tuple[str, object], ...] = ()  # (field, value) pairs applied to DQNConfig()
    n_rays: int = 5
    learner: bool = True
    paper: tuple[float, float, float] | None = None  # Table I: (score_max, score_avg, sigma_avg)

    def config(self, **overrides):
        """The DQNConfig of this setting (``overrides`` first applied, then the setting's own changes win)."""
        return DQNConfig().replace(**{**overrides, **dict(self.dqn)})

    def env_kwargs(self, world: str, steps_per_episode: int, **extra) -> dict:
        """The clock table's keyword arguments for this setting (its rays and rewards) in the registered ``world``,
        episodes of ``steps_per_episode`` steps (:func:`famula_lib.experiments.registry.worlds.clock_env_kwargs`)."""
        return clock_env_kwargs(world, steps_per_episode, n_rays=self.n_rays, rewards=self.rewards, **extra)

    def env_factory(self, world: str, steps_per_episode: int, **extra) -> Callable[[], object]:
        """``() -> ClockTableEnv`` of :meth:`env_kwargs`: what a trainer of this setting is given."""
        return clock_env_factory(world, steps_per_episode, n_rays=self.n_rays, rewards=self.rewards, **extra)

    def make_env(self, world: str, steps_per_episode: int, **extra):
        """One :class:`~famula_lib.world.env.ClockTableEnv` of :meth:`env_kwargs` (``extra``: e.g. ``render_mode``)."""
        return self.env_factory(world, steps_per_episode, **extra)()

    def with_dqn(self, name: str | None = None, **changes) -> Setting:
        """A variant with more DQNConfig changes (used by the sensitivity study and the hyperparameter search)."""
        merged = {**dict(self.dqn), **changes}
        return Setting(name or self.name, self.label, self.rewards, tuple(sorted(merged.items())), self.n_rays,
                       self.learner, self.paper)

    def fingerprint(self) -> str:
        """A short hash of everything that defines the setting (records made under another one are never mixed in)."""
        blob = json.dumps({k: v for k, v in asdict(self).items() if k not in ("label", "paper")}, sort_keys=True,
                          default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:12]


TUNED: tuple[tuple[str, object], ...] = (("train_frequency", 4),)
"""The learner's open choices as set after the hyperparameter search (``python -m famula_lib.experiments.studies.search``; results in
``results/search/summary.json`` and ``paper_results.md``), shared by every learning setting. No candidate of the
search learned beyond the random policy within its 15 episodes, so the search could not rank them; we kept
DQNConfig's defaults and one update every 4 environment steps (as in Mnih et al. 2015), the largest of the searched
train frequencies, which is what fits the full protocol into the time budget of this machine."""

_ALL = ("goal", "tutoring", "penalty")
BEST = "goal_tutoring_penalty"
"""The paper's best configuration (the bold rows of Table I): all rewards, Boltzmann exploration, L1."""

SETTINGS: dict[str, Setting] = {
    s.name: s
    for s in (
        Setting("goal", "Goal derived reward", ("goal",), TUNED, paper=(47, 38, 4.0)),
        Setting("goal_tutoring", "Goal derived + tutoring", ("goal", "tutoring"), TUNED, paper=(69, 53, 6.8)),
        Setting(BEST, "Goal derived + tutoring + penalty (Boltzmann, L1)", _ALL, TUNED, paper=(65, 59, 3.16)),
        Setting("epsilon_greedy", "epsilon-greedy exploration", _ALL, (*TUNED, ("exploration", "epsilon_greedy")),
                paper=(46, 39, 3.5)),
        Setting("no_regularization", "No regularization", _ALL, (*TUNED, ("regularisation", "none")),
                paper=(60, 53, 7.4)),
        Setting("l2", "L2 regularization", _ALL, (*TUNED, ("regularisation", "l2"))),
        Setting("dropout", "Dropout (rho = .5)", _ALL, (*TUNED, ("regularisation", "dropout")), paper=(10, 5, 1.8)),
        Setting("random", "Random policy (no learning)", _ALL, learner=False),
    )
}
"""The paper's settings under stable names. Each differs from the best configuration in one respect only."""


PAPER_SETTINGS: dict[str, Setting] = {
    n: Setting(s.name, s.label, s.rewards, tuple(kv for kv in s.dqn if kv not in TUNED), s.n_rays, s.learner, s.paper)
    for n, s in SETTINGS.items()
}
"""The same settings with the paper's literal learner: one update per environment step (DQN's usual reading; the
paper gives no other train frequency). The learner of the learnability map and of Table I in every world but
``plausible``, whose committed Table I was measured with one update every 4 steps (:data:`SETTINGS`)."""


def settings_for(world: str = "plausible") -> dict[str, Setting]:
    """The registry of settings used in ``world``: :data:`SETTINGS` in ``plausible`` (the committed first Table I,
    one update every 4 steps), :data:`PAPER_SETTINGS` everywhere else."""
    get_world(world)
    return SETTINGS if world == "plausible" else PAPER_SETTINGS


def get_setting(name: str, world: str = "plausible") -> Setting:
    """The registered setting of a name (in ``world``'s registry); an unknown name lists the valid ones."""
    registry = settings_for(world)
    try:
        return registry[name]
    except KeyError:
        raise ValueError(f"unknown setting {name!r}; valid settings are {sorted(registry)}") from None


# --------------------------------------------------------------------------------------------------- sensitivity
LONG_REPLAY = 100_000
"""The long memory: a replay of the last 100,000 transitions instead of the paper's 1500 (variant ``replay100k``, a
named deviation from the paper). The reports name it by this constant, never typed."""

VARIANTS: dict[str, dict] = {
    "faithful": {},  # the paper's reading: replay of the last 1500 transitions
    "replay100k": {"replay_capacity": LONG_REPLAY},  # an open choice that a pilot found to change learning most
    "tf4": {"train_frequency": 4},  # one update every 4 steps (the first Table I's learner), for the map
    # the memory axis (issue "answer", item 8): between the paper's 1500 and the 100,000 of Table I at the paper's scale
    "replay5k": {"replay_capacity": 5_000},
    "replay15k": {"replay_capacity": 15_000},
    "replay50k": {"replay_capacity": 50_000},
    # the teach profile's learner (TEACH): the long memory, and Boltzmann's temperature annealed over 5 episodes
    "teach": {"replay_capacity": LONG_REPLAY, "anneal_episodes": 5.0},
    # issue "trust": the ladder's rungs 0-3 (trust_sb3 = our learner configured as SB3's DQN; registry/trust_plan.py)
    **rung_variants(),
    # issue "robust": C2 and C3 on networks that learn (the best setting's twins at replay 100,000)
    **C2_C3_RUNS,
}
"""The open choices whose effect on the claims the sensitivity study measures (profile ``sensitivity``)."""


def variant_setting(name: str, variant: str, world: str = "plausible") -> Setting:
    """A registered setting under one of :data:`VARIANTS` (``faithful`` is the setting itself)."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; valid variants are {sorted(VARIANTS)}")
    base = get_setting(name, world)
    if not VARIANTS[variant]:
        return base
    return base.with_dqn(name=f"{name}__{variant}", **VARIANTS[variant])
