"""The relative reading's verdict rules (issue "answer", item 2) and C8 / C9 as the paper states them (item 5), on
synthetic runs whose outcome is known, one test per outcome; committed before the records they judge."""

from types import SimpleNamespace

import numpy as np
import pytest

from famula_lib.experiments.reading.claims import (
    C8_SMALLEST_EFFECT,
    TABLE_CLAIMS,
    area_holding,
    c8_limited_area,
    c9_as_stated,
)
from famula_lib.experiments.reading.relative import (
    C10B_MARGIN,
    c10b_relative_verdict,
    equivalence_power,
    paper_relative_effect,
    peer_reading,
    relative_claim_verdict,
    relative_rows,
)
from famula_lib.experiments.reading.tables import relative_compare


def runs(mean: float, sd: float, n: int = 25, seed: int = 0) -> np.ndarray:
    """n run scores with exactly this mean and (population) standard deviation."""
    z = np.random.default_rng(seed).standard_normal(n)
    z = (z - z.mean()) / z.std()
    return mean + sd * z


def test_relative_compare_is_the_ratio_of_means_minus_one_with_an_interval_around_it():
    a, b = runs(38, 3, seed=1), runs(59, 3, seed=2)
    c = relative_compare(a, b)
    assert c.difference == pytest.approx(38 / 59 - 1)
    assert c.ci_low < c.difference < c.ci_high and c.ci_high - c.ci_low < 0.1
    assert relative_compare(a, b, confidence=0.90).ci_high - relative_compare(a, b, confidence=0.90).ci_low \
        < c.ci_high - c.ci_low
    assert np.isnan(relative_compare(a, np.zeros(25)).difference) and np.isnan(relative_compare([], b).difference)
    # scale-free: both sides x 4 give the same effect and interval (the point of the reading)
    c4 = relative_compare(4 * a, 4 * b)
    assert (c4.difference, c4.ci_low, c4.ci_high) == pytest.approx((c.difference, c.ci_low, c.ci_high))


def test_the_papers_relative_effects_come_from_table_i():
    by_id = {c.id: paper_relative_effect(c) for c in TABLE_CLAIMS}
    assert by_id["C4"] == pytest.approx(38 / 59 - 1) and by_id["C7"] == pytest.approx(59 / 39 - 1)
    assert by_id["C11"] == pytest.approx(5 / 59 - 1) and by_id["C10b"] is None


PAPER_C4 = 38 / 59 - 1  # -36 %


@pytest.mark.parametrize("a, b, expected", [
    (runs(9.5, 1.0, seed=1), runs(15.0, 1.0, seed=2), "reproduced"),  # -37 % at a quarter of the paper's level
    (runs(56, 1.0, seed=1), runs(59, 1.0, seed=2), "direction only"),  # -5 %, tight: short of -36 %
    (runs(65, 1.0, seed=1), runs(59, 1.0, seed=2), "not reproduced"),  # the other side
    (runs(59, 2.0, seed=1), runs(59, 2.0, seed=2), "not reproduced"),  # holds 0, rules out -36 %
    (runs(40, 25.0, n=4, seed=1), runs(59, 25.0, n=4, seed=2), "inconclusive"),  # holds 0 and -36 %
    (np.array([]), runs(59, 1.0), "no data"),
])
def test_relative_claim_verdict_every_outcome(a, b, expected):
    assert relative_claim_verdict(relative_compare(a, b), PAPER_C4) == expected


def test_the_relative_reading_reproduces_where_the_absolute_one_cannot():
    """C4 in a world at a quarter of the paper's level: -36 % of B's level is -5.4 points, never -21."""
    from famula_lib.experiments.reading.tables import compare
    from famula_lib.experiments.reading.verdicts import verdict

    a, b = runs(9.6, 0.5, seed=3), runs(15.0, 0.5, seed=4)
    assert relative_claim_verdict(relative_compare(a, b), PAPER_C4) == "reproduced"
    assert verdict(compare(a, b), 38 - 59) == "direction only"


