"""Reference policies, profiles and figure paths."""

import numpy as np
import pytest

from famula_lib.experiments.reading.plots import figure_path
from famula_lib.experiments.registry.settings import PROFILES, Protocol, get_protocol
from famula_lib.world.policies import RandomPolicy, ScriptedPolicy, evaluate_policy
from famula_lib.world.properties import impulse_threshold


def test_scripted_policy_keeps_the_clock_moving_and_random_does_not():
    scripted = evaluate_policy(lambda s: ScriptedPolicy(), n_episodes=3, seed=0, steps=400)
    random = evaluate_policy(lambda s: RandomPolicy(s), n_episodes=3, seed=0, steps=400)
    assert scripted.shape == (3,) and scripted.min() > 65.0  # well above the paper's best 65 %
    assert random.mean() < 20.0  # well below the paper's 38 %


def test_evaluate_policy_is_deterministic_and_checks_its_input():
    a = evaluate_policy(lambda s: RandomPolicy(s), n_episodes=2, seed=5, steps=200)
    b = evaluate_policy(lambda s: RandomPolicy(s), n_episodes=2, seed=5, steps=200)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError):
        evaluate_policy(lambda s: RandomPolicy(s), n_episodes=0)


def test_profiles_are_data_and_bad_names_list_the_valid_ones():
    full = get_protocol("full")
    assert (full.runs, full.episodes, full.steps_per_episode) == (25, 100, 1500)  # the paper's protocol
    assert {"smoke", "quick", "full"} <= set(PROFILES)
    with pytest.raises(ValueError, match="valid profiles"):
        get_protocol("huge")
    with pytest.raises(ValueError, match="runs"):
        Protocol("x", runs=0, episodes=1, steps_per_episode=1, calibration_episodes=1)


def test_figures_of_small_profiles_never_overwrite_the_committed_ones(tmp_path):
    assert figure_path("a.png", "full", root=tmp_path) == tmp_path / "figures" / "a.png"
    assert figure_path("a.png", "smoke", root=tmp_path) == tmp_path / "figures" / "smoke" / "a.png"
    assert (tmp_path / "figures" / "smoke").is_dir()


def test_property_measurements_check_their_input():
    with pytest.raises(ValueError, match="fraction"):
        impulse_threshold(0.0)


def test_entropy_figure_draws_one_pair_of_bars_per_setting():
    from famula_lib.experiments.reading.plots import entropy_figure

    fig = entropy_figure({"a": np.array([1.0, 1.2]), "b": np.array([1.5])}, {"a": np.array([1.7]), "b": np.array([1.6])},
                         "t")
    assert len(fig.axes[0].patches) == 4
