"""What notebooks 05-07 show of a section of Table I (Section V-A reward structure, V-B exploration, V-C
regularisation): its settings' records where they differ first, the first world as an aside.

Three groups of records per section, each a :class:`Group`:

* **the chosen world** (:func:`chosen_group`): the world the learnability rule chose (``drive_50mN``), the paper's
  literal learner (a replay of 1500), 25 runs x 100 episodes (``results/drive_50mN/full/<setting>/``);
* **a long memory** (:func:`long_memory_group`): the same world and learner with a replay of 100,000, Table I at the
  paper's scale where every setting of the section is complete, else the sensitivity study's 8 runs x 100 episodes
  (:func:`famula_lib.experiments.studies.paper_scale.long_memory_records` says which);
* **the first world** (:func:`first_world_group`): ``plausible``, at the notebook's profile: read from the committed
  records at ``full`` (never trained: a missing record is an error), trained at ``smoke`` or ``quick`` (seconds to
  minutes);
* **the teach profile's** (:func:`teach_group`): every setting of the section and the random policy trained small
  (2 runs x 12 episodes) in :data:`~famula_lib.experiments.registry.settings.TEACH`'s world with its learner, where the curves
  leave the random policy's band within minutes.

:func:`profile_group` is the last part of a section notebook, "train it yourself": the teach profile's group at
``teach``, the first world's at every other profile. The first two groups are committed records, read in seconds at
every profile. :func:`claims_markdown` gives a section's
claims in the relative reading beside the absolute one (:func:`famula_lib.experiments.reading.relative.relative_rows`),
:func:`extra_claims_markdown` C8 (V-B) and C9 / C9b (V-C) as the paper states them, one row per group.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from famula_lib.experiments.paper.answer import CLAIM_NAMES, answer_cells
from famula_lib.experiments.reading.claims import EXTRA_CLAIMS_HEADER, TABLE_CLAIMS, c8_limited_area, c9_as_stated
from famula_lib.experiments.reading.relative import RELATIVE_HEADER, relative_rows
from famula_lib.experiments.reading.tables import markdown_table, measure_scores, run_scores
from famula_lib.experiments.registry.settings import LONG_REPLAY, TEACH, get_protocol, variant_setting
from famula_lib.experiments.runs.records import RecordError, load_records, run_setting
from famula_lib.experiments.studies.learnability import chosen_world
from famula_lib.experiments.studies.paper_scale import VARIANT, WORLD, long_memory_records

__all__ = ["SECTIONS", "SECTION_CLAIMS", "Group", "chosen_group", "claims_markdown", "extra_claims",
           "extra_claims_markdown", "first_world_group", "long_memory_group", "profile_group", "section_answer_table",
           "section_bullets", "section_groups", "teach_group"]

SECTIONS: dict[str, tuple[str, ...]] = {
    "V-A": ("goal", "goal_tutoring", "goal_tutoring_penalty"),
    "V-B": ("goal_tutoring_penalty", "epsilon_greedy"),
    "V-C": ("goal_tutoring_penalty", "no_regularization", "l2", "dropout"),
}
"""Each section's learning settings, in the order its notebook shows them (the paper's best setting, all three
rewards with Boltzmann and L1, is the baseline of every section)."""

FIRST_WORLD_RANDOM = {"V-A": True, "V-B": True, "V-C": False}
"""Whether a section's first-world aside trains the random policy too (07 never did: 05 and 06 show its band)."""

FIRST_WORLD = "plausible"
SMALL_PROFILES_TRAIN = ("smoke", "quick")


@dataclass(frozen=True)
class Group:
    """One group of a section's records: where they come from, in words, and the records (plain setting name ->
    :class:`~famula_lib.experiments.runs.records.SettingRecords`, ``"random"`` for the random policy's row)."""

    key: str  # "chosen", "long_memory" or "first_world"
    title: str  # short, for headings and figure titles
    description: str  # one or two sentences: which records, how many runs and episodes
    records: dict
    figure_suffix: str  # appended to a figure's file name ("" for the first world's, as its figures were named)


def _section(section: str) -> tuple[str, ...]:
    if section not in SECTIONS:
        raise ValueError(f"unknown section {section!r}; valid: {', '.join(SECTIONS)}")
    return SECTIONS[section]


def _world(world: str | None, out: Path | None) -> str:
    return world or chosen_world(out) or WORLD


def _runs(records: dict) -> str:
    shapes = sorted({r.scores.shape for n, r in records.items() if n != "random"})
    return ", ".join(f"{runs} runs x {episodes} episodes" for runs, episodes in shapes)