@pytest.mark.parametrize("a, b, expected", [
    (runs(57.8, 1.0, seed=1), runs(59, 1.0, seed=2), "reproduced"),  # -2 %, within +-10 %
    (runs(66, 1.0, seed=1), runs(59, 1.0, seed=2), "not reproduced"),  # L2 better
    (runs(45, 1.0, seed=1), runs(59, 1.0, seed=2), "not reproduced"),  # worse by far more than minimally
    (runs(53, 2.0, seed=1), runs(59, 2.0, seed=2), "direction only"),  # -10 %: worse, perhaps more than minimally
    (runs(58, 15.0, n=5, seed=1), runs(59, 15.0, n=5, seed=2), "inconclusive"),
])
def test_c10b_relative_verdict_every_outcome(a, b, expected):
    assert c10b_relative_verdict(relative_compare(a, b, confidence=0.90)) == expected


def test_c10b_is_reachable_at_25_runs_when_two_settings_lie_within_a_few_percent():
    """With the paper's own spreads (L1: 3.16 / 59, no regularisation: 7.4 / 53) and a true -3 %, the 90 %
    interval lies within +-10 % in most repetitions; less often with the 95 % one, and at 8 runs less than half as often."""
    cv_l1, cv_wide = 3.16 / 59, 7.4 / 53
    assert equivalence_power(cv_l1, cv_l1) > 0.99
    assert equivalence_power(cv_wide, cv_l1) > 0.7
    assert equivalence_power(cv_wide, cv_l1, confidence=0.95) < equivalence_power(cv_wide, cv_l1)
    assert equivalence_power(cv_wide, cv_l1, runs=8) < 0.5 * equivalence_power(cv_wide, cv_l1)
    assert equivalence_power(0.1, 0.1, true_effect=-0.2) < 0.01  # a real loss of 20 % is not "minimal"
    # the approximation against simulation, with the rule itself
    rng, hits = np.random.default_rng(0), 0
    for _ in range(60):
        a, b = 57.23 * (1 + cv_wide * rng.standard_normal(25)), 59 * (1 + cv_l1 * rng.standard_normal(25))
        hits += c10b_relative_verdict(relative_compare(a, b, confidence=0.90)) == "reproduced"
    assert abs(hits / 60 - equivalence_power(cv_wide, cv_l1)) < 0.2
    assert C10B_MARGIN == 0.10


def _positions(cells_used: int, runs_: int = 6, b: int = 8, seed: int = 0) -> np.ndarray:
    """Visit counts (runs, 10 episodes, b, b) spread evenly over the first ``cells_used`` cells (+ a little noise)."""
    rng = np.random.default_rng(seed)
    p = np.zeros((runs_, 10, b * b))
    p[:, :, :cells_used] = 100 + rng.integers(0, 3, size=(runs_, 10, cells_used))
    return p.reshape(runs_, 10, b, b)


def test_area_holding_counts_the_smallest_share_of_cells_with_90_percent_of_the_visits():
    assert area_holding(_positions(64)) == pytest.approx(np.full(6, 58 / 64), abs=1 / 64)
    assert area_holding(_positions(32)) == pytest.approx(np.full(6, 29 / 64), abs=1 / 64)
    one = np.zeros((1, 10, 8, 8))
    one[0, :, 3, 3] = 5
    assert area_holding(one)[0] == pytest.approx(1 / 64)
    assert np.isnan(area_holding(np.zeros((1, 10, 8, 8)))[0])
    with pytest.raises(ValueError, match="shape"):
        area_holding(np.zeros((3, 8, 8)))


@pytest.mark.parametrize("eps_cells, boltz_cells, expected", [
    (32, 64, "reproduced"),  # half the area
    (60, 64, "direction only"),  # a limited area, but less than a tenth smaller
    (64, 40, "not reproduced"),  # epsilon covers more
    (64, 64, "not reproduced"),  # the same area: rules out a tenth less
])
def test_c8_limited_area_every_outcome(eps_cells, boltz_cells, expected):
    e = SimpleNamespace(positions=_positions(eps_cells, seed=1), meta={"world": "drive_50mN"})
    b = SimpleNamespace(positions=_positions(boltz_cells, seed=2), meta={"world": "drive_50mN"})
    r = c8_limited_area(e, b)
    assert r.verdict == expected and r.id == "C8" and str(int(100 * C8_SMALLEST_EFFECT)) in r.evidence


