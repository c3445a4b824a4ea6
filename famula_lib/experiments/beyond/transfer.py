"""Does familiarisation help? The transfer experiment of issue "set the clock", pre-registered: its protocol and its
verdict rule are committed, with tests of every outcome, before any of its records exist.

**The hypothesis.** "Familiarisation speeds learning to set the clock": a network that familiarised itself with the
clock (Table I's best configuration at replay 100,000 in ``drive_50mN``, runs 8-24, retrained bit for bit:
:mod:`famula_lib.experiments.beyond.familiarised`) learns ``famula/SetTheClock-v0`` faster than the same network
freshly initialised.

**Three arms**, one run per kept network (17), the same learner as Table I's best configuration at replay 100,000
(Double DQN, Boltzmann annealed over its first 10 episodes, L1), the same seeds (:data:`SEED`; run r's replay,
exploration and reset streams are those of run r in every arm):

* *familiarised*: the kept network, its input widened by the task's 4 inputs with zero weights
  (:func:`~famula_lib.experiments.beyond.familiarised.widen`), so that at step 0 it acts exactly as the familiarised
  network did; then trained on the task;
* *scratch*: the same network freshly initialised (run r's own initial weights), trained the same way;
* *frozen*: the familiarised network with learning off (what it knows without learning), the same exploration.

**Episodes.** The task's episode ends when the clock is set (or after 1500 steps); the trainer runs blocks of
:data:`BLOCK_STEPS` steps and resets an episode that ended at once (``autoreset``). A block is the transfer
experiment's "episode": per run and block, the task episodes that started in it, those that ended in success, and
their steps (:class:`TrialRecorder`; the episode still running when a block ends counts as not set). Readings per
block: the **success rate** (successes / episodes started), **steps to set the clock** (mean over the successes);
per run: the **area under the success curve**, the mean success rate over the blocks (0..1).

**The rule** (:func:`transfer_verdict`): familiarised minus scratch on the area under the curve, paired by run, with
a 95 % percentile bootstrap interval of the mean difference: **not reproduced** where it lies within
+-:data:`SMALLEST_EFFECT` (no effect that counts, even where it lies above 0) or wholly below 0 (familiarisation
slows learning); **reproduced** where it lies above 0 and reaches past the smallest effect; **inconclusive**
otherwise. (Made explicit before any arm's record existed: the first statement left an interval above 0 but within
the smallest effect to both outcomes.) Primary at level ``minute`` (the minute hand alone); level ``both`` is read by the same
rule as a second, named reading.

**How many blocks** (:data:`BLOCKS`): "enough episodes that scratch learns the minute-hand level", found first on
seeds of our own (:data:`PILOT_SEED`, 4 runs x :data:`PILOT_BLOCKS` blocks: :func:`pilot`) and then fixed here,
before the arms ran, by this rule, stated before the pilot ran (:func:`blocks_from_pilot`): the pilot's curve is the
mean success rate over its runs, smoothed over 5 blocks; its plateau is the mean of its last 10 blocks; BLOCKS is the
first block at which the smoothed curve reaches 80 % of the plateau, rounded up to a multiple of 10 and at least 20
(so that the curve's rise and some of its plateau are inside the area under it).

    python -m famula_lib.experiments.beyond.transfer pilot --blocks 60       # scratch on the pilot seed
    python -m famula_lib.experiments.beyond.transfer run --level minute      # the three arms, each recorded
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from famula_lib.experiments.beyond import familiarised as fam
from famula_lib.experiments.reading.statistics import Comparison, compare
from famula_lib.experiments.registry.settings import BEST, Protocol, variant_setting
from famula_lib.experiments.registry.spec import RunSpec, spec_of_setting
from famula_lib.experiments.registry.tasks import SET_THE_CLOCK_REWARDS, task_of_level
from famula_lib.experiments.runs.provenance import parts_for_world
from famula_lib.experiments.runs.records import RESULTS_DIR, write_record
from famula_lib.experiments.runs.training_path import code_version
from famula_lib.learner.recording import Recorder
from famula_lib.learner.training import LockstepTrainer

__all__ = [
    "ARMS",
    "BLOCKS",
    "BLOCK_STEPS",
    "LEVELS",
    "PILOT_SEED",
    "SEED",
    "SMALLEST_EFFECT",
    "TRANSFER_PROTOCOL",
    "WORLD",
    "TrialRecorder",
    "area_under_curve",
    "arm_folder",
    "blocks_from_pilot",
    "load_arm",
    "make_trainer",
    "pilot",
    "run_arm",
    "success_rates",
    "transfer_spec",
    "transfer_spec_of_record",
    "transfer_verdict",
]

WORLD = fam.WORLD  # drive_50mN: the familiarised networks' world
ARMS: tuple[str, ...] = ("familiarised", "scratch", "frozen")
LEVELS: tuple[str, ...] = ("minute", "both")  # the primary reading first
SEED = 300  # the arms' seed: disjoint from Table I's 0, the map's 100, the multiverse's 200, SB3's 500
PILOT_SEED = 900  # the pilot that fixed BLOCKS
PILOT_BLOCKS = 60
BLOCK_STEPS = 1500
BLOCKS: int | None = 20
"""Blocks of :data:`BLOCK_STEPS` steps per run, fixed from the pilot before the arms ran, by its rule
(:func:`blocks_from_pilot`): ``results/drive_50mN/transfer/minute/scratch__seed900`` (4 runs x 60 blocks at d0643be).
The pilot's scratch did not rise: its success rate stayed at 0.13 on average (0.09-0.19 per run) from the first
block to the 60th, so the rule's 80 % of the plateau is reached at once and gives its least, 20. The premise that
scratch learns the minute-hand level within the pilot's 90,000 steps does not hold; the arms run as registered."""
SMALLEST_EFFECT = 0.05
"""A difference in the area under the success curve smaller than 0.05 (five points of success rate, on average over
the blocks) does not count as familiarisation speeding learning."""