def chosen_group(section: str, world: str | None = None, out: Path | None = None, seed: int = 0) -> Group:
    """The section's settings and the random policy in the chosen world (``world``; default: the rule's choice,
    ``results/learnability/choice.json``), profile ``full``, the paper's literal learner. Reads only; a missing
    record is an error that names it."""
    world = _world(world, out)
    records = {n: load_records(n, "full", out, seed=seed, world=world) for n in (*_section(section), "random")}
    return Group("chosen", f"{world}, replay 1500",
                 (f"The chosen world `{world}` with the paper's literal learner (a replay of the last 1500 "
                  f"transitions), {_runs(records)} per setting (profile `full`, seed {seed})."),
                 records, f"_{world}")


def long_memory_group(section: str, out: Path | None = None) -> Group:
    """The section's settings with a replay of 100,000 in ``drive_50mN`` (and the random policy's row): Table I at
    the paper's scale where complete, else the sensitivity study's (the description says which)."""
    found = long_memory_records(_section(section), out)
    if not any(n != "random" for n in found.records):
        raise RecordError(f"no long-memory record of {', '.join(_section(section))} in {WORLD} (profiles "
                          f"full and sensitivity_long, variant {VARIANT})")
    return Group("long_memory", f"{WORLD}, replay {LONG_REPLAY:,} ({found.source})", found.description, found.records,
                 f"_{WORLD}_{VARIANT}")


def first_world_group(section: str, profile: str, seed: int = 0, out: Path | None = None,
                      progress: bool = True) -> Group:
    """The section's settings in the first world (``plausible``, one update every 4 steps) at ``profile``: at
    ``full`` the committed records are read (never trained; a missing one is a :class:`RecordError`), at ``smoke`` or
    ``quick`` they are trained where they are not recorded yet (:func:`~famula_lib.experiments.runs.records.run_setting`)."""
    get_protocol(profile)  # an unknown profile is an error that lists the valid ones
    names = (*_section(section), "random") if FIRST_WORLD_RANDOM[section] else _section(section)
    if profile == "full":
        records = {n: load_records(n, profile, out, seed=seed) for n in names}
    elif profile in SMALL_PROFILES_TRAIN:
        records = {n: run_setting(n, profile, out, seed=seed, progress=progress) for n in names}
    else:
        raise ValueError(f"the section notebooks run at full (read), smoke or quick (train), not {profile!r}")
    how = "read from the committed records" if profile == "full" else "trained here where not recorded yet"
    return Group("first_world", f"{FIRST_WORLD}, {profile}",
                 (f"The first world `{FIRST_WORLD}` (one update every 4 steps), profile `{profile}`: "
                  f"{_runs(records)} per setting, {how}."), records, "")


def teach_group(section: str, seed: int = 0, out: Path | None = None, progress: bool = True) -> Group:
    """The section's settings and the random policy at the ``teach`` profile, in :data:`~famula_lib.experiments.registry.
    settings.TEACH`'s world with its learner (variant ``teach``: a replay of 100,000, the temperature annealed over 5
    episodes): trained here where not recorded yet (``make reproduce PROFILE=teach`` trains all of them first, on
    every core: ``python -m famula_lib train --world drive_50mN --profile teach --variant teach``)."""
    names = (*_section(section), "random")
    records = {n: run_setting(variant_setting(n, TEACH.variant, TEACH.world), "teach", out, seed=seed,
                              progress=progress, world=TEACH.world) for n in names}
    return Group("teach", f"{TEACH.world}, teach",
                 (f"The teach profile: `{TEACH.world}` with a replay of {LONG_REPLAY:,} and the temperature annealed over 5 "
                  f"episodes, {_runs(records)} per setting (seed {seed}), trained here where not recorded yet; "
                  f"{TEACH.reason}."), records, f"_{TEACH.world}_teach")


def profile_group(section: str, profile: str, seed: int = 0, out: Path | None = None,
                  progress: bool = True) -> Group:
    """What a section notebook trains or reads at its profile, "train it yourself": the teach profile's group at
    ``teach`` (:func:`teach_group`), the first world's at every other profile (:func:`first_world_group`)."""
    if profile == "teach":
        return teach_group(section, seed, out, progress)
    return first_world_group(section, profile, seed, out, progress)


def section_groups(section: str, out: Path | None = None) -> tuple[Group, Group]:
    """The two committed groups a section notebook shows first: the chosen world's and the long memory's."""
    return chosen_group(section, out=out), long_memory_group(section, out)


