"""Groups: several tasks that share the learner's config, trained as one lock-step batch (the map's runner)."""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from famula_lib.experiments.registry.settings import Setting, get_protocol
from famula_lib.experiments.registry.spec import RunSpec, spec_of_setting
from famula_lib.experiments.runs.records import (
    CHECKPOINT_DIR,
    SettingRecords,
    load_records,
    record_identity,
    setting_dir,
    write_record,
)
from famula_lib.experiments.runs.training_path import record_meta, train_resumably

__all__ = ["run_group"]


def run_group(tasks: list[tuple[Setting, str]] | list[RunSpec], profile: str | None = None, out: Path | None = None,
              seed: int = 0, progress: bool = True, checkpoint_dir: Path | None = None, position: int = 0,
              compile: bool = False) -> list[SettingRecords]:
    """Train several tasks -- (setting, world) pairs under ``profile`` and ``seed``, or :class:`RunSpec` s (which name
    their own; one profile and seed for all), that share the learner's config and ray count -- as one lock-step
    batch, resumably, and write each task's records exactly as :func:`run_setting` would, its spec included (run r of
    a batch equals run r alone, whatever else shares the batch: tested). A batch of many runs amortises the update's
    fixed cost (~3 ms per lock-step whether 4 or 25 networks learn), so a map of 6 worlds x 4 runs costs about what
    one setting of 25 runs does. Finished tasks are loaded, not rerun."""
    if tasks and all(isinstance(t, RunSpec) for t in tasks):
        specs = list(tasks)
        if len({(s.protocol, s.seed) for s in specs}) > 1:
            raise ValueError(f"the specs of a group must share one protocol and seed: {[s.name for s in specs]}")
        protocol, seed = specs[0].protocol, specs[0].seed
        profile = protocol.name
        tasks = [(s.to_setting(), s.world) for s in specs]
    else:
        protocol = get_protocol(profile)
        specs = [spec_of_setting(s, w, protocol, seed) for s, w in tasks]
    spec_of = {(s.name, w): spec for (s, w), spec in zip(tasks, specs)}
    todo = [(s, w) for s, w in tasks if not (setting_dir(s, profile, out, w) / "meta.json").exists()]
    if todo:
        if any(not spec_of[s.name, w].learns for s, w in todo):
            raise ValueError("a group trains learners only; run the random baseline with run_setting")
        configs = {spec_of[s.name, w].dqn for s, w in todo}
        rays = {s.n_rays for s, _ in todo}
        if len(configs) != 1 or len(rays) != 1:
            raise ValueError(f"the tasks of a group must share the learner's config and n_rays: "
                             f"{[(s.name, w) for s, w in todo]}")
        identities = [record_identity(s, protocol, seed, w) for s, w in todo]
        R, T = protocol.runs, protocol.steps_per_episode
        folder = (checkpoint_dir if checkpoint_dir is not None else CHECKPOINT_DIR) / "groups"

        def checkpoint(with_update: list) -> Path:  # named by the tasks' identities, each with the update path
            key = hashlib.sha256(json.dumps(with_update, sort_keys=True).encode()).hexdigest()[:12]
            return folder / f"{profile}_{key}.pt"

        bar = None
        if progress:
            from tqdm.auto import tqdm  # lazy: tqdm.auto's import writes to stderr in a notebook

            bar = tqdm(total=protocol.episodes, unit="episode", position=position,
                       desc=f"group of {len(todo)} [{profile}]: {todo[0][0].name} in {todo[0][1]}, ...")

        def each_episode(trainer, record) -> None:
            if bar is not None:
                bar.n = trainer.episode
                if record is not None:
                    bar.set_postfix(score=f"{record.scores.mean():.1f}%")
                bar.refresh()

        start = time.perf_counter()
        trained = train_resumably(next(iter(configs)), [spec_of[s.name, w].env_factory() for s, w in todo
                                                        for _ in range(R)],
                                  [r for _ in todo for r in range(R)], seed, T, protocol.episodes, checkpoint,
                                  identities, compile, each_episode, "group")
        if bar is not None:
            bar.close()
        wall = time.perf_counter() - start
        labels = [f"{s.name} in {w}" for s, w in todo]
        for i, ((s, w), identity) in enumerate(zip(todo, identities)):
            arrays = {name: values[i * R:(i + 1) * R] for name, values in trained.arrays.items()}
            write_record(setting_dir(s, profile, out, w), arrays,
                         record_meta(identity, wall, w, spec=spec_of[s.name, w].to_json(),
                                     train_seconds_of_group=trained.meta["train_seconds"],
                                     trained_in_group=labels, update=trained.meta["update"]))
        trained.checkpoint.unlink(missing_ok=True)
    found = []
    for s, w in tasks:  # a record found rather than trained here is reused only where the code that runs now made it
        records = load_records(spec_of[s.name, w], out=out, check_code=(s, w) not in todo)
        records.setting = s
        found.append(records)
    return found
