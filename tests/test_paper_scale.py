"""Table I at the paper's scale (issue "answer", item 1): the committed runs 0-7 of the sensitivity study are adopted
as runs 0-7, and with runs trained after them they make the record that one batch of every run would make."""

import numpy as np
import pytest

from famula_lib.experiments.registry.settings import BEST, PROFILES, Protocol, variant_setting
from famula_lib.experiments.runs.records import RecordError, load_records, run_setting
from famula_lib.experiments.runs.sweep import run_sweep
from famula_lib.experiments.runs.sweep_tasks import plan_sweep
from famula_lib.experiments.studies import paper_scale

WORLD = paper_scale.WORLD


@pytest.fixture
def profiles(monkeypatch):
    monkeypatch.setitem(PROFILES, "t_src", Protocol("t_src", runs=2, episodes=2, steps_per_episode=60,
                                                    calibration_episodes=1))
    monkeypatch.setitem(PROFILES, "t_dst", Protocol("t_dst", runs=4, episodes=2, steps_per_episode=60,
                                                    calibration_episodes=1))
    monkeypatch.setitem(PROFILES, "t_other", Protocol("t_other", runs=4, episodes=3, steps_per_episode=60,
                                                      calibration_episodes=1))


def test_adopted_runs_and_the_runs_trained_after_them_equal_one_batch_of_every_run(tmp_path, profiles):
    setting = variant_setting(BEST, paper_scale.VARIANT, WORLD)
    out = tmp_path / "chunked"
    run_setting(setting, "t_src", out=out, world=WORLD, progress=False)
    folder = paper_scale.adopt_runs(BEST, out, source_profile="t_src", target_profile="t_dst")
    assert folder.name == "runs_000-001"
    assert paper_scale.adopt_runs(BEST, out, source_profile="t_src", target_profile="t_dst") is None  # nothing twice
    tasks = plan_sweep("t_dst", [BEST], WORLD, 0, 9, out=out, variant=paper_scale.VARIANT)
    assert [t.run_ids for t in tasks] == [(0, 1), (2, 3)]  # the adopted chunk kept, runs 2-3 planned
    result = run_sweep(tasks, workers=1, progress=False, log=tmp_path / "sweep.log")
    assert result.ok and result.merged
    merged = load_records(setting, "t_dst", out, world=WORLD)
    direct = run_setting(setting, "t_dst", out=tmp_path / "direct", world=WORLD, progress=False)
    for name, array in direct.arrays.items():
        np.testing.assert_array_equal(merged.arrays[name], array, err_msg=name)
    adopted = [c for c in merged.meta["chunks"] if "adopted_from" in c]
    assert [c["run_ids"] for c in adopted] == [[0, 1]] and adopted[0]["adopted_from"]["profile"] == "t_src"


def test_adoption_is_refused_between_protocols_of_other_episodes_or_not_fewer_runs(tmp_path, profiles):
    with pytest.raises(RecordError, match="episodes x steps differ"):
        paper_scale.adopt_runs(BEST, tmp_path, source_profile="t_src", target_profile="t_other")
    with pytest.raises(RecordError, match="not fewer"):
        paper_scale.adopt_runs(BEST, tmp_path, source_profile="t_dst", target_profile="t_src")
    with pytest.raises(RecordError, match="no finished records"):  # nothing to adopt
        paper_scale.adopt_runs(BEST, tmp_path, source_profile="t_src", target_profile="t_dst")


def test_the_preregistered_protocol():
    """The protocol as docs/preregistration.md states it: drive_50mN, seed 0, 25 x 100 x 1500, replay 100,000,
    runs 8-24 in two chunks per setting, the best setting first; the memory axis on the map's seed."""
    assert (paper_scale.WORLD, paper_scale.SEED, paper_scale.VARIANT) == ("drive_50mN", 0, "replay100k")
    p = PROFILES[paper_scale.PROFILE]
    assert (p.runs, p.episodes, p.steps_per_episode) == (25, 100, 1500)
    assert variant_setting(BEST, "replay100k", WORLD).config().replay_capacity == 100_000
    s = PROFILES[paper_scale.ADOPT_FROM]
    assert (s.runs, s.episodes, s.steps_per_episode) == (8, 100, 1500)
    assert paper_scale.LEARNING_SETTINGS[0] == BEST and len(paper_scale.LEARNING_SETTINGS) == 7
    assert paper_scale.CHUNK_RUNS == 9  # once runs 0-7 are adopted: runs 8-16 and 17-24 (see the test above)
    capacities = [variant_setting(BEST, v, WORLD).config().replay_capacity for v in paper_scale.MEMORY_VARIANTS]
    assert capacities == [1500, 5000, 15000, 50000, 100000] and paper_scale.MEMORY_SEED != paper_scale.SEED


def test_the_command_line_reports_status_and_refuses_a_bad_setting(capsys):
    assert paper_scale.main(["status"]) == 0
    assert "goal_tutoring_penalty:" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        paper_scale.main(["run", "--settings", "nonsense"])
    assert e.value.code == 2


def test_long_memory_records_are_the_paper_scale_where_complete_else_the_sensitivity_study(tmp_path, profiles):
    """Notebooks 05-07's long memory: Table I at the paper's scale where every named setting is complete, otherwise
    the sensitivity study's runs of the same learner (all or nothing, never 4 runs of one setting against 2 of
    another), saying which; the random policy's row beside either."""
    out, ck = tmp_path / "res", tmp_path / "ck"
    names = ["goal", "goal_tutoring"]
    kw = {"out": out, "profile": "t_dst", "fallback": "t_src"}

    def train(name, profile, variant=paper_scale.VARIANT):
        run_setting(variant_setting(name, variant, WORLD), profile, out=out, world=WORLD, progress=False,
                    checkpoint_dir=ck)

    with pytest.raises(ValueError, match="not a learning setting"):
        paper_scale.long_memory_records(["random"], **kw)
    empty = paper_scale.long_memory_records(names, **kw)
    assert empty.records == {} and empty.pending == tuple(names) and empty.runs == 0
    assert empty.source == "sensitivity study" and "Pending: goal, goal_tutoring" in empty.description
    for name in names:
        train(name, "t_src")
    train("random", "t_dst", "faithful")
    fallback = paper_scale.long_memory_records(names, **kw)
    assert (fallback.source, fallback.profile, fallback.runs, fallback.pending) == ("sensitivity study", "t_src", 2, ())
    assert set(fallback.records) == {*names, "random"} and fallback.records["random"].scores.shape[0] == 4
    assert "not complete yet" in fallback.description and "runs 0-1" in fallback.description
    train("goal", "t_dst")
    assert paper_scale.long_memory_records(names, **kw).source == "sensitivity study"  # goal_tutoring is not complete
    complete = paper_scale.long_memory_records(["goal"], **kw)
    assert (complete.source, complete.profile, complete.runs) == ("paper scale", "t_dst", 4)
    assert "every setting complete" in complete.description
    assert complete.records["goal"].setting.name == f"goal__{paper_scale.VARIANT}"
    assert set(paper_scale.long_memory_records(["goal"], random=False, **kw).records) == {"goal"}
