"""Measurements behind notebooks 02 (Section III, the model) and 03 (Section IV, the Q-network).

The notebooks narrate; what they measure is computed here, with tests (``tests/test_analysis.py``).

Section III (notebook 02):

* :func:`discounted_return` is eq. 1, ``R = sum_t gamma^t r_t``; :func:`discounted_returns` the return from every
  time-step on, ``G_t = r_t + gamma G_{t+1}``, what ``Q(s_t, a_t)`` of eq. 2 estimates in expectation.
* :func:`record_rollout` plays a sequence of policies ("phases") in one episode and keeps states, actions, rewards and
  which reward terms fired (the ``info`` flags of :class:`~famula_lib.world.env.ClockTableEnv`).
* :func:`policy_probabilities` tabulates eq. 9 and eq. 10 for several epsilons and temperatures;
  :func:`printed_boltzmann_probs` is eq. 10 exactly as printed, where T cancels.

Section IV (notebook 03):

* :func:`layer_table`: Fig. 3 as rows of (layer, inputs, outputs, activation, parameters).
* :func:`target_comparison`: eq. 4 against eq. 5 on one replay batch of a trained agent.
* :func:`greedy_value_drift`: Q(s_t, a_t) of the greedy policy against the discounted return it then observes.
* :func:`train_probed`: train R runs in lock-step and measure, after each episode, the fraction of hidden units that
  never activate on the states in the replay buffer (:func:`dead_fractions_by_layer`).
* :func:`q_network_summary` and :func:`write_results`: the numbers the report notebook reads, in
  ``results/<profile>/q_network.json`` (:func:`q_network_results_path`).

Sizes by profile live in :data:`MODEL_SIZES` and :data:`Q_NETWORK_SIZES`; like the project's protocols they are data,
not code paths.

The measurements live in :mod:`famula_lib.experiments.model_study` (notebook 02) and
:mod:`famula_lib.experiments.q_network_study` (notebook 03); this module gathers their names in one import.
"""

from famula_lib.experiments.model_study import *
from famula_lib.experiments.model_study import __all__ as _model_all
from famula_lib.experiments.q_network_study import *
from famula_lib.experiments.q_network_study import __all__ as _q_all

__all__ = [*_model_all, *_q_all]  # noqa: PLE0604
