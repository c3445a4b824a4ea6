"""Table I statistics, the verdict rules (every outcome of each, on constructed data) and the report's markdown."""

import numpy as np
import pytest

from famula_lib.experiments.paper import paper_results as pr
from famula_lib.experiments.reading import claims as cl
from famula_lib.experiments.reading import verdicts as vd
from famula_lib.experiments.reading.tables import (
    Comparison,
    compare,
    markdown_table,
    records_world,
    run_scores,
    search_table_rows,
    table_row,
)


def C(low, high):
    """A comparison with the interval [low, high] (difference its midpoint)."""
    return Comparison((low + high) / 2, low, high, 0.5)


NAN = Comparison(float("nan"), float("nan"), float("nan"), float("nan"))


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


# ------------------------------------------------------------------------------------------- verdict rules
def test_verdict_for_a_claimed_difference_gives_each_outcome():
    assert cl.verdict(C(18.0, 25.0), 20.0) == "reproduced"  # right side, reaches +20
    assert cl.verdict(C(-25.0, -18.0), -20.0) == "reproduced"
    assert cl.verdict(C(1.0, 6.0), 20.0) == "direction only"  # right side, wholly short of +20
    assert cl.verdict(C(-2.2, -1.3), -21.0) == "direction only"
    assert cl.verdict(C(-3.0, -1.0), 20.0) == "not reproduced"  # the other side
    assert cl.verdict(C(-2.0, 3.0), 20.0) == "not reproduced"  # holds 0, rules out +20
    assert cl.verdict(C(-2.0, 30.0), 20.0) == "inconclusive"  # holds both
    assert cl.verdict(NAN, 20.0) == "no data"
    with pytest.raises(ValueError):
        cl.verdict(C(1.0, 2.0), 0.0)


def test_equivalence_margin_scales_with_the_scores():
    assert cl.equivalence_margin(np.full(5, 2.0), np.full(5, 4.0)) == pytest.approx(0.3)  # 0.1 of the pooled 3
    assert cl.equivalence_margin(np.full(5, 50.0), np.full(5, 60.0)) == pytest.approx(5.5)
    assert cl.equivalence_margin(np.full(5, 0.2), np.full(5, 0.4)) == vd.MARGIN_FLOOR  # near 0: the floor


def test_minimally_worse_gives_each_outcome():
    m = 0.3
    assert cl.minimally_worse_verdict(C(-0.2, 0.1), m) == "reproduced"  # equal within the margin
    assert cl.minimally_worse_verdict(C(-0.25, -0.05), m) == "reproduced"  # slightly worse
    assert cl.minimally_worse_verdict(C(-0.6, -0.1), m) == "direction only"  # worse, maybe more than minimally
    assert cl.minimally_worse_verdict(C(1.2, 2.1), m) == "not reproduced"  # the committed data: L2 better
    assert cl.minimally_worse_verdict(C(0.05, 0.2), m) == "not reproduced"  # better, even within the margin
    assert cl.minimally_worse_verdict(C(-1.0, -0.5), m) == "not reproduced"  # much worse
    assert cl.minimally_worse_verdict(C(-0.5, 0.5), m) == "inconclusive"
    assert cl.minimally_worse_verdict(NAN, m) == "no data"
    # the reviewer's case: scores of ~3 %, L2 4.5 points better or worse is never "reproduced"
    margin = cl.equivalence_margin(np.full(25, 3.0), np.full(25, 3.0))
    assert cl.minimally_worse_verdict(C(4.0, 5.0), margin) == "not reproduced"
    assert cl.minimally_worse_verdict(C(-5.0, -4.0), margin) == "not reproduced"


def test_direction_verdict_gives_each_outcome():
    assert cl.direction_verdict(C(0.1, 0.5), +1) == "reproduced"
    assert cl.direction_verdict(C(-0.5, -0.1), -1) == "reproduced"
    assert cl.direction_verdict(C(-0.5, -0.1), +1) == "not reproduced"
    assert cl.direction_verdict(C(-0.1, 0.5), +1) == "inconclusive"
    assert cl.direction_verdict(NAN, -1) == "no data"


