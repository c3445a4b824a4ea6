"""The Optuna search (famula_lib/experiments/studies/optuna_search.py): the space is drawn as declared, trials train through
the real trainer and report each episode, a killed search resumes from its SQLite storage, pruning can stop a trial,
and the summary ranks trials and parameters. Tiny trials (1 run x 3 episodes x 40 steps)."""

from __future__ import annotations

import json

import optuna

from famula_lib.experiments.studies import optuna_search as os_


def test_sample_config_stays_in_the_space():
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(20):
        cfg = os_.sample_config(study.ask())
        assert 1e-4 <= cfg["learning_rate"] <= 3e-3 and 0.9 <= cfg["gamma"] <= 0.995
        assert cfg["tau"] in (250, 500, 1000, 2000) and cfg["train_frequency"] in (1, 2, 4)
        assert cfg["loss"] in ("huber", "mse") and 1e-3 <= cfg["temperature_end"] <= 0.1


def test_a_study_runs_resumes_and_summarises(tmp_path):
    kw = {"world": "drive_50mN", "runs": 1, "episodes": 3, "steps": 40, "n_startup": 2, "warmup": 1, "out": tmp_path}
    first = os_.run_study(trials=2, **kw)
    assert first["states"]["complete"] + first["states"]["pruned"] == 2
    assert first["best"] is not None and set(first["best"]["params"]) == set(os_.SPACE)
    assert all(t["episodes"] >= 1 for t in first["trials"])
    db = tmp_path / "drive_50mN" / "optuna" / "study.db"
    assert db.exists()
    # a trial left running by a killed search is marked failed, and the study goes on to the asked number
    study = os_._study("drive_50mN", f"sqlite:///{db}", 2, 1)
    study.ask()
    second = os_.run_study(trials=3, **kw)
    assert second["states"]["fail"] == 1 and second["states"]["complete"] + second["states"]["pruned"] == 3
    assert [t["number"] for t in second["trials"]][:2] == [0, 1]  # the first two trials kept, not rerun
    saved = json.loads((tmp_path / "drive_50mN" / "optuna" / "summary.json").read_text())
    assert saved["states"] == second["states"]
    assert os_.load_summary("drive_50mN", tmp_path) == saved and os_.load_summary("drive_75mN", tmp_path) is None
    # paper_results.md's section of the search: the trials, the best trial's value and choices, the importances
    from famula_lib.experiments.paper.chosen_world_report import search_markdown

    text = "\n".join(search_markdown("drive_50mN", tmp_path))
    assert "### The search in `drive_50mN`" in text and f"{saved['best']['value']:.1f} %" in text
    assert f"{saved['states']['fail']} fail" in text and "figures/optuna_drive_50mN.png" in text
    assert all(f"{name} = " in text for name in saved["best"]["params"])
    assert all(t["seconds"] > 0 for t in saved["trials"] if t["state"] == "complete")
    assert " min of wall time in trials" in text
    groups = os_.by_category(saved)
    assert set(groups) == {"tau", "train_frequency", "loss"}
    n_complete = saved["states"]["complete"]
    assert all(sum(n for _, n, _ in rows) == n_complete for rows in groups.values())
    assert f"- loss: {groups['loss'][0][0]}: {groups['loss'][0][1]}, {groups['loss'][0][2]:.1f} %" in text
    assert "figures/" not in "\n".join(search_markdown("drive_50mN", tmp_path, figure_links=False))  # a notebook's
    assert "Pending (`python -m famula_lib.experiments.studies.optuna_search --world drive_75mN`)" in "\n".join(
        search_markdown("drive_75mN", tmp_path))
    fig = os_.summary_figure(second)
    assert len(fig.axes) == 2
    drawn = [ln for ln in fig.axes[0].lines if ln.get_marker() == "o"]
    assert len(drawn) == sum(t["state"] in ("complete", "pruned") and t["value"] is not None for t in second["trials"])


def test_the_pruner_stops_a_trial_below_the_median():
    pruner = optuna.pruners.MedianPruner(n_startup_trials=1, n_warmup_steps=0)
    study = optuna.create_study(direction="maximize", pruner=pruner)
    good = study.ask()
    for e in range(3):
        good.report(50.0, e)
    study.tell(good, 50.0)
    bad = study.ask()
    bad.report(1.0, 0)
    assert bad.should_prune()


def test_by_category_averages_complete_trials_only():
    trial = lambda state, value, **p: {"state": state, "value": value, "params": p}
    summary = {"trials": [trial("complete", 10.0, train_frequency=1, loss="huber"),
                          trial("complete", 20.0, train_frequency=1, loss="mse"),
                          trial("complete", 3.0, train_frequency=4, loss="huber"),
                          trial("pruned", 1.0, train_frequency=2, loss="huber")]}
    groups = os_.by_category(summary)
    assert groups["train_frequency"] == [(1, 2, 15.0), (4, 1, 3.0)]  # 2 left out: only a pruned trial drew it
    assert groups["loss"] == [("huber", 2, 6.5), ("mse", 1, 20.0)] and groups["tau"] == []
