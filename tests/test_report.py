"""Table I statistics and claim verdicts on constructed records."""

import numpy as np
import pytest

from famula_lib.experiments.report import Comparison, compare, markdown_table, run_scores, table_row, verdict


def test_run_scores_average_the_last_episodes():
    s = np.array([[0, 0, 10, 20], [5, 5, 5, 5]], dtype=float)
    np.testing.assert_allclose(run_scores(s, last=2), [15.0, 5.0])
    np.testing.assert_allclose(run_scores(s, last=10), [7.5, 5.0])  # fewer episodes than asked: all of them
    with pytest.raises(ValueError, match="shape"):
        run_scores(np.zeros(3))


def test_table_row_follows_the_papers_definitions():
    scores = np.array([40.0, 50.0, 60.0, 70.0])
    row = table_row(scores)
    assert (row.score_max, row.score_avg, row.runs) == (70.0, 55.0, 4)
    assert row.sigma_avg == pytest.approx(np.std(scores))
    assert row.ci_low < 55.0 < row.ci_high and row.ci_low >= 40.0 and row.ci_high <= 70.0


def test_compare_and_verdicts():
    rng = np.random.default_rng(0)
    a, b = rng.normal(60, 3, 25), rng.normal(40, 3, 25)
    c = compare(a, b)
    assert c.difference == pytest.approx(a.mean() - b.mean())
    assert c.ci_low < c.difference < c.ci_high and c.p_improvement > 0.99
    assert verdict(c, paper_difference=20.0) == "reproduced"
    assert verdict(compare(b, a), paper_difference=20.0) == "not reproduced"  # opposite sign
    same = compare(rng.normal(50, 10, 25), rng.normal(50, 10, 25))
    assert verdict(same, paper_difference=2.0) == "inconclusive"
    assert verdict(same, paper_difference=40.0) == "not reproduced"  # rules out the paper's effect size
    assert verdict(c, paper_difference=60.0) == "direction only"  # the claimed sign, a third of the claimed size
    assert verdict(Comparison(1.0, 0.5, 1.5, 0.9), paper_difference=-3.0) == "not reproduced"


def test_markdown_table():
    text = markdown_table(["a", "b"], [["x", 1.25], ["y", 2]])
    assert text.splitlines() == ["| a | b |", "|---|---|", "| x | 1.2 |", "| y | 2 |"]


def test_claims_are_judged_from_records_and_missing_settings_say_so():
    from famula_lib.experiments.report import TABLE_CLAIMS, Claim, claim_verdict, judge_claims, table_i

    rng = np.random.default_rng(1)
    scores = {"goal": rng.normal(20, 2, (25, 100)), "goal_tutoring": rng.normal(40, 2, (25, 100))}
    rows = table_i(scores)
    assert rows["goal"].runs == 25 and 15 < rows["goal"].score_avg < 25
    judged = {c.id: v for c, _, v in judge_claims(scores)}
    assert judged["C5"] == "reproduced" and judged["C4"] == "not run"
    assert len(judged) == len(TABLE_CLAIMS)
    equal = Claim("x", "V-C", "about equal", "a", "b", -1.0, equivalence_margin=5.0)
    assert claim_verdict(equal, Comparison(0.5, -2.0, 3.0, 0.5)) == "reproduced"
    assert claim_verdict(equal, Comparison(-9.0, -12.0, -7.0, 0.1)) == "not reproduced"
    assert claim_verdict(equal, Comparison(-4.0, -8.0, 0.0, 0.3)) == "inconclusive"


def test_coverage_counts_visited_cells_of_the_first_episodes():
    from famula_lib.experiments.report import coverage

    p = np.zeros((2, 20, 4, 4))
    p[0, 0, 0, 0] = 5
    p[1, :10, :2, :] = 1
    p[1, 15, 3, 3] = 1  # after the first 10 episodes: not counted
    np.testing.assert_allclose(coverage(p, episodes=10), [1 / 16, 0.5])


def test_missing_values_give_no_verdict_instead_of_a_false_one():
    from famula_lib.experiments.report import direction_verdict, run_means

    empty = compare(np.zeros(0), np.ones(3))
    assert verdict(empty, 5.0) == "no data" and direction_verdict(empty, -1) == "no data"
    v = np.array([[np.nan, np.nan], [1.0, np.nan], [2.0, 4.0]])
    np.testing.assert_allclose(run_means(v, last=2), [1.0, 3.0])


class _FakeRecords:
    def __init__(self, setting, scores, positions=None, entropy_near=None):
        self.setting, self.scores, self.greedy_scores = setting, scores, scores
        self.positions, self.entropy_near = positions, entropy_near


def test_section_tables_and_the_claims_outside_table_i():
    from famula_lib.experiments.experiment import get_setting
    from famula_lib.experiments.report import coverage_claim, entropy_claim, section_tables

    rng = np.random.default_rng(2)
    recs = {n: _FakeRecords(get_setting(n), rng.normal(m, 1, (6, 12)))
            for n, m in (("goal", 10.0), ("goal_tutoring", 30.0), ("goal_tutoring_penalty", 31.0))}
    tables = section_tables(recs, "V-A")
    assert "Goal derived reward" in tables["table"] and "C5" in tables["train"] and "reproduced" in tables["greedy"]
    wide = np.ones((6, 12, 4, 4))
    narrow = np.zeros((6, 12, 4, 4))
    narrow[:, :, 0, :] = 1
    cmp, v = coverage_claim(_FakeRecords(None, None, positions=narrow), _FakeRecords(None, None, positions=wide))
    assert cmp.difference == pytest.approx(-0.75) and v == "reproduced"
    sharp, flat = np.full((6, 12), 0.5), np.full((6, 12), 1.7)
    cmp, v = entropy_claim(_FakeRecords(None, None, entropy_near=flat), _FakeRecords(None, None, entropy_near=sharp))
    assert cmp.difference == pytest.approx(1.2) and v == "not reproduced"
