"""Settings and protocols of Section V: what to train, and how much of it.

A *profile* names the size of a protocol. It is data, not a code path: every notebook and command takes a profile
name and reads its sizes from :data:`PROFILES`.

* ``smoke``: seconds; what the tests and nbval run.
* ``quick``: minutes; the notebooks' defaults for reading and teaching.
* ``full``: the paper's protocol, "each experiment 25 times", "100 episodes", "1500 time-steps".
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "BEST", "PROFILES", "SETTINGS", "Protocol", "RecordError", "Setting", "SettingRecords", "get_protocol",
    "get_setting", "load_records", "run_setting",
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
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"Protocol.{name} must be an integer >= 1, got {value!r}")


PROFILES: dict[str, Protocol] = {
    "smoke": Protocol("smoke", runs=2, episodes=2, steps_per_episode=100, calibration_episodes=2),
    "quick": Protocol("quick", runs=5, episodes=10, steps_per_episode=1500, calibration_episodes=5),
    "full": Protocol("full", runs=25, episodes=100, steps_per_episode=1500, calibration_episodes=25),
    # the hyperparameter search (famula_lib/experiments/search.py) and the sensitivity study: smaller, on their own seeds
    "search": Protocol("search", runs=6, episodes=15, steps_per_episode=1500, calibration_episodes=5),
    "sensitivity": Protocol("sensitivity", runs=6, episodes=12, steps_per_episode=1500, calibration_episodes=5),
    # the learnability map (notebook 08), on its own seed (MAP_SEED): every point first, the longer one where needed
    "map": Protocol("map", runs=4, episodes=40, steps_per_episode=1500, calibration_episodes=8),
    "map_long": Protocol("map_long", runs=8, episodes=100, steps_per_episode=1500, calibration_episodes=8),
    # the sensitivity study in the chosen world (issue 8: at least 8 runs x 100 episodes)
    "sensitivity_long": Protocol("sensitivity_long", runs=8, episodes=100, steps_per_episode=1500,
                                 calibration_episodes=8),
}
SENSITIVITY_PROFILE: dict[str, str] = {"full": "sensitivity", "quick": "smoke", "smoke": "smoke"}
"""The (smaller) profile of the sensitivity study that goes with a main profile."""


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
        from famula_lib.learner.config import DQNConfig

        return DQNConfig().replace(**{**overrides, **dict(self.dqn)})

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
"""The learner's open choices as set after the hyperparameter search (``python -m famula_lib.experiments.search``; results in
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
    from famula_lib.experiments.worlds import get_world

    get_world(world)
    return SETTINGS if world == "plausible" else PAPER_SETTINGS


def get_setting(name: str, world: str = "plausible") -> Setting:
    """The registered setting of a name (in ``world``'s registry); an unknown name lists the valid ones."""
    registry = settings_for(world)
    try:
        return registry[name]
    except KeyError:
        raise ValueError(f"unknown setting {name!r}; valid settings are {sorted(registry)}") from None


# --------------------------------------------------------------------------------------------------- running
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
RESULTS_DIR = REPO_ROOT / "results"
CHECKPOINT_DIR = REPO_ROOT / "build" / "checkpoints"
RECORD_ARRAYS = ("scores", "greedy_scores", "returns", "mean_loss", "mean_entropy", "entropy_near", "entropy_far",
                 "positions")


class RecordError(RuntimeError):
    """A record or checkpoint on disk that is corrupt or was made by something else than what is asked for."""


def _identity(setting: Setting, protocol: Protocol, seed: int, world: str = "plausible") -> dict:
    from famula_lib.experiments.worlds import get_world

    return {"setting": setting.name, "fingerprint": setting.fingerprint(), "protocol": asdict(protocol),
            "seed": seed, "world": world, "world_fingerprint": get_world(world).fingerprint()}


def _check_behaviour(path: Path, meta: dict) -> None:
    """A record is current while the code's behaviour fingerprint (its world's part, the learner's, the trainer's)
    equals the one stored with it (:mod:`famula_lib.experiments.provenance`)."""
    from famula_lib.experiments.provenance import parts_for_world, parts_match

    bad = parts_match(meta.get("behaviour", {}), parts_for_world(meta.get("world", "plausible")))
    if bad:
        raise RecordError(
            f"{path} was made by code that computes something else than the code that runs now (behaviour "
            f"fingerprint parts {bad} differ; made at commit {meta.get('git_commit', '?')}). It is left untouched: "
            f"regenerate it, or read it with check_code=False to look at it as a record of that older code."
        )


def _check_identity(path: Path, found: dict, wanted: dict) -> None:
    diffs = [f"{k}: {found.get(k)!r} on disk, {v!r} asked for" for k, v in wanted.items() if found.get(k) != v]
    if diffs:
        raise RecordError(
            f"{path} was made by something else than what is asked for ({'; '.join(diffs)}). It is left untouched: "
            f"move it away to recompute, or choose another --out directory."
        )


