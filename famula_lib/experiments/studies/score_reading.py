"""What the score measures (issue "learnability", item 7): the trained networks of a finished setting, played four ways
from the same starts.

Table I's *train* reading is the score of the training episodes themselves; with a replay of only the last 1500
steps (one episode) the network keeps learning inside every episode, so a high training score may measure a learning
process rather than a policy the network holds. The *greedy* reading (one evaluation episode, no exploration, no
learning) is far lower in every learnable world of the map. To tell why, each run's network after its last training
episode (the sweep's kept final checkpoint: weights, replay, Adam moments, random streams) plays one more episode,
from the same start (the next training episode's reset seed), in four modes:

- **(a) as in training**: Boltzmann at T_end (annealing is over), learning on: exactly the next training episode;
- **(b) greedy, learning on**: ``argmax_a Q``, with the updates of training going on;
- **(c) greedy, learning off**: the greedy reading, from a training start;
- **(d) T_end, learning off**: the training policy's sampling, with the network frozen.

(a) vs (d) isolates learning within the episode at fixed exploration; (b) vs (c) the same for the greedy policy;
(a) vs (b) and (c) vs (d) isolate exploration at fixed learning.

Two more modes test a rival explanation of (a) - d (issue "trust", pre-registered in
:data:`famula_lib.experiments.registry.trust_plan.RIVAL_MODES`; read by
:func:`famula_lib.experiments.reading.trust_rules.rival_reading`):

- **(e) T_end, learning on, the episode withheld**: the updates go on but the episode's own transitions are not
  stored (the step count and the target copies go on as in (a)), so every update samples what was stored before;
- **(f) T_end, learning off, weights jolted**: after every step each weight and bias tensor gets Gaussian noise of
  the size of one real update of it (the root mean square per element of its change per update, measured per run in
  (a)), each run's from a generator seeded by (the record's seed, the run's id).

    python -m famula_lib.experiments.studies.score_reading --variant replay100k --rival --checkpoint-dir DIR

    python -m famula_lib.experiments.studies.score_reading --world drive_50mN --profile full --setting goal_tutoring_penalty
    python -m famula_lib.experiments.studies.score_reading --profile map --seed 100 --variant replay5k --compile
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

from famula_lib.experiments.reading.tables import compare
from famula_lib.experiments.registry.settings import get_protocol, variant_setting
from famula_lib.experiments.runs.agents import final_checkpoints
from famula_lib.experiments.runs.records import RecordError, load_records, setting_dir, write_text_atomically
from famula_lib.experiments.runs.training_path import code_version
from famula_lib.learner.training import LockstepTrainer
from famula_lib.world.recording import ClockRecorder

__all__ = ["MODES", "first_reading", "load_reading", "play_modes", "reading_figure", "reading_path", "reading_summary",
           "run_score_reading"]

MODES: dict[str, tuple[str, bool | str, str]] = {  # name -> (policy, learning: on, off, withheld, jolted; label)
    "a": ("explore", True, "(a) as in training: T_end, learning on"),
    "b": ("greedy", True, "(b) greedy, learning on"),
    "c": ("greedy", False, "(c) greedy, learning off"),
    "d": ("explore", False, "(d) T_end, learning off"),
    "e": ("explore", "withheld", "(e) T_end, learning on, the episode withheld"),
    "f": ("explore", "jolted", "(f) T_end, learning off, weights jolted"),
}
FOUR = ("a", "b", "c", "d")
RIVAL = ("a", "d", "e", "f")


def _trainer_from(checkpoint: Path, setting, world: str, protocol, compile: bool, spec=None):
    """The trainer of a kept checkpoint, its state loaded; its learner and task are ``spec``'s (the record's own
    :class:`~famula_lib.experiments.registry.spec.RunSpec`) where given, else the setting's in ``world``."""
    state = torch.load(checkpoint, weights_only=False)
    t = state["trainer"]
    config = spec.dqn if spec is not None else setting.config()
    factory = spec.env_factory() if spec is not None else setting.env_factory(world, protocol.steps_per_episode)
    trainer = LockstepTrainer(config, seed=t["seed"], run_ids=list(t["run_ids"]),
                              steps_per_episode=protocol.steps_per_episode, eval_greedy=False, compile=compile,
                              env_factory=factory, recorder=ClockRecorder())
    trainer.load_state_dict(t)
    return trainer