def test_dead_unit_verdict_gives_each_outcome():
    up, down, zero = C(0.05, 0.15), C(-0.1, -0.02), C(-0.02, 0.05)
    assert cl.dead_unit_verdict(up, up) == "reproduced"
    assert cl.dead_unit_verdict(down, up) == "not reproduced"  # training revives ReLU units
    assert cl.dead_unit_verdict(up, down) == "not reproduced"  # ELU loses more
    assert cl.dead_unit_verdict(up, zero) == "inconclusive"
    assert cl.dead_unit_verdict(zero, up) == "inconclusive"
    assert cl.dead_unit_verdict(NAN, up) == "no data"


def test_the_rules_text_is_the_rule_functions_docstrings():
    for f in (cl.verdict, cl.minimally_worse_verdict, cl.direction_verdict, cl.dead_unit_verdict):
        assert " ".join(f.__doc__.split()) in vd.VERDICT_RULES_TEXT
    for claim_id in ("C2", "C3", "C4", "C8", "C9", "C10a", "C10b", "C11"):
        assert claim_id in vd.VERDICT_RULES_TEXT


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


class _FakeRecords:
    def __init__(self, setting=None, scores=None, greedy=None, positions=None, near=None, far=None, world=None):
        self.setting, self.scores = setting, scores
        self.greedy_scores = scores if greedy is None else greedy
        self.positions, self.entropy_near, self.entropy_far = positions, near, far
        self.meta = {} if world is None else {"world": world}
        if setting is not None:  # the run spec a record stores (meta.json), as readers read it back
            from famula_lib.experiments.registry.spec import spec_of_setting

            self.spec = spec_of_setting(setting, world or "plausible", "smoke", 0)


def _records(rng, means, greedy_offset=0.0, world="plausible"):
    from famula_lib.experiments.registry.settings import get_setting

    return {n: _FakeRecords(get_setting(n), rng.normal(m, 1, (8, 12)), rng.normal(m + greedy_offset, 1, (8, 12)),
                            world=world) for n, m in means.items()}


def test_claims_rows_name_world_and_reading_and_pin_the_verdicts():
    rng = np.random.default_rng(2)
    recs = _records(rng, {"goal": 20.0, "goal_tutoring": 36.0, "goal_tutoring_penalty": 31.0, "l2": 31.0},
                    world="drive_50mN")
    train = {r[0]: r for r in cl.claims_rows(recs, measure="train")}
    assert cl.CLAIMS_HEADER[2:4] == ("world", "reading")
    assert train["C5"][2:5] == ["drive_50mN", "train", "+15"]
    assert train["C5"][-1] == "reproduced"  # +16 found, +15 claimed
    assert train["C4"][-1] == "direction only"  # -11 found, -21 claimed
    assert train["C6"][-1] == "not reproduced"  # -5 found, +6 claimed
    assert train["C10b"][-1] == "reproduced" and "margin +-3.10" in train["C10b"][4]  # 0.1 of the pooled 31
    assert train["C7"][-1] == "not run" and train["C7"][5] == "-"
    greedy = {r[0]: r for r in cl.claims_rows(recs, measure="greedy")}
    assert greedy["C5"][3] == "greedy"
    from famula_lib.experiments.reading.tables import section_tables

    tables = section_tables(recs, "V-A")
    assert "Goal derived reward" in tables["table"]
    line = next(x for x in tables["greedy"].splitlines() if x.startswith("| C5 |"))
    assert line.endswith("| reproduced |") and "| drive_50mN | greedy |" in line
    mixed = {**recs, "goal": _FakeRecords(recs["goal"].setting, recs["goal"].scores, world="plausible")}
    with pytest.raises(ValueError, match="different worlds"):
        cl.claims_rows(mixed)
    assert records_world([_FakeRecords()]) == "plausible"


