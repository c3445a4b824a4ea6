"""What notebooks 05-07 show of a section (famula_lib/experiments/paper/sections.py): the chosen world's and the long
memory's committed records first, each section's claims in both readings and C8 / C9 per group; the first world at
the notebook's profile, read at full (never trained), trained at smoke and quick."""

from types import SimpleNamespace

import numpy as np
import pytest
from _fakes import fake_records

from famula_lib.experiments.paper import sections
from famula_lib.experiments.reading.statistics import run_scores
from famula_lib.experiments.runs.records import RecordError


@pytest.fixture(scope="module")
def groups():
    return {s: sections.section_groups(s) for s in ("V-B", "V-C")}


def test_the_committed_groups_of_a_section(groups):
    chosen, long = groups["V-B"]
    assert set(chosen.records) == {"goal_tutoring_penalty", "epsilon_greedy", "random"}
    assert "25 runs x 100 episodes" in chosen.description and chosen.figure_suffix == "_drive_50mN"
    assert {r.meta["world"] for r in chosen.records.values()} == {"drive_50mN"}
    assert {"goal_tutoring_penalty", "epsilon_greedy", "random"} <= set(long.records)
    assert long.figure_suffix == "_drive_50mN_replay100k" and "replay 100,000" in long.description
    learners = [r for n, r in long.records.items() if n != "random"]
    assert {r.setting.config().replay_capacity for r in learners} == {100_000}
    assert ("paper scale" in long.title) == ({r.scores.shape[0] for r in learners} == {25})


def test_claims_of_the_section_only_in_both_readings(groups):
    chosen, _ = groups["V-B"]
    text = sections.claims_markdown(chosen.records, "V-B", "greedy")
    assert "| C7 |" in text and "| C4 |" not in text and "verdict (rel.)" in text and "| greedy |" in text
    c = groups["V-C"][0].records
    rows = [line for line in sections.claims_markdown(c, "V-C").splitlines() if line.startswith("| C")]
    assert [r.split("|")[1].strip() for r in rows] == ["C10a", "C10b", "C11"]


def test_c8_and_c9_one_row_per_group(groups):
    b = sections.extra_claims_markdown(groups["V-B"], "V-B")
    assert b.count("| C8 |") == 2 and all(g.title in b for g in groups["V-B"])
    c = sections.extra_claims_markdown(groups["V-C"], "V-C")
    assert c.count("| C9 |") == 2 and c.count("| C9b |") == 2
    assert sections.extra_claims_markdown(groups["V-B"], "V-A") == ""
    assert sections.extra_claims({"goal": None}, "V-C") == []  # a setting it needs is missing


def test_the_first_world_is_read_at_full_and_trained_only_at_small_profiles(tmp_path, monkeypatch):
    with pytest.raises(RecordError, match="no finished records"):
        sections.first_world_group("V-C", "full", out=tmp_path)  # nothing there: an error, never a training run
    calls = []

    def fake_run_setting(name, profile, out=None, seed=0, progress=True):
        calls.append((name, profile, seed))
        return SimpleNamespace(scores=np.zeros((2, 2)))

    monkeypatch.setattr(sections, "run_setting", fake_run_setting)
    group = sections.first_world_group("V-B", "smoke", seed=3, out=tmp_path)
    assert calls == [("goal_tutoring_penalty", "smoke", 3), ("epsilon_greedy", "smoke", 3), ("random", "smoke", 3)]
    assert group.figure_suffix == "" and "2 runs x 2 episodes" in group.description and "trained" in group.description
    calls.clear()
    assert "random" not in sections.first_world_group("V-C", "quick", out=tmp_path).records  # 06 trains no random
    assert [c[0] for c in calls] == ["goal_tutoring_penalty", "no_regularization", "l2", "dropout"]
    with pytest.raises(ValueError, match="not 'sensitivity'"):
        sections.first_world_group("V-A", "sensitivity")
    with pytest.raises(ValueError, match="unknown section"):
        sections.chosen_group("V-D")


