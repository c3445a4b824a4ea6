"""Provenance by behaviour: a record is current while the code still computes what produced it.

A record names the git commit that produced it, and a *behaviour fingerprint*: the results of a short, fixed,
deterministic computation through the real code, in parts:

* ``world:<name>``: a few episodes of fixed actions in that registered world (random actions, a straight drive into
  the clock and a wall, a drive into a corner; 5 and 10 rays) -- observations, rewards, moving/active counts, where
  the fingertip and the hands end;
* ``walls:<name>``: only in a world whose fingertip can cross a wall within one physics step (its top speed above
  (r_f + r_w) / dt): impacts at full speed into two walls, where the fingertip ends -- the part that sees how the
  walls contain it (a record of that world made before the containment lacks it, and is stale);
* ``learner``: a few hundred Double-DQN updates of two runs on synthetic transitions, under every exploration,
  regularisation, loss and target the settings use -- Q-values of fixed states afterwards;
* ``trainer``: the lock-step trainer for two runs x two short episodes in the ``plausible`` world, with greedy
  evaluation -- every array a record holds.

A record of world W is current while the parts ``world:W``, ``learner`` and ``trainer`` of the code's fingerprint
equal its own; a record made by another learner than ours (Stable-Baselines3's DQN) says so in its meta.json
(``"depends_on": []``) and depends on ``world:W`` alone. Each part is a list of numbers and a digest of them; two parts are equal when their numbers agree to a
relative 1e-4 (so a refactor that keeps the numbers keeps the records valid, and a CPU that rounds the last bits of a
matrix product differently does not invalidate them), while any change of what the code computes moves them by far
more. ``python -m famula_lib.experiments.runs.provenance`` prints the fingerprint; ``--check`` checks every committed results folder.

The ``learner`` and ``trainer`` parts take seconds, and every process that reads or writes a record needs them (each
notebook's kernel, each test process). Where ``FAMULA_FINGERPRINT_CACHE`` names a folder (``make`` sets
``build/fingerprint-cache``), they are kept there under :func:`code_key`: a digest of every source file of the package,
the libraries' versions and the machine, so that only the same code on the same machine finds them.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import sys
import tempfile
from collections.abc import Iterable, Sequence
from functools import cache, lru_cache
from pathlib import Path

import gymnasium
import numpy as np
import pymunk
import torch

import famula_lib
from famula_lib.experiments.registry.worlds import WORLDS, clock_env_factory, get_world
from famula_lib.learner.agent import DoubleDQN
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.training import LockstepTrainer
from famula_lib.paths import PACKAGE_ROOT
from famula_lib.world.env import ClockTableEnv
from famula_lib.world.recording import ClockRecorder

__all__ = ["CACHE_ENV", "PARTS_OF_A_RECORD", "behaviour_fingerprint", "check_results", "code_key", "parts_for_world", "parts_match"]

RTOL = 1e-4
ATOL = 1e-9
PARTS_OF_A_RECORD = ("learner", "trainer")  # besides the record's own world:<name>


def _digest(values: Sequence[float]) -> str:
    text = ",".join(f"{v:.6g}" for v in values)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _part(values: Iterable[float]) -> dict:
    vals = [float(v) for v in values]
    return {"digest": _digest(vals), "values": vals}


# --------------------------------------------------------------------------------------------------- the parts
def _world_values(params) -> list[float]:
    out: list[float] = []
    p = params
    cases = [
        (5, {"seed": 12345}, np.random.default_rng(0).integers(6, size=300)),  # random actions from a random start
        (5, {"seed": 7, "options": {"fingertip_position": (0.04, p.area_height / 2), "hand_angles": (0.0, 0.3)}},
         np.zeros(300, dtype=int)),  # straight along +x: into the long hand, then the far wall
        (5, {"seed": 8, "options": {"fingertip_position": (0.04, 0.04), "hand_angles": (1.0, 2.0)}},
         np.array([0, 1] * 150)),  # +x and 72 degrees in turn: towards the far corner
        (10, {"seed": 9}, np.random.default_rng(1).integers(6, size=200)),  # 10 rays (Fig. 2)
    ]
    for n_rays, reset, actions in cases:
        env = ClockTableEnv(n_rays=n_rays, max_steps=len(actions), params=params)
        obs, _ = env.reset(**reset)
        obs_sum, reward_sum, moving, active = float(np.sum(obs, dtype=np.float64)), 0.0, 0, 0
        for a in actions:
            obs, r, _, _, info = env.step(int(a))
            obs_sum += float(np.sum(obs, dtype=np.float64))
            reward_sum += r
            moving += bool(info["moving"])
            active += bool(info["active"])
        x, y = env.world.fingertip.position
        a0, a1 = env.world.hand_angles
        out += [obs_sum, reward_sum, moving, active, x, y, a0, a1]
    return out


def _walls_values(params) -> list[float]:
    """Impacts at full speed: straight from the far wall into the right wall (+x) and the top wall (72 degrees),
    from 9 starts 0-2 cm off the far wall (the arrival's phase within a physics step decides a crossing), 30 steps
    each; where the fingertip ends. Only in a world whose fingertip can cross a wall within a physics step
    (:attr:`~famula_lib.world.params.ClockParams.can_cross_walls`): the part that sees the walls' containment."""
    p, out = params, []
    near = p.fingertip_radius + p.wall_radius
    env = ClockTableEnv(n_rays=5, max_steps=30, params=p)
    for action, start in ((0, lambda s: (s, 0.03)), (1, lambda s: (0.03, s))):
        for s in np.linspace(near, near + 0.02, 9):
            env.reset(seed=0, options={"fingertip_position": start(float(s)),
                                       "hand_angles": (math.pi / 4, math.pi / 4 + 0.2)})
            for _ in range(30):
                env.step(action)
            x, y = env.world.fingertip.position
            out += [x, y]
    return out


_LEARNER_CASES: tuple[dict, ...] = (
    {},  # the paper's best: Boltzmann, L1, Huber, Double DQN
    {"exploration": "epsilon_greedy"},
    {"regularisation": "none", "loss": "mse"},
    {"regularisation": "l2"},
    {"regularisation": "dropout"},
    {"target": "dqn", "activation": "relu"},
    {"replay_capacity": 100_000, "tau": 50},
)


def _learner_values() -> list[float]:
    torch.set_num_threads(1)
    out: list[float] = []
    rng = np.random.default_rng(2026)
    obs_dim, R, steps = 10, 2, 260
    states = rng.uniform(0, 0.4, size=(steps + 1, R, obs_dim)).astype(np.float32)
    probe = rng.uniform(0, 0.4, size=(8, obs_dim)).astype(np.float32)
    for changes in _LEARNER_CASES:
        config = DQNConfig(learning_starts=40, **changes)
        agent = DoubleDQN(config, R, obs_dim, 6, seeds=[11, 12])
        for t in range(steps):
            actions, _ = agent.act(states[t], t / 26.0)
            rewards = (states[t + 1, :, 0] > 0.2).astype(np.float32)
            agent.observe(states[t], actions, rewards, states[t + 1], np.zeros(R, dtype=np.float32))
            agent.learn()
        q = agent.q_values(np.repeat(probe[None], R, axis=0))  # (R, 8, 6), running statistics
        q = np.asarray(q, dtype=np.float64)
        out += [float(q.sum()), float(np.abs(q).sum()), float(q.std()), float(q.reshape(R, -1)[:, 0].sum())]
    return out


def _trainer_values() -> list[float]:
    trainer = LockstepTrainer(DQNConfig(learning_starts=50, anneal_episodes=1.0), n_runs=2, seed=3,
                              steps_per_episode=150, eval_greedy=True, env_factory=clock_env_factory(None, 150),
                              recorder=ClockRecorder())
    out: list[float] = []
    for record in trainer.episodes(2):
        arrays = record.arrays()
        for name in ("scores", "returns", "mean_loss", "mean_entropy", "greedy_scores", "entropy_near",
                     "entropy_far"):
            v = np.asarray(arrays[name], dtype=np.float64)
            out += [0.0 if math.isnan(x) else x for x in v.tolist()]
        pos = np.asarray(arrays["positions"], dtype=np.float64)
        out += [float(pos.sum()), float((pos * np.arange(pos.size).reshape(pos.shape)).sum())]
    return out


@cache
def _world_part(name: str) -> tuple:
    return tuple(_world_values(get_world(name).params))


@cache
def _walls_part(name: str) -> tuple | None:
    params = get_world(name).params
    return tuple(_walls_values(params)) if params.can_cross_walls else None


# The two costly parts (seconds each: every process that reads or writes a record computes them) can be kept on disk,
# in the folder that FAMULA_FINGERPRINT_CACHE names (`make` sets build/fingerprint-cache), under a key of everything
# they are computed from: every source file of famula_lib, the libraries' versions, and the machine; and only by a
# process that runs those files (none changed since it imported the package). Unset, nothing is kept. The world parts
# take milliseconds and are always computed.
CACHE_ENV = "FAMULA_FINGERPRINT_CACHE"


def _sources(root: Path) -> list[Path]:
    return sorted(root.rglob("*.py"))


def code_key(name: str, root: Path = PACKAGE_ROOT) -> str:
    """The cache key of part ``name``: a digest of the package's ``*.py`` files under ``root`` (paths and bytes), the
    versions of Python and of the numpy, torch, pymunk and gymnasium this process imported, and the machine (its name,
    architecture and the CPU features torch dispatches on)."""
    h = hashlib.sha256()
    for path in _sources(root):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    h.update(f"{sys.version} numpy={np.__version__} torch={torch.__version__} pymunk={pymunk.version} gymnasium="
             f"{gymnasium.__version__} {platform.node()} {platform.machine()} "
             f"{torch.backends.cpu.get_cpu_capability()}".encode())
    return f"{name}-{h.hexdigest()[:32]}"


def _runs_the_sources_on_disk(root: Path = PACKAGE_ROOT) -> bool:
    """Whether no source file changed since this process imported the package (an edit or a checkout since then
    leaves a process that runs other code than the files say: it must neither read nor write the cache)."""
    return all(path.stat().st_mtime <= famula_lib.IMPORTED_AT for path in _sources(root))


def _kept(name: str, compute) -> tuple:
    """``compute()``, or what it returned before for the same :func:`code_key` where the cache holds it."""
    folder = os.environ.get(CACHE_ENV)
    if not folder or not _runs_the_sources_on_disk():
        return tuple(float(v) for v in compute())
    key = code_key(name)
    path = Path(folder) / f"{key}.json"
    try:
        return tuple(float(v) for v in json.loads(path.read_text()))
    except (OSError, ValueError, TypeError):
        pass
    values = tuple(float(v) for v in compute())
    if code_key(name) != key or not _runs_the_sources_on_disk():
        return values  # the sources changed while it computed
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        with os.fdopen(fd, "w") as f:
            f.write(json.dumps(values))
        os.replace(tmp, path)  # atomic: a process that reads it at the same time sees all of it or none
    except OSError:
        pass  # a folder that cannot be written keeps nothing; the values are the same
    return values


@lru_cache(maxsize=1)
def _learner_part() -> tuple:
    return _kept("learner", _learner_values)


@lru_cache(maxsize=1)
def _trainer_part() -> tuple:
    return _kept("trainer", _trainer_values)


def parts_for_world(world: str, depends_on: Sequence[str] = PARTS_OF_A_RECORD) -> dict[str, dict]:
    """The fingerprint parts that a record of ``world`` depends on, computed by the code that runs now (seconds):
    ``world:<world>`` and those of :data:`PARTS_OF_A_RECORD` named in ``depends_on`` (a record of another learner
    than ours names none)."""
    unknown = set(depends_on) - set(PARTS_OF_A_RECORD)
    if unknown:
        raise ValueError(f"unknown fingerprint parts {sorted(unknown)}; the parts are {PARTS_OF_A_RECORD}")
    makers = {"learner": _learner_part, "trainer": _trainer_part}
    walls = _walls_part(world)
    return {f"world:{world}": _part(_world_part(world)),
            **({f"walls:{world}": _part(walls)} if walls is not None else {}),
            **{name: _part(makers[name]()) for name in PARTS_OF_A_RECORD if name in depends_on}}


def behaviour_fingerprint(worlds: Sequence[str] | None = None) -> dict[str, dict]:
    """Every part: one per registered world (or the ``worlds`` named), ``learner`` and ``trainer``."""
    out = {}
    for w in worlds if worlds is not None else WORLDS:
        out.update(parts_for_world(w))
    return out


def parts_match(found: dict, current: dict) -> list[str]:
    """The names of the parts of ``current`` that ``found`` lacks or that differ (empty: the record is current)."""
    bad = []
    for name, part in current.items():
        other = found.get(name) if isinstance(found, dict) else None
        if not isinstance(other, dict) or "values" not in other:
            bad.append(name)
            continue
        if other.get("digest") == part["digest"]:
            continue
        a, b = np.asarray(other["values"], dtype=float), np.asarray(part["values"], dtype=float)
        if a.shape != b.shape or not np.allclose(a, b, rtol=RTOL, atol=ATOL):
            bad.append(name)
    return bad


# --------------------------------------------------------------------------------------------------- the folders
def record_folders(root: Path) -> list[Path]:
    """Every folder under ``root`` that holds a record (``meta.json`` beside ``records.npz``)."""
    return sorted(p.parent for p in root.rglob("meta.json") if (p.parent / "records.npz").exists())


def check_results(root: Path) -> dict[Path, list[str]]:
    """For every record under ``root``: the fingerprint parts in which it differs from the code that runs now."""
    problems = {}
    for folder in record_folders(root):
        meta = json.loads((folder / "meta.json").read_text())
        world = meta.get("world", "plausible")
        bad = parts_match(meta.get("behaviour", {}), parts_for_world(world, meta.get("depends_on", PARTS_OF_A_RECORD)))
        if bad:
            problems[folder] = bad
    return problems


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.runs.provenance", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", type=Path, nargs="?", const=Path("results"), default=None,
                        help="check every record under this folder (default results/) against the code")
    parser.add_argument("--json", action="store_true", help="print the whole fingerprint as JSON")
    args = parser.parse_args(argv)
    if args.check is not None:
        problems = check_results(args.check)
        for folder, bad in problems.items():
            print(f"stale: {folder} ({', '.join(bad)})")
        print(f"{len(record_folders(args.check))} records, {len(problems)} stale")
        return 1 if problems else 0
    fp = behaviour_fingerprint()
    if args.json:
        print(json.dumps(fp, indent=1))
    else:
        for name, part in fp.items():
            print(f"{name:24s} {part['digest']}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
