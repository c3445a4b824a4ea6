"""Groups: several tasks that share the learner's config, trained as one lock-step batch (the map's runner)."""

from __future__ import annotations

import json
import time
from pathlib import Path

from famula_lib.experiments.registry.settings import Setting, get_protocol
from famula_lib.experiments.runs.records import (
    CHECKPOINT_DIR,
    SettingRecords,
    _identity,
    code_version,
    load_records,
    resume_from_checkpoint,
    save_checkpoint,
    setting_dir,
    stack_records,
    update_mode,
    write_record,
)

__all__ = ["run_group"]


def run_group(tasks: list[tuple[Setting, str]], profile: str, out: Path | None = None, seed: int = 0,
              progress: bool = True, checkpoint_dir: Path | None = None, position: int = 0,
              compile: bool = False) -> list[SettingRecords]:
    """Train several tasks -- (setting, world) pairs whose settings share the learner's config and ray count -- as
    one lock-step batch, resumably, and write each task's records exactly as :func:`run_setting` would (run r of a
    batch equals run r alone, whatever else shares the batch: tested). A batch of many runs amortises the update's
    fixed cost (~3 ms per lock-step whether 4 or 25 networks learn), so a map of 6 worlds x 4 runs costs about what
    one setting of 25 runs does. Finished tasks are loaded, not rerun."""
    import hashlib as _hashlib

    from famula_lib.learner.training import LockstepTrainer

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

        factories = [s.env_factory(w, T) for s, w in todo for _ in range(R)]
        run_ids = [r for _ in todo for r in range(R)]
        trainer = LockstepTrainer(next(iter(configs)), None, seed=seed, run_ids=run_ids, steps_per_episode=T,
                                  eval_greedy=True, env_factories=factories, compile=compile)
        mode = update_mode(trainer.agent)
        identities = [{**i, "update": mode} for i in identities]
        key = _hashlib.sha256(json.dumps(identities, sort_keys=True).encode()).hexdigest()[:12]
        ckpt = (checkpoint_dir if checkpoint_dir is not None else CHECKPOINT_DIR) / "groups" / f"{profile}_{key}.pt"
        resume_from_checkpoint(ckpt, identities, trainer, "group")
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=protocol.episodes, initial=trainer.episode, unit="episode", position=position,
                       desc=f"group of {len(todo)} [{profile}]: {todo[0][0].name} in {todo[0][1]}, ...")
        start = time.perf_counter()
        for record in trainer.episodes(protocol.episodes - trainer.episode):
            save_checkpoint(ckpt, identities, trainer)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(score=f"{record.scores.mean():.1f}%")
        if bar is not None:
            bar.close()
        wall = time.perf_counter() - start
        from famula_lib.experiments.runs.provenance import parts_for_world

        labels = [f"{s.name} in {w}" for s, w in todo]
        for i, ((s, w), identity) in enumerate(zip(todo, (_identity(s, protocol, seed, w) for s, w in todo))):
            rows = slice(i * R, (i + 1) * R)
            arrays = stack_records(trainer.records, rows)
            seconds = float(sum(r.seconds for r in trainer.records))
            write_record(setting_dir(s, profile, out, w), arrays,
                         {**identity, "wall_seconds_this_session": wall, "complete": True, "git_commit": code_version(),
                          "behaviour": parts_for_world(w), "train_seconds_of_group": seconds,
                          "trained_in_group": labels, "update": mode})
        ckpt.unlink(missing_ok=True)
    return [load_records(s, profile, out, seed, world=w) for s, w in tasks]
