""""What we found" in notebooks 01-03: the world's measurements, the model's and the Q-network's, in plain sentences
with the numbers. Pure functions of what the notebook measured; nothing is run. (Notebooks 05-07 read their
findings as three bullets from the answer's own cells: :func:`famula_lib.experiments.paper.sections.section_bullets`.)
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from famula_lib.experiments.reading.tables import mean_ci

__all__ = ["model_findings", "q_network_findings", "scenario_findings"]

def _score(values: np.ndarray) -> str:
    low, high = mean_ci(values)
    return f"{float(np.mean(values)):.1f} % [{low:.1f}, {high:.1f}]"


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