@dataclass
class SettingRecords:
    """The per-run, per-episode records of one setting under one profile; arrays have shape (runs, episodes, ...)."""

    setting: Setting
    protocol: Protocol
    seed: int
    arrays: dict
    meta: dict

    def __getattr__(self, name: str):
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)


def setting_dir(setting: Setting, profile: str, out: Path | None = None, world: str = "plausible") -> Path:
    """``results/<profile>/<setting>`` in ``plausible`` (the committed layout), ``results/<world>/<profile>/<setting>``
    in every other world."""
    root = out if out is not None else RESULTS_DIR
    return root / profile / setting.name if world == "plausible" else root / world / profile / setting.name


def load_records(setting: Setting | str, profile: str, out: Path | None = None, seed: int = 0,
                 check_code: bool = True, world: str = "plausible") -> SettingRecords:
    """Read the finished records of a setting; a missing, incomplete, corrupt or mismatched record is an error that
    names its path. ``check_code=False`` skips the behaviour-fingerprint check (reads records of older code)."""
    setting = get_setting(setting, world) if isinstance(setting, str) else setting
    protocol = get_protocol(profile)
    folder = setting_dir(setting, profile, out, world)
    meta_path, arrays_path = folder / "meta.json", folder / "records.npz"
    if not meta_path.exists() or not arrays_path.exists():
        raise RecordError(f"no finished records of setting {setting.name!r} (profile {profile!r}) in {folder}")
    try:
        meta = json.loads(meta_path.read_text())
        with np.load(arrays_path) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, KeyError) as error:
        raise RecordError(f"corrupt record {folder}: {error}") from error
    _check_identity(meta_path, meta, _identity(setting, protocol, seed, world))
    if check_code:
        _check_behaviour(meta_path, meta)
    runs, episodes = protocol.runs, protocol.episodes
    if "scores" not in arrays or arrays["scores"].shape != (runs, episodes):
        raise RecordError(f"corrupt record {arrays_path}: scores should have shape {(runs, episodes)}")
    return SettingRecords(setting, protocol, seed, arrays, meta)


def _save_records(folder: Path, identity: dict, arrays: dict, extra: dict) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / "records.tmp.npz"
    np.savez_compressed(tmp, **arrays)
    tmp.replace(folder / "records.npz")
    (folder / "meta.json").write_text(json.dumps({**identity, **extra}, indent=1, sort_keys=True) + "\n")


def _random_records(setting: Setting, protocol: Protocol, seed: int, progress, world: str = "plausible") -> dict:
    """The random-policy baseline: the same episodes (the same reset seeds) as a learner's, uniform actions."""
    from famula_lib.experiments.worlds import get_world
    from famula_lib.learner.training import POSITION_BINS, env_seed, run_seed
    from famula_lib.world.env import ClockTableEnv

    env = ClockTableEnv(n_rays=setting.n_rays, rewards=setting.rewards, max_steps=protocol.steps_per_episode,
                        params=get_world(world).params)
    R, E, T, B = protocol.runs, protocol.episodes, protocol.steps_per_episode, POSITION_BINS
    scores, returns = np.zeros((R, E)), np.zeros((R, E))
    positions = np.zeros((R, E, B, B), dtype=np.int64)
    sx, sy = B / env.params.area_width, B / env.params.area_height
    for e in range(E):
        for r in range(R):
            rng = np.random.default_rng([run_seed(seed, r), e])
            env.reset(seed=env_seed(seed, r, e))
            moving = np.zeros(T, dtype=bool)
            for t, a in enumerate(rng.integers(6, size=T)):
                x, y = env.world.fingertip.position  # the state acted in, as the learners record it
                positions[r, e, min(max(int(x * sx), 0), B - 1), min(max(int(y * sy), 0), B - 1)] += 1
                _, reward, _, _, info = env.step(int(a))
                moving[t] = info["moving"]
                returns[r, e] += reward
            scores[r, e] = 100.0 * moving.mean()
        progress(e, scores[:, : e + 1])
    nan = np.full((R, E), np.nan)
    return {"scores": scores, "greedy_scores": scores.copy(), "returns": returns, "mean_loss": nan,
            "mean_entropy": nan, "entropy_near": nan, "entropy_far": nan, "positions": positions}


