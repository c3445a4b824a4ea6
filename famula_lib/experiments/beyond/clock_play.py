"""Setting the clock, beside the transfer experiment (:mod:`famula_lib.experiments.beyond.transfer`): the task's two
references (the scripted controller that reads the true state, and the random policy) measured in ``drive_50mN``,
and an arm's best trained network watched as it sets the clock to a chosen time (notebook 09's play cell).

    python -m famula_lib.experiments.beyond.clock_play references   # writes results/drive_50mN/transfer/references.json
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch
from PIL import Image, ImageDraw

from famula_lib.experiments.beyond.transfer import LEVELS, WORLD, arm_folder
from famula_lib.experiments.registry.worlds import get_world
from famula_lib.experiments.runs.records import RESULTS_DIR, write_text_atomically
from famula_lib.experiments.runs.training_path import code_version
from famula_lib.learner.agent import DoubleDQN
from famula_lib.learner.config import DQNConfig
from famula_lib.world.policies import RandomPolicy
from famula_lib.world.render import render_scene
from famula_lib.world.set_the_clock import SetTheClockController, SetTheClockEnv, evaluate_setting

__all__ = ["REFERENCE_EPISODES", "REFERENCE_SEEDS", "load_references", "measure_references", "reference_results",
           "references_path", "watch"]

REFERENCE_EPISODES = 40
REFERENCE_SEEDS = tuple(range(10_000, 10_000 + REFERENCE_EPISODES))  # disjoint from every training reset


def references_path(out: Path | None = None) -> Path:
    """``results/drive_50mN/transfer/references.json``."""
    return (out if out is not None else RESULTS_DIR) / WORLD / "transfer" / "references.json"


def reference_results(level: str, episodes: int = REFERENCE_EPISODES) -> dict:
    """The scripted controller's and the random policy's :class:`~famula_lib.world.set_the_clock.SettingResult` at
    ``level`` in ``drive_50mN``, over the first ``episodes`` of :data:`REFERENCE_SEEDS`."""
    if not 1 <= episodes <= REFERENCE_EPISODES:
        raise ValueError(f"episodes must lie in 1..{REFERENCE_EPISODES}, got {episodes!r}")
    params, seeds = get_world(WORLD).params, REFERENCE_SEEDS[:episodes]
    return {name: evaluate_setting(make, seeds, level=level, params=params)
            for name, make in (("scripted", lambda seed: SetTheClockController()), ("random", RandomPolicy))}


def measure_references(out: Path | None = None) -> Path:
    """The scripted controller (the upper reference) and the random policy (the lower one) at both levels in
    ``drive_50mN``: success rate and mean steps over :data:`REFERENCE_EPISODES` episodes, into
    ``results/drive_50mN/transfer/references.json``."""
    start = time.perf_counter()
    rows = {}
    for level in LEVELS:
        for name, r in reference_results(level).items():
            rows[f"{name}/{level}"] = {"success_rate": r.success_rate, "mean_steps": r.mean_steps,
                                       "episodes": len(r.seeds)}
    path = references_path(out)
    write_text_atomically(path, json.dumps({"world": WORLD, "seeds": [REFERENCE_SEEDS[0], REFERENCE_SEEDS[-1]],
                                            "git_commit": code_version(), "seconds": time.perf_counter() - start,
                                            "references": rows}, indent=1) + "\n")
    return path


def watch(arm: str, level: str, target_time: tuple[int, int] | str, learning: bool = False, steps: int = 600,
          seed: int = 0, every: int = 5, size: int = 240, out: Path | None = None) -> tuple[list, dict]:
    """The arm's best trained network (``best_network.pt``) sets the clock to ``target_time`` from ``reset(seed)``:
    greedy (eq. 9), learning off or on (its replay starts empty, its updates from step 100, as in training). Returns
    the frames (PIL images, every ``every``-th step, the target and the time written on each) and what happened
    (``{"set": bool, "steps": int, "errors_deg": ...}``)."""
    path = arm_folder(arm, level, out) / "best_network.pt"
    if not path.exists():
        raise FileNotFoundError(f"{path} is not there: run the arm first (python -m "
                                f"famula_lib.experiments.beyond.transfer run --level {level})")
    kept = torch.load(path, weights_only=False)
    env = SetTheClockEnv(level=level, max_steps=steps, params=get_world(WORLD).params)
    obs, info = env.reset(seed=seed, options={"target_time": target_time})
    config = DQNConfig(**{**kept["config"], "adam_betas": tuple(kept["config"]["adam_betas"])})
    agent = DoubleDQN(config, 1, kept["obs_dim"], seeds=[seed])
    agent.online.load_state_dict({k: (v[None] if v.dim() else v) for k, v in kept["online"].items()})
    agent.update_target()
    frames, done = [], {"set": False, "steps": steps}
    hour, minute = info["target_time"]
    for t in range(1, steps + 1):
        action = int(agent.greedy(obs[None])[0])
        nxt, reward, terminated, truncated, info = env.step(action)
        if learning:
            agent.observe(obs[None], np.array([action]), np.array([reward], dtype=np.float32), nxt[None],
                          np.array([float(terminated)], dtype=np.float32))
            agent.learn()
        obs = nxt
        if t % every == 0 or t == 1 or terminated:
            img = Image.fromarray(render_scene(env.world, env.world.scan(env.n_rays))).resize((size, size))
            draw = ImageDraw.Draw(img)
            draw.rectangle((0, 0, size, 16), fill=(255, 255, 255))
            errors = ", ".join(f"{e:.0f}" for e in info["hand_errors_deg"])
            draw.text((4, 3), f"set {hour}:{minute:02d}  t = {t * env.params.step_duration:4.1f} s  off {errors} deg",
                      fill=(0, 0, 0))
            frames.append(img)
        if terminated or truncated:
            done = {"set": bool(info["success"]), "steps": t}
            break
    done["errors_deg"] = [float(e) for e in info["hand_errors_deg"]]
    return frames, done


def load_references(out: Path | None = None) -> dict | None:
    path = references_path(out)
    return json.loads(path.read_text()) if path.exists() else None




if __name__ == "__main__":
    import sys

    if sys.argv[1:] != ["references"]:
        sys.exit("usage: python -m famula_lib.experiments.beyond.clock_play references")
    print(measure_references())