def _set_mode(trainer, policy: str, learning: bool | str) -> None:
    """``policy``: "greedy" or "explore"; ``learning``: True, False, "withheld" (mode e) or "jolted" (mode f, whose
    noise :func:`_jolt` adds)."""
    agent = trainer.agent
    if policy == "greedy":
        def act(obs, progress):  # eq. 9; the entropy record still reads the Q-values acted on
            q = torch.from_numpy(agent.q_values(obs))
            agent.last_q = q
            return q.argmax(dim=-1).numpy(), None

        agent.act = act
    if learning is False or learning == "jolted":
        agent.learn = lambda: None
    if learning == "withheld":  # the step count and the target copies go on; nothing new enters the replay
        def observe(obs, actions, rewards, next_obs, terminated=None):
            agent.steps += 1
            if agent.steps % agent.config.tau == 0:
                agent.update_target()

        agent.observe = observe


def _measure_updates(trainer) -> list:
    """Wrap the agent's ``learn`` so that each update's change of every parameter tensor is summed, squared, per
    run; returns the list the sums go into (``[sums (R,) per tensor, updates]``)."""
    agent = trainer.agent
    params = list(agent.online.parameters())
    sums = [[torch.zeros(agent.n_runs, dtype=torch.float64) for _ in params], 0]
    learn = agent.learn

    def measured():
        before = [p.detach().clone() for p in params]
        loss = learn()
        if loss is not None:
            for k, (p, b) in enumerate(zip(params, before)):
                sums[0][k] += ((p.detach() - b).double() ** 2).flatten(1).mean(dim=1)
            sums[1] += 1
        return loss

    agent.learn = measured
    return sums


def _jolt(trainer, rms: list, seed: int) -> None:
    """Mode (f): after every step (in place of the update) add N(0, rms^2) to every parameter tensor of every run,
    each run's noise from a generator of its own, seeded by (``seed``, its run id): a run's noise does not depend
    on the batch it is played in."""
    agent = trainer.agent
    params = list(agent.online.parameters())
    gens = [torch.Generator().manual_seed(int(np.random.SeedSequence([int(seed), int(r)]).generate_state(1)[0]))
            for r in trainer.run_ids]

    def jolt():
        with torch.no_grad():
            for p, r in zip(params, rms):
                noise = torch.stack([torch.randn(p.shape[1:], generator=g, dtype=p.dtype) for g in gens])
                p.add_(noise * r.to(p.dtype).view(-1, *([1] * (p.dim() - 1))))

    agent.learn = jolt


def play_modes(checkpoints: list[Path], setting: str, world: str, profile: str, modes=FOUR,
               compile: bool = False, variant: str = "faithful", spec=None) -> dict[str, np.ndarray]:
    """One episode per run in each mode, every mode from the checkpoint's state; returns mode -> scores (runs,), the
    runs in the order of ``checkpoints`` and, within one, of its run ids. Mode (f) needs (a) first in ``modes``: its
    noise has the size of (a)'s updates; ``"update_rms"`` then holds them (runs, tensors). ``spec``: the record's
    stored :class:`~famula_lib.experiments.registry.spec.RunSpec`, whose learner and task the networks are played
    with (default: the registered setting's)."""
    if "f" in modes and (("a" not in modes) or modes.index("a") > modes.index("f")):
        raise ValueError("mode f needs mode a before it (its noise has the size of a's updates)")
    s, protocol = variant_setting(setting, variant, world), get_protocol(profile)
    out: dict[str, list] = {m: [] for m in modes}
    rms_rows: list = []
    for ckpt in checkpoints:
        rms = None
        for m in modes:
            policy, learning, _ = MODES[m]
            trainer = _trainer_from(ckpt, s, world, protocol, compile, spec)
            _set_mode(trainer, policy, learning)
            sums = _measure_updates(trainer) if m == "a" and "f" in modes else None
            if m == "f":
                _jolt(trainer, rms, trainer.seed)
            out[m].append(trainer.run_episode().scores)
            if sums is not None:
                rms = [(t / max(sums[1], 1)).sqrt() for t in sums[0]]
                rms_rows.append(np.stack([r.numpy() for r in rms], axis=1))
    result = {m: np.concatenate(v) for m, v in out.items()}
    if rms_rows:
        result["update_rms"] = np.concatenate(rms_rows)
    return result


