"""Table I's statistics and tables (famula_lib/experiments/reading/tables.py): a run's score, a row by the paper's
definitions, the comparison of two settings, markdown tables and the search table."""

import numpy as np
import pytest
from _fakes import C

from famula_lib.experiments.reading.tables import (
    Comparison,
    compare,
    markdown_table,
    run_scores,
    search_table_rows,
    table_row,
)


# ------------------------------------------------------------------------------------------- statistics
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


def test_compare_two_sides_and_one():
    rng = np.random.default_rng(0)
    a, b = rng.normal(60, 3, 25), rng.normal(40, 3, 25)
    c = compare(a, b)
    assert c.difference == pytest.approx(a.mean() - b.mean())
    assert c.ci_low < c.difference < c.ci_high and c.p_improvement > 0.99
    assert compare(b, a).difference == pytest.approx(-c.difference)
    one = compare(np.array([1.0, 2.0, 3.0, -1.0]))  # against 0
    assert one.difference == pytest.approx(1.25) and one.p_improvement == pytest.approx(0.75)
    assert compare(np.array([2.0, 2.0]), np.array([1.0])) == Comparison(1.0, 1.0, 1.0, 1.0)
    assert np.isnan(compare(np.zeros(0), np.ones(3)).difference)
    assert C(-1.0, 2.0).text(1) == "+0.5 [-1.0, +2.0]"



# ------------------------------------------------------------------------------------------- tables
def test_markdown_table():
    text = markdown_table(["a", "b"], [["x", 1.25], ["y", 2]])
    assert text.splitlines() == ["| a | b |", "|---|---|", "| x | 1.2 |", "| y | 2 |"]


def test_search_table_formats_each_parameter_for_itself():
    rows = [{"gamma": 0.99, "learning_rate": 0.001, "tau": 500, "temperature_start": 3.0, "loss": "mse",
             "objective_train_score": 2.3844, "greedy_score": 0.2756, "train_seconds": 86.2},
            {"gamma": 0.95, "learning_rate": 0.0003, "tau": 1000, "temperature_start": 0.3, "loss": "huber",
             "objective_train_score": 1.2, "greedy_score": 0.3, "train_seconds": 70.0}]
    keys, cells = search_table_rows(rows)
    assert keys == ["gamma", "learning_rate", "tau", "temperature_start", "loss", "objective_train_score",
                    "greedy_score"]
    assert cells == [["0.99", "0.001", "500", "3", "mse", "2.38", "0.28"],
                     ["0.95", "0.0003", "1000", "0.3", "huber", "1.20", "0.30"]]
    assert search_table_rows([]) == ([], [])
