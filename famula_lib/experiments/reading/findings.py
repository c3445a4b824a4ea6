""""What we found": a section's records and claims in 2-4 plain sentences, with the numbers (notebooks 04-06).

Each function reads the same records a section notebook shows in its tables (a run's score: the mean of its last
``last`` episodes; :mod:`famula_lib.experiments.reading.tables`) and judges the same claims by the same rules
(:mod:`famula_lib.experiments.reading.claims`), and writes what they say as prose: how each setting scored with its 95 %
interval, where the best learner stands against the random policy, and each claim's difference beside the paper's with
its verdict, on the *train* reading and, in brief, the *greedy* one. Pure functions of the records; nothing is run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from famula_lib.experiments.reading.claims import TABLE_CLAIMS, c8_limited_area, c9_as_stated, judge_claims
from famula_lib.experiments.reading.tables import Comparison, compare, mean_ci, measure_scores, run_scores

__all__ = ["exploration_findings", "model_findings", "q_network_findings", "regularization_findings", "reward_findings",
           "scenario_findings", "section_findings"]

RANDOM = "random"


def _points(c: Comparison, digits: int = 1) -> str:
    return f"{c.difference:+.{digits}f} points [95 % CI {c.ci_low:+.{digits}f}, {c.ci_high:+.{digits}f}]"


def _score(values: np.ndarray) -> str:
    low, high = mean_ci(values)
    return f"{float(np.mean(values)):.1f} % [{low:.1f}, {high:.1f}]"


def _join(parts: Sequence[str]) -> str:
    parts = list(parts)
    if len(parts) <= 1:
        return "".join(parts)
    return ", ".join(parts[:-1]) + " and " + parts[-1]


def section_findings(records: Mapping[str, object], section: str, last: int = 10, random: str = RANDOM) -> str:
    """Three sentences on a section of Table I (``"V-A"``, ``"V-B"``, ``"V-C"``): every setting's score on the
    training episodes with its 95 % interval (the random policy's too), the best learner minus the random policy, and
    each of the section's claims (ours beside the paper's difference, the verdict on the train reading, the greedy
    reading's verdict in brackets)."""
    scores = {n: run_scores(measure_scores(r, "train"), last) for n, r in records.items()}
    learners = [n for n in records if n != random]
    if not learners:
        raise ValueError("no learning setting among the records")
    runs = sorted({len(s) for s in scores.values()})
    runs_text = str(runs[0]) if len(runs) == 1 else f"{runs[0]}-{runs[-1]}"
    listed = [f"{records[n].setting.label} {_score(scores[n])}" for n in learners]
    if random in records:
        listed.append(f"the random policy {_score(scores[random])}")
    out = [(f"On the training episodes (a run's score is the mean of its last {last} episodes, {runs_text} runs), "
            f"the share of steps in which a hand moved was {_join(listed)}.")]
    best = max(learners, key=lambda n: float(np.mean(scores[n])))
    if random in records:
        c = compare(scores[best], scores[random])
        side = "above" if c.ci_low > 0 else "below" if c.ci_high < 0 else "level with"
        out.append(f"The best of them, {records[best].setting.label}, ended {side} the random policy: "
                   f"{_points(c)}.")
    claims = [c for c in TABLE_CLAIMS if c.section == section]
    train = judge_claims({n: measure_scores(r, "train") for n, r in records.items()}, last, claims)
    greedy = judge_claims({n: measure_scores(r, "greedy") for n, r in records.items()}, last, claims)
    said = []
    for jt, jg in zip(train, greedy):
        c = jt.claim
        if jt.comparison is None:
            said.append(f"{c.id} was not run")
            continue
        paper = (f"the paper's \"minimally worse\" (margin +-{jt.margin:.2f})" if c.paper_difference is None
                 else f"the paper's {c.paper_difference:+.0f}")
        said.append(f"{c.id} ({records[c.a].setting.label} minus {records[c.b].setting.label}) "
                    f"{_points(jt.comparison)} against {paper}: {jt.verdict} (greedy reading: {jg.verdict})")
    if said:
        out.append("The paper's claims: " + "; ".join(said) + ".")
    return " ".join(out)


def reward_findings(records: Mapping[str, object], last: int = 10) -> str:
    """Notebook 04 (Section V-A, reward structure): :func:`section_findings` of C4-C6."""
    return section_findings(records, "V-A", last)


def exploration_findings(records: Mapping[str, object], first: int = 10, last: int = 10,
                         epsilon: str = "epsilon_greedy", boltzmann: str = "goal_tutoring_penalty") -> str:
    """Notebook 05 (Section V-B, exploration): :func:`section_findings` of C7 and a sentence on C8, the share of the
    area holding 90 % of the fingertip's visits in the first ``first`` episodes."""
    text = section_findings(records, "V-B", last)
    if epsilon in records and boltzmann in records:
        r = c8_limited_area(records[epsilon], records[boltzmann], first)
        c = r.comparisons["relative"]
        text += (f" Over the first {first} episodes, 90 % of epsilon-greedy's visits lay in "
                 f"{'less' if c.difference < 0 else 'more'} of the area than Boltzmann's (epsilon / Boltzmann - 1: "
                 f"{c.difference:+.0%} [{c.ci_low:+.0%}, {c.ci_high:+.0%}]; a tenth less is the smallest effect that "
                 f"counts), so the paper's C8, that epsilon-greedy explores only a limited area, is {r.verdict}.")
    return text


def regularization_findings(records: Mapping[str, object], last: int = 10, l1: str = "goal_tutoring_penalty",
                            none: str = "no_regularization") -> str:
    """Notebook 06 (Section V-C, regularisation): :func:`section_findings` of C10a, C10b, C11 and a sentence on C9,
    the Q-value entropy near a hand over the last ``last`` episodes (and C9b, our near-minus-far contrast)."""
    text = section_findings(records, "V-C", last)
    if l1 in records and none in records:
        c9, c9b = c9_as_stated(records[l1], records[none], last)
        near, contrast = c9.comparisons["near"], c9b.comparisons["contrast"]
        if c9.verdict == "no data":
            return text + (f" No run of L1 or of no regularisation recorded a step near a hand in its last {last} "
                           "episodes, so C9, that L1 sharpens Q-values in opportunistic states, cannot be judged here.")
        text += (f" Near a hand, L1's Q-values had {'lower' if near.difference < 0 else 'higher'} entropy than "
                 f"those without regularisation ({near.text(3)}), so C9, that L1 sharpens Q-values in opportunistic "
                 f"states, is {c9.verdict}. Whether it sharpens them more near the hands than away from them (our "
                 f"question, not the paper's: near-minus-far {contrast.text(3)}) is {c9b.verdict}.")
    return text


def scenario_findings(impulse_ratio: float, moves_from: float, coast_steps: Mapping[float, int], step_duration: float,
                      random_scores: np.ndarray, scripted_scores: np.ndarray) -> str:
    """Notebook 01 (Section II): the lever, the fingertip's reach along the hand, coasting, and the two reference
    policies' scores, in sentences with their numbers."""
    law = "as the lever's 1/d predicts (2.00)" if abs(impulse_ratio - 2.0) < 0.15 else "unlike the lever's 1/d (2.00)"
    fastest = max(coast_steps)
    holds = impulse_ratio > 1.2 and coast_steps[fastest] > 1
    text = (f"The smallest impulse that starts the long hand is {impulse_ratio:.2f} times larger at its middle than at "
            f"its outer end, {law}; the fingertip's own push starts it only from {moves_from:.0%} of its length "
            f"outwards. A hand pushed to {fastest:g} rad/s keeps turning for {coast_steps[fastest]} steps "
            f"({coast_steps[fastest] * step_duration:.1f} s): "
            + ("C1 holds in this world. " if holds else "C1 does not hold in this world. "))
    text += (f"A uniformly random policy keeps a hand moving in {_score(random_scores)} of the steps and the scripted "
             f"controller, which reads the true state, in {_score(scripted_scores)}: the task is hard by chance and "
             f"possible by design, the scale on which every learned score here is read.")
    return text


def model_findings(counts: Mapping[str, Mapping[str, int]], best_probability_t001: float,
                   printed_same: bool) -> str:
    """Notebook 02 (Section III): where each reward term fires along the four-phase rollout, and what eq. 10 as
    printed does."""
    def where(term: str) -> str:
        fired = [f"{phase} ({c[term]})" for phase, c in counts.items() if c.get(term, 0) > 0]
        return ", ".join(fired) if fired else "nowhere"

    text = (f"Along the rollout the goal-derived reward fires in {where('goal')}, the tutoring reward in "
            f"{where('tutoring')}, the boundary penalty in {where('boundary_penalty')} and the stall penalty in "
            f"{where('stall_penalty')} (steps per phase). ")
    text += (f"Eq. 10 read as softmax((Q - Q_max) / T) puts {best_probability_t001:.0%} of the probability on the best "
             f"action at T = 0.01; ")
    text += ("eq. 10 as printed gives the same distribution at T = 0.01 and at T = 10, since T cancels: the misprint "
             "would make the temperature meaningless, so we implement T inside the exponent." if printed_same else
             "eq. 10 as printed gives different distributions at T = 0.01 and T = 10 here.")
    return text


def q_network_findings(summary: Mapping) -> str:
    """Notebook 03 (Section IV): C2 (dead ReLU units) and C3 (Double DQN's smaller overestimation) from its summary."""
    pct = 100.0
    return (f"After training, {pct * summary['dead_fraction_relu']:.1f} % of the ReLU network's hidden units are never "
            f"active on the replay's states (at most {pct * summary['dead_fraction_relu_max']:.1f} % in a run; "
            f"{pct * summary['dead_fraction_relu_init']:.1f} % at initialisation; the paper: up to a quarter), against "
            f"{pct * summary['dead_fraction_elu']:.1f} % for ELU ({pct * summary['dead_fraction_elu_init']:.1f} % at "
            f"initialisation): C2, judged on the change from initialisation, is "
            f"{summary['verdict_c2']}. Plain DQN's mean max Q is {summary['mean_max_q_dqn']:.2f} against Double DQN's "
            f"{summary['mean_max_q_double']:.2f}, and its Q exceeds the discounted return that follows by "
            f"{summary['q_minus_return_dqn']:.2f} against {summary['q_minus_return_double']:.2f}: C3 is "
            f"{summary['verdict_c3']}.")