def reading_path(setting: str, profile: str, world: str, out: Path | None = None, variant: str = "faithful",
                 rival: bool = False) -> Path:
    """``score_reading.json`` beside the setting's records (``score_reading_rival.json`` for modes a, d, e, f)."""
    name = "score_reading_rival.json" if rival else "score_reading.json"
    return setting_dir(variant_setting(setting, variant, world), profile, out, world) / name


def run_score_reading(setting: str, profile: str, world: str, seed: int = 0, checkpoint_dir: Path | None = None,
                      out: Path | None = None, compile: bool = False, variant: str = "faithful",
                      rival: bool = False) -> Path:
    """Play every run of a finished setting whose final networks are kept (the sweep's final checkpoints) in the
    four modes (``rival``: modes a, d, e, f), and write ``score_reading.json`` (``score_reading_rival.json``) beside
    its records (with the records' identity, the runs played and the code's commit)."""
    resolved = variant_setting(setting, variant, world)
    records = load_records(resolved, profile, out, seed=seed, world=world)
    ckpts = final_checkpoints(resolved.name, profile, world, seed, checkpoint_dir)
    if not ckpts:
        raise RecordError(f"no kept final checkpoint of {setting!r} ({world}, {profile}): train it with "
                          f"`python -m famula_lib sweep` (which keeps them)")
    start = time.perf_counter()
    scores = play_modes(ckpts, setting, world, profile, modes=RIVAL if rival else FOUR, compile=compile,
                        variant=variant, spec=records.spec)
    update_rms = scores.pop("update_rms", None)
    runs = [int(r) for c in ckpts for r in torch.load(c, weights_only=False, mmap=True)["trainer"]["run_ids"]]
    payload = {"setting": resolved.name, "profile": profile, "world": world, "seed": seed, "run_ids": runs,
               "fingerprint": records.meta.get("fingerprint"), "git_commit": code_version(),
               "seconds": time.perf_counter() - start, "update": "compiled" if compile else "eager",
               "modes": {m: MODES[m][2] for m in scores},
               "scores": {m: v.tolist() for m, v in scores.items()},
               **({} if update_rms is None else {"update_rms": update_rms.tolist()}),
               "train_last10": records.scores[runs, -10:].mean(axis=1).tolist(),
               "greedy_last10": (records.arrays["greedy_scores"][runs, -10:].mean(axis=1).tolist()
                                 if "greedy_scores" in records.arrays else None)}
    path = reading_path(setting, profile, world, out, variant, rival)
    write_text_atomically(path, json.dumps(payload, indent=1) + "\n")
    return path


def load_reading(setting: str, profile: str, world: str, out: Path | None = None,
                 variant: str = "faithful", rival: bool = False) -> dict | None:
    path = reading_path(setting, profile, world, out, variant, rival)
    return json.loads(path.read_text()) if path.exists() else None


def first_reading(world: str, settings: tuple[str, ...] = ("goal_tutoring_penalty", "goal"), profile: str = "full",
                  out: Path | None = None) -> dict | None:
    """The score reading of the first of ``settings`` that has one in ``world`` (the paper's best setting first)."""
    return next((r for r in (load_reading(s, profile, world, out) for s in settings) if r), None)