def test_c10b_on_records_fails_when_l2_beats_l1():
    rng = np.random.default_rng(3)
    scores = {"goal_tutoring_penalty": rng.normal(1.8, 0.8, (25, 100)), "l2": rng.normal(3.4, 0.8, (25, 100))}
    j = {x.claim.id: x for x in cl.judge_claims(scores)}
    assert j["C10b"].verdict == "not reproduced" and j["C10b"].comparison.ci_low > 0
    assert j["C10b"].margin == pytest.approx(0.1 * 0.5 * sum(run_scores(s).mean() for s in scores.values()))
    same = {"goal_tutoring_penalty": rng.normal(1.8, 0.3, (25, 100)), "l2": rng.normal(1.75, 0.3, (25, 100))}
    assert {x.claim.id: x.verdict for x in cl.judge_claims(same)}["C10b"] == "reproduced"
    with pytest.raises(ValueError, match="margin"):
        cl.claim_verdict(cl.TABLE_CLAIMS[5], C(0.0, 0.1))


# ------------------------------------------------------------------------------------------- C8 and C9
def test_visit_entropy_and_area_by_hand():
    p = np.zeros((3, 20, 4, 4))
    p[0, 0, 0, 0] = 5  # one cell
    p[1, :10, :2, :] = 1  # half the cells, evenly
    p[1, 15, 3, 3] = 100  # after the first 10 episodes: not counted
    p[2, :10] = 1  # every cell evenly
    np.testing.assert_allclose(cl.visit_entropy(p, episodes=10), [0.0, np.log(8) / np.log(16), 1.0])
    np.testing.assert_allclose(cl.area_holding(p, 1.0, episodes=10), [1 / 16, 0.5, 1.0])  # all the visits


# ------------------------------------------------------------------------------------------- C2 and C3
def _q_summary(relu_after, relu_init, elu_after, elu_init, q_dqn, q_double, per_run_init=True):
    s = {"world": "plausible"}
    for act, after, init in (("relu", relu_after, relu_init), ("elu", elu_after, elu_init)):
        after, init = np.asarray(after, dtype=float), np.asarray(init, dtype=float)
        s |= {f"dead_fraction_{act}_runs": after.tolist(), f"dead_fraction_{act}": after.mean(),
              f"dead_fraction_{act}_max": after.max(), f"dead_fraction_{act}_init": init.mean()}
        if per_run_init:
            s[f"dead_fraction_{act}_init_runs"] = init.tolist()
    for agent, q in (("dqn", q_dqn), ("double", q_double)):
        s |= {f"mean_max_q_{agent}_runs": list(q), f"mean_max_q_{agent}": float(np.mean(q)),
              f"q_minus_return_{agent}_runs": list(q), f"q_minus_return_{agent}": float(np.mean(q)),
              f"q_minus_return_{agent}_median": float(np.median(q))}
    return s


def test_c2_judges_the_change_from_initialisation():
    rng = np.random.default_rng(6)
    low, mid, high = (rng.normal(m, 0.01, 10) for m in (0.03, 0.15, 0.25))
    q = rng.normal(1, 0.1, 10)
    r = cl.c2_dead_units(_q_summary(high, mid, low, low, q, q))
    assert r.verdict == "reproduced" and "initial value: per run" in r.evidence
    assert r.comparisons["contrast"].difference == pytest.approx((high - mid).mean() - 0.0, abs=1e-12)
    # more dead ReLU units than ELU after training, but as many at initialisation: nothing died in training
    assert cl.c2_dead_units(_q_summary(high, high, low, low, q, q)).verdict == "inconclusive"
    assert cl.c2_dead_units(_q_summary(mid, high, low, low, q, q)).verdict == "not reproduced"  # revived
    assert cl.c2_dead_units(_q_summary(mid, low, high, low, q, q)).verdict == "not reproduced"  # ELU loses more
    old = cl.c2_dead_units(_q_summary(high, mid, low, low, q, q, per_run_init=False))
    assert old.verdict == "reproduced" and "mean over runs" in old.evidence


