"""Table I in the chosen world, its records: the world the learnability rule chose (notebook 08,
``results/learnability/choice.json``), the finished records of every setting there (the paper's learner, one update
per environment step) and of its sensitivity study (a replay of 100,000), each with the names of those still
pending; and which sensitivity records go with a world's Table I. What the reader is shown of them is
:mod:`famula_lib.experiments.paper.chosen_world_report`.
"""

from __future__ import annotations

import json
from pathlib import Path

from famula_lib.paths import REPO_ROOT

__all__ = ["chosen_world", "chosen_world_records", "load_choice", "sensitivity_plan"]

RESULTS_DIR = REPO_ROOT / "results"


def load_choice(out: Path | None = None) -> dict:
    """``results/learnability/choice.json`` (under ``out`` where given) as written; ``{}`` where there is none."""
    path = (out if out is not None else RESULTS_DIR) / "learnability" / "choice.json"
    return json.loads(path.read_text()) if path.exists() else {}


def chosen_world(out: Path | None = None) -> str | None:
    """The world the rule chose, where its choice is final; else ``None``."""
    choice = load_choice(out)
    return choice.get("chosen_world") if choice.get("final") else None


def chosen_world_records(world: str, profile: str = "full", seed: int = 0, out: Path | None = None
                         ) -> tuple[dict, list[str]]:
    """``(records, pending)``: the finished records of every setting of ``world``'s registry, and the names of
    those not finished."""
    from famula_lib.experiments.registry.settings import settings_for
    from famula_lib.experiments.runs.records import RecordError, load_records

    records, pending = {}, []
    for name in settings_for(world):
        try:
            records[name] = load_records(name, profile, out, seed=seed, world=world)
        except RecordError:
            pending.append(name)
    return records, pending


SENSITIVITY_LONG = ("sensitivity_long", "replay100k")  # profile, variant: the chosen world's sensitivity study


def sensitivity_plan(world: str, profile: str) -> list[tuple[str, str]]:
    """``[(profile, variant), ...]``: the sensitivity records that go with ``world``'s Table I at ``profile`` (what
    ``train --sensitivity`` and ``sweep --sensitivity`` add). In the chosen world (the project's
    ``results/learnability/choice.json``): at the full profile, the replay-100,000 study of 8 runs x 100 episodes
    (:data:`SENSITIVITY_LONG`), at any other none (``paper_results`` shows the chosen world's study at full only).
    In any other world: each variant that the first world's sensitivity study reports, at the profile that goes
    with ``profile`` (full -> sensitivity, quick -> smoke)."""
    from famula_lib.experiments.reading.tables import SENSITIVITY_VARIANTS
    from famula_lib.experiments.registry.settings import SENSITIVITY_PROFILE

    if profile not in SENSITIVITY_PROFILE:
        raise ValueError(f"--sensitivity goes with the profiles {', '.join(SENSITIVITY_PROFILE)}, not {profile!r}")
    if world == chosen_world():
        return [SENSITIVITY_LONG] if profile == "full" else []
    return [(SENSITIVITY_PROFILE[profile], variant) for variant in SENSITIVITY_VARIANTS]


def sensitivity_records(world: str, seed: int = 0, out: Path | None = None) -> tuple[dict, list[str]]:
    """``(records, pending)`` of the chosen world's sensitivity study: every learning setting under the replay of
    100,000, profile ``sensitivity_long`` (8 runs x 100 episodes), keyed by the setting's own name."""
    from famula_lib.experiments.registry.settings import settings_for, variant_setting
    from famula_lib.experiments.runs.records import RecordError, load_records

    profile, variant = SENSITIVITY_LONG
    records, pending = {}, []
    for name, setting in settings_for(world).items():
        if not setting.learner:
            continue
        try:
            records[name] = load_records(variant_setting(name, variant, world), profile, out, seed=seed, world=world)
        except RecordError:
            pending.append(name)
    return records, pending