def claims_markdown(records: dict, section: str, measure: str = "train", last: int = 10) -> str:
    """The section's claims in one reading (``"train"`` or ``"greedy"``): the relative reading (the effect as a
    fraction of the baseline's level, against the paper's own fraction) beside the absolute one (points), each with
    its verdict (:func:`famula_lib.experiments.reading.relative.relative_rows`)."""
    _section(section)
    claims = [c for c in TABLE_CLAIMS if c.section == section]
    return markdown_table(RELATIVE_HEADER, relative_rows(records, measure, last, claims))


def extra_claims(records: dict, section: str, first: int = 10, last: int = 10) -> list:
    """The section's claims outside Table I as the paper states them: C8 in V-B (epsilon-greedy's area, the first
    ``first`` episodes), C9 and C9b in V-C (L1's Q-value entropy near a hand, the last ``last`` episodes); none in
    V-A, or where a setting they need is not among ``records``."""
    _section(section)
    if section == "V-B" and {"epsilon_greedy", "goal_tutoring_penalty"} <= set(records):
        return [c8_limited_area(records["epsilon_greedy"], records["goal_tutoring_penalty"], first)]
    if section == "V-C" and {"goal_tutoring_penalty", "no_regularization"} <= set(records):
        return c9_as_stated(records["goal_tutoring_penalty"], records["no_regularization"], last)
    return []


def extra_claims_markdown(groups: Sequence[Group], section: str, first: int = 10, last: int = 10) -> str:
    """:func:`extra_claims` of every group as one table, a first column naming the group's records."""
    rows = [[g.title, *r.row()] for g in groups for r in extra_claims(g.records, section, first, last)]
    return markdown_table(("records", *EXTRA_CLAIMS_HEADER), rows) if rows else ""


SECTION_CLAIMS: dict[str, tuple[str, ...]] = {
    "V-A": ("C4", "C5", "C6"),
    "V-B": ("C7", "C8"),
    "V-C": ("C9", "C10a", "C10b", "C11"),
}
"""Each section's claims, as the answer screen names them (:data:`~famula_lib.experiments.paper.answer.CLAIM_NAMES`)."""


def section_answer_table(groups: Sequence[Group], section: str, last: int = 10) -> str:
    """The section's one claims table: its rows of the answer screen, a column per group, each cell the primary
    reading (relative, train: the effect as a fraction of the baseline's level and its verdict) by the answer's own
    :func:`~famula_lib.experiments.paper.answer.answer_cells`, so the notebook and the README cannot disagree."""
    _section(section)
    cells = [answer_cells(g.records, None, last) for g in groups]
    rows = [[f"{cid} {CLAIM_NAMES[cid][0]}", CLAIM_NAMES[cid][1], *(c[cid] for c in cells)]
            for cid in SECTION_CLAIMS[section]]
    return markdown_table(("claim", "paper", *(g.title for g in groups)), rows)


def section_bullets(groups: Sequence[Group], section: str, last: int = 10) -> str:
    """A section notebook's "what we found": three short bullets from the records, the same cells as
    :func:`section_answer_table`: each group's best learner against the random policy (train reading), how many of
    the section's claims hold in each, and what is left of the best with learning off (greedy reading)."""
    names = _section(section)

    def level(records, name, measure):
        return float(np.mean(run_scores(measure_scores(records[name], measure), last)))

    levels, held, frozen = [], [], []
    for g in groups:
        learners = [n for n in names if n in g.records]
        if not learners:
            raise ValueError(f"group {g.title!r} holds none of section {section}'s settings")
        best = max(learners, key=lambda n: level(g.records, n, "train"))
        rnd = f" (random policy {level(g.records, 'random', 'train'):.1f} %)" if "random" in g.records else ""
        levels.append(f"{g.title}: {g.records[best].setting.label} {level(g.records, best, 'train'):.1f} %{rnd}")
        cells = answer_cells(g.records, None, last)
        verdicts = [f"{cid} {cells[cid].rsplit(': ', 1)[-1]}" for cid in SECTION_CLAIMS[section]]
        n = sum(v.endswith(" reproduced") and not v.endswith("not reproduced") for v in verdicts)
        held.append(f"{g.title}: {n} of {len(verdicts)} ({', '.join(verdicts)})")
        frozen.append(f"{g.title}: {level(g.records, best, 'greedy'):.1f} %")
    return "\n".join([
        f"- **Best setting** (train reading, last {last} episodes): " + "; ".join(levels) + ".",
        "- **The paper's claims that hold** (relative reading): " + "; ".join(held) + ".",
        "- **Learning off** (the same best setting, greedy): " + "; ".join(frozen) + ".",
    ])
