"""The "what we found" of notebooks 01-03 (famula_lib/experiments/reading/findings.py) and where the report is written
(famula_lib/experiments/paper/paper_results.py)."""

import numpy as np


def test_only_the_full_profile_writes_the_committed_paper_results(tmp_path):
    from famula_lib.experiments.paper.paper_results import paper_results_path

    assert paper_results_path("full", tmp_path) == tmp_path / "paper_results.md"
    for profile in ("smoke", "quick", "search"):
        assert paper_results_path(profile, tmp_path) == tmp_path / "build" / f"paper_results_{profile}.md"
    assert paper_results_path("quick").name == "paper_results_quick.md"  # the default root: this repository


def test_findings_of_notebooks_01_to_03_follow_their_numbers():
    from famula_lib.experiments.reading.findings import model_findings, q_network_findings, scenario_findings

    good = scenario_findings(2.0, 0.6, {2.0: 7, 3.0: 11}, 0.1, np.array([2.0, 3.0]), np.array([20.0, 30.0]))
    assert "2.00 times larger" in good and "11 steps (1.1 s)" in good and "C1 holds" in good
    assert "C1 does not hold" in scenario_findings(1.0, 0.6, {3.0: 1}, 0.1, np.ones(2), np.ones(2))
    counts = {"scripted": {"goal": 40, "tutoring": 3, "boundary_penalty": 0, "stall_penalty": 0},
              "wall": {"goal": 0, "tutoring": 0, "boundary_penalty": 50, "stall_penalty": 40}}
    text = model_findings(counts, 0.97, True)
    assert "goal-derived reward fires in scripted (40)," in text and "boundary penalty in wall (50)" in text
    assert "T cancels" in text and "different distributions" in model_findings(counts, 0.5, False)
    summary = {"dead_fraction_relu": 0.244, "dead_fraction_relu_max": 0.346, "dead_fraction_relu_init": 0.145,
               "dead_fraction_elu": 0.019, "dead_fraction_elu_init": 0.03, "verdict_c2": "reproduced",
               "mean_max_q_dqn": 2.22, "mean_max_q_double": 0.74, "q_minus_return_dqn": 9.15,
               "q_minus_return_double": 1.19, "verdict_c3": "not reproduced"}
    text = q_network_findings(summary)
    assert "24.4 %" in text and "14.5 % at initialisation" in text and "C2, judged on the change" in text
    assert text.endswith("C3 is not reproduced.")