# --------------------------------------------------------------------------------------------------- readings
class TrialRecorder(Recorder):
    """What the task's episodes did, per run and block (handed to the trainer as its ``recorder``): ``trials``,
    ``successes`` and ``success_steps`` (the summed steps of the successes), lists of ``(R,)`` arrays, one per
    training block (a greedy block is not counted)."""

    def __init__(self, n_runs: int) -> None:
        self.n = int(n_runs)
        self.trials: list[np.ndarray] = []
        self.successes: list[np.ndarray] = []
        self.success_steps: list[np.ndarray] = []
        self._counting = False

    def begin(self, infos, greedy: bool = False) -> None:
        self._counting = not greedy
        self._trials = np.ones(self.n, dtype=np.int64)  # the episode each run starts the block with
        self._successes = np.zeros(self.n, dtype=np.int64)
        self._steps = np.zeros(self.n, dtype=np.int64)
        self._running = np.zeros(self.n, dtype=np.int64)

    def step(self, i: int, info: dict, terminated: bool, truncated: bool) -> None:
        self._running[i] += 1
        if terminated or truncated:
            if info.get("success", False):
                self._successes[i] += 1
                self._steps[i] += self._running[i]
            self._trials[i] += 1  # the next one starts at once (autoreset)
            self._running[i] = 0

    def end(self) -> dict[str, np.ndarray]:
        """The block's counts (its readings), kept in the lists too."""
        if not self._counting:
            return {}
        ended_at_edge = self._running == 0  # an episode that ended on the block's last step starts no new one here
        block = {"trials": self._trials - ended_at_edge, "successes": self._successes.copy(),
                 "success_steps": self._steps.copy()}
        for name, counts in block.items():
            getattr(self, name).append(counts)
        return block

    def arrays(self) -> dict[str, np.ndarray]:
        """``(R, blocks)`` arrays: trials, successes, success_steps."""
        return {k: np.stack(getattr(self, k), axis=1) for k in ("trials", "successes", "success_steps")}