def test_c3_evidence_is_the_overestimation_itself():
    rng = np.random.default_rng(7)
    q = {"high": rng.normal(2.05, 0.3, 10), "low": rng.normal(0.66, 0.3, 10)}
    lo = np.full(10, 0.1)
    r = cl.c3_overestimation(_q_summary(lo, lo, lo, lo, q["high"], q["low"]))
    assert r.verdict == "reproduced" and r.reading.startswith("train")
    assert f"DQN (eq. 4) {q['high'].mean():.2f}, Double DQN (eq. 5) {q['low'].mean():.2f}" in r.evidence
    assert cl.c3_overestimation(_q_summary(lo, lo, lo, lo, q["low"], q["high"])).verdict == "not reproduced"
    assert cl.c3_overestimation(_q_summary(lo, lo, lo, lo, q["low"], q["low"])).verdict == "inconclusive"
    g = cl.c3_overestimation(_q_summary(lo, lo, lo, lo, q["high"], q["low"]), "greedy")
    assert g.reading.startswith("greedy") and "Q(s_t, a_t) - G_t" in g.evidence and "medians" in g.evidence


def _histograms(rng, weights, runs=8):
    """Visit counts (runs, 12, 4, 4) drawn from cell weights (16,)."""
    w = np.asarray(weights, dtype=float)
    return rng.multinomial(300, w / w.sum(), size=(runs, 12)).reshape(runs, 12, 4, 4)


def _entropies(rng, near, far, runs=10, episodes=12):
    n, f = rng.normal(near, 0.02, (runs, episodes)), rng.normal(far, 0.02, (runs, episodes))
    n[:, ::3] = np.nan  # episodes that never came near a hand
    return _FakeRecords(near=n, far=f)


def test_outside_table_claims_and_paper_results():
    rng = np.random.default_rng(8)
    recs = _records(rng, {"goal_tutoring_penalty": 3.0, "epsilon_greedy": 2.0, "no_regularization": 3.5})
    for r in recs.values():
        r.positions = _histograms(rng, np.ones(16))
        e = _entropies(rng, 1.6, 1.6)
        r.entropy_near, r.entropy_far = e.entropy_near, e.entropy_far
    lo = np.full(10, 0.1)
    qn = _q_summary(lo + 0.1, lo, lo, lo, rng.normal(2, 0.1, 10), rng.normal(1, 0.1, 10))
    results = cl.outside_table_claims(recs, qn)
    assert [(r.id, r.reading.split()[0]) for r in results] == [("C2", "train"), ("C3", "train"), ("C3", "greedy"),
                                                               ("C8", "train"), ("C9", "train"), ("C9b", "train")]
    assert [r.id for r in cl.outside_table_claims(recs)] == ["C8", "C9", "C9b"]
    search = [{"gamma": 0.99, "learning_rate": 0.001, "tau": 500, "objective_train_score": 2.3844}]
    assert pr.first_world_markdown(recs, "smoke").startswith(
        "## Table I in the first world (`plausible`, profile `smoke`, its learner: one update every 4 steps)")
    assert vd.VERDICT_RULES_TEXT in pr.verdict_rules_markdown()
    assert markdown_table(cl.EXTRA_CLAIMS_HEADER, [r.row() for r in results]) in pr.extra_claims_markdown(results)
    assert "| 0.99 | 0.001 | 500 | 2.38 |" in pr.search_rows_markdown(search)
    assert "| random | 2 | 2.0 | 1.0 |" in pr.reference_policies_markdown({"random": np.array([1.0, 3.0])})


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