def test_c8_inconclusive_when_the_runs_disagree():
    rng = np.random.default_rng(5)
    pos_e = np.stack([_positions(int(c), runs_=1)[0] for c in rng.integers(20, 64, 3)])
    pos_b = np.stack([_positions(int(c), runs_=1)[0] for c in rng.integers(20, 64, 3)])
    r = c8_limited_area(SimpleNamespace(positions=pos_e, meta={}), SimpleNamespace(positions=pos_b, meta={}))
    assert r.verdict == "inconclusive"


def _entropies(near: float, far: float, n: int = 8, seed: int = 0):
    rng = np.random.default_rng(seed)
    near_ = near + 0.01 * rng.standard_normal((n, 100))
    near_[:, ::3] = np.nan  # episodes that never came near a hand
    return SimpleNamespace(entropy_near=near_, entropy_far=far + 0.01 * rng.standard_normal((n, 100)),
                           meta={"world": "drive_50mN"})


@pytest.mark.parametrize("l1, none, expected", [
    ((1.0, 1.5), (1.4, 1.6), ("reproduced", "reproduced")),  # sharper near, and more so than away
    ((1.0, 1.0), (1.4, 1.4), ("reproduced", "inconclusive")),  # sharper everywhere: the paper's claim holds
    ((1.4, 1.0), (1.4, 1.4), ("inconclusive", "not reproduced")),
    ((1.6, 1.6), (1.4, 1.4), ("not reproduced", "inconclusive")),
])
def test_c9_is_judged_on_the_papers_claim_and_the_contrast_is_a_second_row(l1, none, expected):
    rows = c9_as_stated(_entropies(*l1, seed=1), _entropies(*none, seed=2))
    assert [r.id for r in rows] == ["C9", "C9b"] and tuple(r.verdict for r in rows) == expected
    assert rows[0].comparisons["near"].difference == pytest.approx(l1[0] - none[0], abs=0.01)


@pytest.mark.parametrize("peer, expected", [
    (runs(50, 3, n=5, seed=1), ("SB3's DQN learns", "no difference from ours")),
    (runs(30, 2, n=5, seed=1), ("SB3's DQN learns", "below ours")),
    (runs(8, 2, n=5, seed=1), ("does not learn", "below ours")),
    (runs(60, 1, n=5, seed=1), ("learns", "above ours")),
])
def test_the_peer_sentence_says_what_its_intervals_say(peer, expected):
    _, sentence = peer_reading(peer, runs(50, 3, seed=2), runs(8, 2, seed=3))
    assert all(part in sentence for part in expected)


def test_the_rules_text_lists_every_rule_of_the_relative_reading():
    from famula_lib.experiments.reading.relative import RELATIVE_RULES_TEXT

    for f in (relative_claim_verdict, c10b_relative_verdict, c8_limited_area, c9_as_stated):
        assert " ".join(f.__doc__.split()) in RELATIVE_RULES_TEXT


def test_relative_rows_give_both_readings_and_name_claims_not_run():
    rec = {name: SimpleNamespace(scores=np.tile(runs(level, 2, seed=i)[:, None], (1, 20)),
                                 greedy_scores=np.zeros((25, 20)), meta={"world": "drive_50mN"})
           for i, (name, level) in enumerate({"goal": 38, "goal_tutoring": 53, "goal_tutoring_penalty": 59,
                                              "epsilon_greedy": 39, "l2": 58}.items())}
    rows = {r[0]: r for r in relative_rows(rec)}
    assert rows["C4"][5] == "reproduced" and rows["C4"][3].startswith("-36%")
    assert rows["C10a"][5] == "not run" and rows["C11"][7] == "not run"
    assert rows["C10b"][5] == "reproduced" and "(90%)" in rows["C10b"][4]