def run_setting(setting: Setting | str, profile: str, out: Path | None = None, seed: int = 0,
                progress: bool = True, checkpoint_dir: Path | None = None, compile: bool = False,
                position: int = 0, world: str = "plausible") -> SettingRecords:
    """Train (or load) every run of a setting under a profile, resumably.

    A finished setting is loaded, not run again. An interrupted one resumes from its last episode boundary (its
    checkpoint under ``build/checkpoints``) and produces exactly the records of an uninterrupted run. Records and
    checkpoints made by another setting, protocol, seed or code version are reported with their path, never reused
    or overwritten.
    """
    setting = get_setting(setting, world) if isinstance(setting, str) else setting
    protocol = get_protocol(profile)
    folder = setting_dir(setting, profile, out, world)
    identity = _identity(setting, protocol, seed, world)
    if (folder / "meta.json").exists():
        return load_records(setting, profile, out, seed, world=world)
    ckpt_folder = (checkpoint_dir if checkpoint_dir is not None else CHECKPOINT_DIR) / profile
    if world != "plausible":
        ckpt_folder = ckpt_folder / world
    ckpt = ckpt_folder / f"{setting.name}__seed{seed}.pt" if seed else ckpt_folder / f"{setting.name}.pt"
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=protocol.episodes, desc=f"{setting.name} [{world}, {profile}]", unit="episode",
                   position=position,
                   leave=True)

    def report(e: int, scores: np.ndarray) -> None:
        if bar is not None:
            bar.n = e + 1
            bar.set_postfix(score=f"{scores.mean():.1f}%", last=f"{scores[:, -1].mean():.1f}%")
            bar.refresh()

    if not setting.learner:
        arrays = _random_records(setting, protocol, seed, report, world)
        extra = {}
    else:
        arrays, extra = _train_resumably(setting, protocol, seed, ckpt, identity, report, compile, world)
    wall = time.perf_counter() - start
    if bar is not None:
        bar.close()
    from famula_lib.artifact.notebook import code_version as git_commit
    from famula_lib.experiments.provenance import parts_for_world

    _save_records(folder, identity, arrays,
                  {"wall_seconds_this_session": wall, "complete": True, "git_commit": git_commit(),
                   "behaviour": parts_for_world(world), **extra})
    if ckpt.exists():
        ckpt.unlink()  # the finished records supersede the checkpoint
    return load_records(setting, profile, out, seed, world=world)


def _train_resumably(setting, protocol, seed, ckpt: Path, identity: dict, report, compile: bool,
                     world: str = "plausible"):
    import torch

    from famula_lib.experiments.worlds import get_world
    from famula_lib.learner.training import LockstepTrainer

    env_kwargs = {"n_rays": setting.n_rays, "rewards": setting.rewards, "params": get_world(world).params}
    trainer = LockstepTrainer(setting.config(), env_kwargs,
                              n_runs=protocol.runs, seed=seed, steps_per_episode=protocol.steps_per_episode,
                              eval_greedy=True, compile=compile)
    identity = {**identity, "update": update_mode(trainer.agent)}  # a checkpoint resumes only the same update path
    if ckpt.exists():
        try:
            state = torch.load(ckpt, weights_only=False)
        except Exception as error:
            raise RecordError(f"corrupt checkpoint {ckpt}: {error}; move it away to start the setting afresh") from error
        _check_identity(ckpt, state.get("identity", {}), identity)
        trainer.load_state_dict(state["trainer"])
    for record in trainer.episodes(protocol.episodes - trainer.episode):
        ckpt.parent.mkdir(parents=True, exist_ok=True)
        tmp = ckpt.with_suffix(".tmp")
        torch.save({"identity": identity, "trainer": trainer.state_dict()}, tmp)
        tmp.replace(ckpt)  # atomic: a kill during the save leaves the previous checkpoint
        report(record.episode, np.stack([r.scores for r in trainer.records], axis=1))
    arrays = {}
    for name in RECORD_ARRAYS:
        values = [getattr(r, name, None) for r in trainer.records]
        if all(v is not None for v in values):
            arrays[name] = np.stack([np.asarray(v) for v in values], axis=1)
    seconds = float(sum(r.seconds for r in trainer.records))
    return arrays, {"train_seconds": seconds, "update": update_mode(trainer.agent)}


def update_mode(agent) -> str:
    """``compiled`` (torch.compile'd update kernel) or ``eager``: the same maths, rounded differently in the last
    bits (Q-values agree to ~1e-6 after hundreds of updates), so a run is bit-reproducible only on the same path. A
    record names its path; a checkpoint resumes only on the path that wrote it."""
    return "compiled" if getattr(agent, "compiled", False) else "eager"