def success_rates(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """Per run and block, successes / episodes started ``(R, blocks)``."""
    return arrays["successes"] / np.maximum(arrays["trials"], 1)


def area_under_curve(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """Per run, the mean success rate over the blocks (0..1)."""
    return success_rates(arrays).mean(axis=1)


def blocks_from_pilot(rates: np.ndarray, window: int = 5, plateau_blocks: int = 10, share: float = 0.8,
                      step: int = 10, least: int = 20) -> int:
    """The rule that fixes :data:`BLOCKS` from the pilot's success rates ``(runs, blocks)`` (module docstring); a
    pilot whose plateau is 0 (scratch never sets the clock) gives its own length."""
    curve = np.asarray(rates, float).mean(axis=0)
    if curve.size < max(window, plateau_blocks):
        raise ValueError(f"the pilot needs at least {max(window, plateau_blocks)} blocks, got {curve.size}")
    smooth = np.convolve(curve, np.ones(window) / window, mode="valid")  # smooth[k]: blocks k .. k + window - 1
    plateau = curve[-plateau_blocks:].mean()
    if plateau <= 0:
        return int(curve.size)
    first = int(np.argmax(smooth >= share * plateau)) + window  # the block (1-based) that completes the window
    return max(least, int(np.ceil(first / step) * step))


def transfer_verdict(familiarised_auc: np.ndarray, scratch_auc: np.ndarray,
                     smallest: float = SMALLEST_EFFECT) -> tuple[str, Comparison]:
    """The pre-registered rule (module docstring): familiarised minus scratch, paired by run, 95 % interval of the
    mean difference. Returns the verdict and the comparison."""
    a, b = np.asarray(familiarised_auc, float), np.asarray(scratch_auc, float)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0:
        raise ValueError(f"one area per run in both arms, the same runs: got {a.shape} and {b.shape}")
    c = compare(a - b)
    if -smallest <= c.ci_low and c.ci_high <= smallest:  # no effect that counts, even where it lies above 0
        return "not reproduced", c
    if c.ci_low > 0:
        return "reproduced", c
    if c.ci_high < 0:
        return "not reproduced", c
    return "inconclusive", c


# --------------------------------------------------------------------------------------------------- the arms
TRANSFER_PROTOCOL = "transfer"
"""The protocol name of the arms' specs: runs x blocks (the experiment's "episodes") x :data:`BLOCK_STEPS` steps."""


def transfer_spec(level: str, run_ids: Sequence[int], blocks: int, seed: int = SEED,
                  steps: int = BLOCK_STEPS) -> RunSpec:
    """The run spec of an arm (the same for the three: they differ in where the weights start and whether they
    learn, ``meta.json``'s ``arm``): Table I's best configuration at replay 100,000 -- the familiarised networks'
    own learner -- on the task of ``level`` (:func:`~famula_lib.experiments.registry.tasks.task_of_level`) in
    :data:`WORLD`, ``len(run_ids)`` runs x ``blocks`` blocks of ``steps`` steps, ``seed``. (The protocol's
    ``calibration_episodes`` is its floor of 1: the arms calibrate nothing.)"""
    protocol = Protocol(TRANSFER_PROTOCOL, runs=len(run_ids), episodes=int(blocks), steps_per_episode=int(steps),
                        calibration_episodes=1)
    spec = spec_of_setting(variant_setting(BEST, "replay100k", WORLD), WORLD, protocol, seed, "replay100k")
    return replace(spec, task=task_of_level(level), rewards=SET_THE_CLOCK_REWARDS)


def transfer_spec_of_record(meta: dict) -> RunSpec:
    """The spec of an arm's record written before specs were stored, from its identity (level, run ids, blocks,
    block steps, seed); a record of another world than :data:`WORLD` is a ValueError."""
    if meta.get("world") != WORLD:
        raise ValueError(f"a transfer record of world {meta.get('world')!r}; the experiment runs in {WORLD!r}")
    return transfer_spec(meta["level"], meta["run_ids"], meta["blocks"], meta["seed"], meta["block_steps"])


def make_trainer(arm: str, level: str, run_ids: Sequence[int], seed: int = SEED, steps: int = BLOCK_STEPS,
                 networks: dict | None = None, compile: bool = True, blocks: int = BLOCKS):
    """The trainer of one arm: R runs of the task at ``level``, their recorder attached (``trainer.recorder``), built
    from the arm's spec (:func:`transfer_spec`: ``spec.dqn`` and ``spec.env_factory()``; ``blocks``: its protocol's,
    which the trainer does not need). ``networks``: the familiarised networks' payload (default: the committed
    ``networks.pt``)."""
    if arm not in ARMS:
        raise ValueError(f"unknown arm {arm!r}; valid: {ARMS}")
    if level not in LEVELS:
        raise ValueError(f"unknown level {level!r}; valid: {LEVELS}")
    spec = transfer_spec(level, run_ids, blocks, seed, steps)
    trainer = LockstepTrainer(spec.dqn, seed=seed, run_ids=list(run_ids), steps_per_episode=steps,
                              env_factory=spec.env_factory(), compile=compile, autoreset=True,
                              recorder=TrialRecorder(len(run_ids)), learning=arm != "frozen")
    if arm in ("familiarised", "frozen"):
        payload = networks if networks is not None else fam.load_networks()
        extra = trainer.agent.obs_dim - int(payload["obs_dim"])
        missing = [r for r in run_ids if r not in payload["runs"]]
        if missing:
            raise ValueError(f"no familiarised network of run(s) {missing}; kept: {sorted(payload['runs'])}")
        wide = [fam.widen(payload["runs"][r], extra) for r in run_ids]
        stacked = {k: (torch.stack([w[k] for w in wide]) if wide[0][k].dim() else wide[0][k].clone())
                   for k in wide[0]}
        trainer.agent.online.load_state_dict(stacked)
        trainer.agent.update_target()
        trainer.agent.target_copies = 0
    return trainer


def arm_folder(arm: str, level: str, out: Path | None = None, seed: int = SEED) -> Path:
    """``results/drive_50mN/transfer/<level>/<arm>`` (``__seed<N>`` for another seed, the pilot's)."""
    suffix = "" if seed == SEED else f"__seed{seed}"
    return (out if out is not None else RESULTS_DIR) / WORLD / "transfer" / level / f"{arm}{suffix}"


def run_arm(arm: str, level: str, blocks: int, run_ids: Sequence[int] = fam.RUN_IDS, seed: int = SEED,
            out: Path | None = None, networks: dict | None = None, compile: bool = True, progress: bool = True,
            steps: int = BLOCK_STEPS) -> Path:
    """Train (or find done) one arm and write its record: ``records.npz`` (trials, successes, success_steps, each
    ``(R, blocks)``) and ``meta.json`` (arm, level, runs, seed, blocks, the code's commit, wall time)."""
    folder = arm_folder(arm, level, out, seed)
    identity = {"arm": arm, "level": level, "run_ids": [int(r) for r in run_ids], "seed": seed, "blocks": blocks,
                "block_steps": steps, "world": WORLD,
                "source": str(fam.networks_path("replay100k").relative_to(RESULTS_DIR.parent))}
    if (folder / "meta.json").exists():
        meta = json.loads((folder / "meta.json").read_text())
        if {k: meta.get(k) for k in identity} == identity:
            return folder
        raise RuntimeError(f"{folder} holds another protocol's record: move it away")
    trainer = make_trainer(arm, level, run_ids, seed, steps, networks, compile, blocks)
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm.auto import tqdm  # lazy: tqdm.auto's import writes to stderr in a notebook

        bar = tqdm(total=blocks, desc=f"{arm} [{level}]", unit="block")
    for _ in trainer.episodes(blocks):
        if bar is not None:
            rate = success_rates(trainer.recorder.arrays())[:, -1].mean()
            bar.update(1)
            bar.set_postfix(success=f"{rate:.2f}")
    if bar is not None:
        bar.close()

    _keep_best_network(trainer, folder)
    write_record(folder, trainer.recorder.arrays(),
                 {**identity, "complete": True, "git_commit": code_version(), "train_seconds":
                  time.perf_counter() - start, "behaviour": parts_for_world(WORLD),
                  "spec": transfer_spec(level, run_ids, blocks, seed, steps).to_json()})
    return folder


def _keep_best_network(trainer, folder: Path) -> None:
    """The final online network of the arm's best run (by the area under its success curve), for watching it set
    the clock (``best_network.pt``, about 0.16 MB: weights, biases, running statistics and the run's id)."""
    best = int(np.argmax(area_under_curve(trainer.recorder.arrays())))
    online = {k: (v[best].clone() if v.dim() else v.clone()) for k, v in trainer.agent.online.state_dict().items()}
    folder.mkdir(parents=True, exist_ok=True)
    torch.save({"run": int(trainer.run_ids[best]), "obs_dim": trainer.agent.obs_dim, "online": online,
                "config": trainer.config.to_dict()}, folder / "best_network.pt")


def load_arm(arm: str, level: str, out: Path | None = None, seed: int = SEED) -> dict[str, np.ndarray] | None:
    """The arrays of a finished arm, or ``None``."""
    folder = arm_folder(arm, level, out, seed)
    if not (folder / "meta.json").exists():
        return None
    with np.load(folder / "records.npz") as d:
        return {k: d[k] for k in d.files}


def pilot(blocks: int = PILOT_BLOCKS, runs: int = 4, level: str = "minute", out: Path | None = None) -> Path:
    """Scratch on the pilot's seed (runs 0..runs-1): how many blocks does scratch need to learn the level?"""
    return run_arm("scratch", level, blocks, tuple(range(runs)), PILOT_SEED, out)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.beyond.transfer",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("command", choices=("pilot", "run"))
    parser.add_argument("--level", choices=LEVELS, default="minute")
    parser.add_argument("--blocks", type=int, default=PILOT_BLOCKS, help="pilot: blocks per run (run: BLOCKS, fixed)")
    parser.add_argument("--arms", nargs="+", choices=ARMS, default=list(ARMS))
    args = parser.parse_args(argv)
    if args.command == "pilot":
        if args.blocks < 10:
            parser.error("pilot needs --blocks >= 10")
        folder = pilot(args.blocks, level=args.level)
        arrays = load_arm("scratch", args.level, seed=PILOT_SEED)
        print(folder, "BLOCKS by the rule:", blocks_from_pilot(success_rates(arrays)))
        return 0
    if BLOCKS is None:
        print("the number of blocks is not fixed yet: run the pilot, then fix BLOCKS (the pre-registration)",
              file=sys.stderr)
        return 2
    for arm in args.arms:
        print(run_arm(arm, args.level, BLOCKS))
    return 0


if __name__ == "__main__":
    sys.exit(main())