def reading_summary(data: dict) -> str:
    """What the four modes say, in sentences with their numbers (means over runs, 95 % bootstrap intervals of the
    paired per-run differences)."""
    s = {m: np.asarray(v, dtype=float) for m, v in data["scores"].items()}
    mean = {m: float(v.mean()) for m, v in s.items()}

    def diff(a: str, b: str) -> str:
        return compare(s[a] - s[b]).text(1)

    text = (f"From the same starts, after {data['setting']}'s last training episode in `{data['world']}` "
            f"({len(s['a'])} runs): (a) as in training {mean['a']:.1f} %, (b) greedy with learning on {mean['b']:.1f} "
            f"%, (c) greedy with learning off {mean['c']:.1f} %, (d) T_end with learning off {mean['d']:.1f} %. ")
    text += (f"Learning within the episode adds {diff('a', 'd')} points at T_end (a - d) and {diff('b', 'c')} points "
             f"greedily (b - c); exploration at fixed learning adds {diff('a', 'b')} points with learning on (a - b) "
             f"and {diff('d', 'c')} with learning off (d - c). ")
    a_d, d_c = compare(s["a"] - s["d"]), compare(s["d"] - s["c"])
    if a_d.ci_low > 0 and a_d.difference >= abs(d_c.difference):
        text += ("The training score is mostly within-episode adaptation: frozen, the same networks lose most of it. "
                 "What Table I's train reading reports is the learning process, not a policy the network holds.")
    elif d_c.ci_low > 0 and d_c.difference > a_d.difference:
        text += ("The gap between the readings is mostly exploration: frozen networks sampled at T_end score above "
                 "their own argmax, so the greedy evaluation measures a policy the sampling does not follow.")
    else:
        text += "Neither learning within the episode nor exploration alone accounts for the gap with confidence."
    return text


def reading_figure(data: dict):
    """The four modes' scores, one bar per mode (mean over runs) with the runs as dots."""
    fig, ax = plt.subplots(figsize=(7.5, 3.6), layout="constrained")
    for k, (m, values) in enumerate(data["scores"].items()):
        v = np.asarray(values, dtype=float)
        ax.bar(k, v.mean(), color=f"C{k}", alpha=0.7)
        ax.plot(np.full(v.size, k) + np.linspace(-0.25, 0.25, v.size), v, ".", color="k", ms=3)
    ax.set_xticks(range(len(data["scores"])), [data["modes"][m] for m in data["scores"]], fontsize=8, rotation=12)
    ax.set(ylabel="score of the episode (%)",
           title=f"{data['setting']} in {data['world']}: one more episode from the same starts, four ways")
    return fig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.studies.score_reading", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="drive_50mN")
    parser.add_argument("--profile", default="full")
    parser.add_argument("--setting", default="goal_tutoring_penalty")
    parser.add_argument("--checkpoint-dir", type=Path, default=None)
    parser.add_argument("--compile", action="store_true")
    parser.add_argument("--variant", default="faithful",
                        help="e.g. replay100k (Table I with a replay of 100,000, a deviation from the paper's 1500)")
    parser.add_argument("--seed", type=int, default=0, help="the records' seed (the map's and the memory axis': 100)")
    parser.add_argument("--rival", action="store_true",
                        help="modes a, d, e, f (issue 'trust': the rival explanation) into score_reading_rival.json")
    args = parser.parse_args(argv)
    path = run_score_reading(args.setting, args.profile, args.world, seed=args.seed, checkpoint_dir=args.checkpoint_dir,
                             compile=args.compile, variant=args.variant, rival=args.rival)
    data = json.loads(path.read_text())
    for m, label in data["modes"].items():
        print(f"{label:40s} {np.mean(data['scores'][m]):5.1f} %")
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