# --------------------------------------------------------------------------------------------------- sensitivity
VARIANTS: dict[str, dict] = {
    "faithful": {},  # the paper's reading: replay of the last 1500 transitions
    "replay100k": {"replay_capacity": 100_000},  # an open choice that a pilot found to change learning most
    "tf4": {"train_frequency": 4},  # one update every 4 steps (the first Table I's learner), for the map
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


# --------------------------------------------------------------------------------------------------- groups
def run_group(tasks: list[tuple[Setting, str]], profile: str, out: Path | None = None, seed: int = 0,
              progress: bool = True, checkpoint_dir: Path | None = None, position: int = 0,
              compile: bool = False) -> list[SettingRecords]:
    """Train several tasks -- (setting, world) pairs whose settings share the learner's config and ray count -- as
    one lock-step batch, resumably, and write each task's records exactly as :func:`run_setting` would (run r of a
    batch equals run r alone, whatever else shares the batch: tested). A batch of many runs amortises the update's
    fixed cost (~3 ms per lock-step whether 4 or 25 networks learn), so a map of 6 worlds x 4 runs costs about what
    one setting of 25 runs does. Finished tasks are loaded, not rerun."""
    import hashlib as _hashlib

    import torch

    from famula_lib.experiments.worlds import get_world
    from famula_lib.learner.training import LockstepTrainer
    from famula_lib.world.env import ClockTableEnv

    protocol = get_protocol(profile)
    todo = [(s, w) for s, w in tasks if not (setting_dir(s, profile, out, w) / "meta.json").exists()]
    if todo:
        if any(not s.learner for s, _ in todo):
            raise ValueError("a group trains learners only; run the random baseline with run_setting")
        configs = {s.config() for s, _ in todo}
        rays = {s.n_rays for s, _ in todo}
        if len(configs) != 1 or len(rays) != 1:
            raise ValueError(f"the tasks of a group must share the learner's config and n_rays: "
                             f"{[(s.name, w) for s, w in todo]}")
        identities = [_identity(s, protocol, seed, w) for s, w in todo]
        R, T = protocol.runs, protocol.steps_per_episode

        def factory(setting: Setting, world: str):
            params = get_world(world).params
            return lambda: ClockTableEnv(n_rays=setting.n_rays, rewards=setting.rewards, max_steps=T, params=params)

        factories = [factory(s, w) for s, w in todo for _ in range(R)]
        run_ids = [r for _ in todo for r in range(R)]
        trainer = LockstepTrainer(next(iter(configs)), None, seed=seed, run_ids=run_ids, steps_per_episode=T,
                                  eval_greedy=True, env_factories=factories, compile=compile)
        mode = update_mode(trainer.agent)
        identities = [{**i, "update": mode} for i in identities]
        key = _hashlib.sha256(json.dumps(identities, sort_keys=True).encode()).hexdigest()[:12]
        ckpt = (checkpoint_dir if checkpoint_dir is not None else CHECKPOINT_DIR) / "groups" / f"{profile}_{key}.pt"
        if ckpt.exists():
            try:
                state = torch.load(ckpt, weights_only=False)
            except Exception as error:
                raise RecordError(f"corrupt checkpoint {ckpt}: {error}; move it away to start afresh") from error
            _check_identity(ckpt, {"tasks": state.get("identity")}, {"tasks": identities})
            trainer.load_state_dict(state["trainer"])
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=protocol.episodes, initial=trainer.episode, unit="episode", position=position,
                       desc=f"group of {len(todo)} [{profile}]: {todo[0][0].name} in {todo[0][1]}, ...")
        start = time.perf_counter()
        for record in trainer.episodes(protocol.episodes - trainer.episode):
            ckpt.parent.mkdir(parents=True, exist_ok=True)
            tmp = ckpt.with_suffix(".tmp")
            torch.save({"identity": identities, "trainer": trainer.state_dict()}, tmp)
            tmp.replace(ckpt)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(score=f"{record.scores.mean():.1f}%")
        if bar is not None:
            bar.close()
        wall = time.perf_counter() - start
        from famula_lib.artifact.notebook import code_version as git_commit
        from famula_lib.experiments.provenance import parts_for_world

        labels = [f"{s.name} in {w}" for s, w in todo]
        for i, ((s, w), identity) in enumerate(zip(todo, (_identity(s, protocol, seed, w) for s, w in todo))):
            rows = slice(i * R, (i + 1) * R)
            arrays = {}
            for name in RECORD_ARRAYS:
                values = [getattr(r, name, None) for r in trainer.records]
                if all(v is not None for v in values):
                    arrays[name] = np.stack([np.asarray(v)[rows] for v in values], axis=1)
            seconds = float(sum(r.seconds for r in trainer.records))
            _save_records(setting_dir(s, profile, out, w), identity, arrays,
                          {"wall_seconds_this_session": wall, "complete": True, "git_commit": git_commit(),
                           "behaviour": parts_for_world(w), "train_seconds_of_group": seconds,
                           "trained_in_group": labels, "update": mode})
        if ckpt.exists():
            ckpt.unlink()
    return [load_records(s, profile, out, seed, world=w) for s, w in tasks]