def test_the_teach_profile_trains_every_setting_small_in_its_world_with_its_learner(tmp_path, monkeypatch):
    from famula_lib.experiments.registry.settings import TEACH, get_protocol

    calls = []

    def fake_run_setting(setting, profile, out=None, seed=0, progress=True, world="plausible"):
        calls.append((setting.name, profile, seed, world, setting.config().replay_capacity, setting.learner))
        return SimpleNamespace(scores=np.zeros((2, 12)))

    monkeypatch.setattr(sections, "run_setting", fake_run_setting)
    group = sections.profile_group("V-C", "teach", seed=1, out=tmp_path)
    assert [c[0] for c in calls] == ["goal_tutoring_penalty__teach", "no_regularization__teach", "l2__teach",
                                     "dropout__teach", "random__teach"]
    assert {c[1:4] for c in calls} == {("teach", 1, TEACH.world)}
    assert {c[4] for c in calls if c[5]} == {100_000}
    assert group.key == "teach" and group.figure_suffix == f"_{TEACH.world}_teach" and "2 runs x 12" in group.description
    assert (get_protocol("teach").runs, get_protocol("teach").episodes) == (2, 12)
    calls.clear()
    monkeypatch.setattr(sections, "first_world_group", lambda *a, **k: "first world")
    assert sections.profile_group("V-A", "quick") == "first world" and calls == []  # every other profile: the aside


def test_the_makefile_trains_the_teach_profile_where_the_registry_says():
    from pathlib import Path

    from famula_lib.experiments.registry.settings import TEACH, VARIANTS, records_profile

    make = (Path(__file__).resolve().parents[1] / "Makefile").read_text()
    assert f"TEACH_WORLD := {TEACH.world}\n" in make and f"--variant {TEACH.variant}" in make
    assert VARIANTS[TEACH.variant] == {"replay_capacity": 100_000, "anneal_episodes": 5.0}
    assert records_profile("teach") == "full" and records_profile("quick") == "quick"
    with pytest.raises(ValueError, match="unknown profile"):
        records_profile("teech")


def test_one_claims_table_per_section_from_the_answers_own_cells(groups):
    from famula_lib.experiments.paper.answer import answer_cells

    for section, gs in groups.items():
        table = sections.section_answer_table(gs, section)
        rows = [line.split(" | ") for line in table.splitlines()[2:]]
        assert [r[0].lstrip("| ").split()[0] for r in rows] == list(sections.SECTION_CLAIMS[section])
        for g, column in zip(gs, (2, 3)):
            cells = answer_cells(g.records)
            assert [r[column].rstrip(" |") for r in rows] == [cells[c] for c in sections.SECTION_CLAIMS[section]]


def _fake_group(levels: dict[str, float], title: str = "fake", runs: int = 6, episodes: int = 12):
    """A section's group of fake records: each setting's scores around its level (sd 0.3, clipped at 0), greedy
    scores half the training scores, with visits and entropies; each group drawn afresh from seed 0."""
    records = fake_records(levels, np.random.default_rng(0), runs=runs, episodes=episodes, sd=0.3, clip=True,
                           greedy_share=0.5, visits=True)
    return sections.Group("fake", title, "", records, "")


def test_three_short_bullets_name_the_best_the_claims_that_hold_and_learning_off():
    paperlike = _fake_group({"goal": 38, "goal_tutoring": 53, "goal_tutoring_penalty": 59, "random": 3}, "like")
    flat = _fake_group({"goal": 20, "goal_tutoring": 20, "goal_tutoring_penalty": 20}, "flat")
    text = sections.section_bullets([paperlike, flat], "V-A")
    lines = text.splitlines()
    assert len(lines) == 3 and all(line.startswith("- **") for line in lines) and len(text.split()) <= 150
    assert "like: Goal derived + tutoring + penalty (Boltzmann, L1) 59." in lines[0]
    assert "(random policy 3." in lines[0] and lines[0].count("random policy") == 1  # flat has no random row
    assert "like: 3 of 3 (C4 reproduced, C5 reproduced, C6 reproduced)" in lines[1]
    assert "flat: 0 of 3 (C4 not reproduced" in lines[1]
    assert "like: 29." in lines[2]  # its greedy scores are half its training scores
    assert "flat: 0 of 2 (C7 not run, C8 not run)" in sections.section_bullets([flat], "V-B")
    with pytest.raises(ValueError, match="none of section V-B"):
        sections.section_bullets([_fake_group({"goal": 20})], "V-B")


def test_exploration_exercise_2s_worked_answer_holds_on_the_committed_records(groups):
    """Notebook 06's exercise 2 ("one run is not a scheme") and its worked answer: in the long memory, each scheme's
    runs spread over many times the gap between the two means, and the best run of either beats the other's worst."""
    _, long = groups["V-B"]
    boltzmann, epsilon = (run_scores(long.records[n].scores) for n in ("goal_tutoring_penalty", "epsilon_greedy"))
    gap = abs(boltzmann.mean() - epsilon.mean())
    assert epsilon.max() > boltzmann.min() and boltzmann.max() > epsilon.min()
    for runs in (boltzmann, epsilon):
        assert runs.max() - runs.min() > 3 * gap
