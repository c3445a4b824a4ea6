"""The claims and their evidence (famula_lib/experiments/reading/claims.py): Table I's claims on constructed
records, C8 and C9 by hand, C2 and C3 from notebook 03's numbers, and the claims outside the table in the report."""

import numpy as np
import pytest
from _fakes import C, FakeRecords, fake_records

from famula_lib.experiments.paper import paper_results as pr
from famula_lib.experiments.reading import claims as cl
from famula_lib.experiments.reading import verdicts as vd
from famula_lib.experiments.reading.tables import (
    markdown_table,
    records_world,
    run_scores,
)


def test_claims_rows_name_world_and_reading_and_pin_the_verdicts():
    recs = fake_records({"goal": 20.0, "goal_tutoring": 36.0, "goal_tutoring_penalty": 31.0, "l2": 31.0},
                        np.random.default_rng(2), world="drive_50mN")  # the seed the found values below come from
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
    mixed = {**recs, "goal": FakeRecords(recs["goal"].setting, recs["goal"].scores, world="plausible")}
    with pytest.raises(ValueError, match="different worlds"):
        cl.claims_rows(mixed)
    assert records_world([FakeRecords()]) == "plausible"


def test_c10b_on_records_fails_when_l2_beats_l1(rng):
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


def test_c2_judges_the_change_from_initialisation(rng):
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


def test_c3_evidence_is_the_overestimation_itself(rng):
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
    return FakeRecords(entropy_near=n, entropy_far=f)


def test_outside_table_claims_and_paper_results(rng, make_records):
    recs = make_records({"goal_tutoring_penalty": 3.0, "epsilon_greedy": 2.0, "no_regularization": 3.5})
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
