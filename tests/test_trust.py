"""Issue "trust" ("Is it our code?"): our learner configured as SB3's DQN makes SB3's update on the same batch and
weights; the ladder walks from that configuration to the paper's best one choice at a time; and every outcome of
the rules that read its records, on synthetic runs (registry/trust_plan.py, reading/trust_rules.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from _fakes import runs

from famula_lib.experiments.reading.trust_rules import (
    EQUIVALENCE_MARGIN,
    equivalence_verdict,
    ladder_reading,
    retained_share,
    rival_reading,
)
from famula_lib.experiments.registry.settings import PAPER_SETTINGS, get_protocol, variant_setting
from famula_lib.experiments.registry.trust_plan import LADDER, PROFILE, SB3_EQUIVALENT, SETTING, WORLD
from famula_lib.learner.agent import DoubleDQN
from famula_lib.learner.replay import ReplayBatch


# --------------------------------------------------------------------------------------------------- the update
def _sb3_model(config):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import DQN
    from stable_baselines3.common.logger import Logger

    from famula_lib.experiments.studies.sb3_baseline import make_env, sb3_options

    options = sb3_options(config, steps_per_episode=50, episodes=100)
    model = DQN("MlpPolicy", make_env(WORLD, 50), seed=0, device="cpu", verbose=0, **options)
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def _copy_into(linears, weights, biases) -> None:
    with torch.no_grad():
        for lin, w, b in zip(linears, weights, biases, strict=True):
            lin.weight.copy_(w[0].T)
            lin.bias.copy_(b[0, 0])


def _linears(module):
    return [m for m in module.modules() if isinstance(m, torch.nn.Linear)]


def _one_update_each(config, reward_scales: tuple[float, ...], sb3_config=None):
    """Ours and SB3's, from the same online and target weights, on the same batches of 32, one per reward scale
    (Adam is blind to a constant scale of the gradient, so clipping shows only where the norm varies)."""
    from stable_baselines3.common.type_aliases import ReplayBufferSamples

    torch.manual_seed(0)
    ours = DoubleDQN(config, 1, 10, seeds=[3], target_cache=False)
    with torch.no_grad():  # a target network that differs from the online one
        for p in ours.target.parameters():
            p.add_(0.05 * torch.randn_like(p))
    model = _sb3_model(sb3_config or config)
    _copy_into(_linears(model.q_net), ours.online.weights, ours.online.biases)
    _copy_into(_linears(model.q_net_target), ours.target.weights, ours.target.biases)
    rng = np.random.default_rng(7)
    for reward_scale in reward_scales:
        s = torch.tensor(rng.uniform(0, 0.6, (32, 10)), dtype=torch.float32)
        s2 = torch.tensor(rng.uniform(0, 0.6, (32, 10)), dtype=torch.float32)
        a = torch.tensor(rng.integers(0, 6, 32))
        r = torch.tensor(reward_scale * rng.choice([0.0, 1.0, -1.0, 0.15], 32), dtype=torch.float32)
        done = torch.tensor((rng.random(32) < 0.1).astype(np.float32))
        ours.learn_on(ReplayBatch(s[None], a[None], r[None], s2[None], done[None]))
        sample = ReplayBufferSamples(s, a[:, None], s2, done[:, None], r[:, None])
        model.replay_buffer.sample = lambda batch_size, env=None, sample=sample: sample
        model.train(gradient_steps=1, batch_size=32)
    return ours, model


SB3_LIKE = variant_setting(SETTING, "trust_sb3", WORLD).config()
# the Huber loss bounds each sample's gradient, so a norm of 10 is seldom reached: at 0.05 clipping acts on every
# update, with a factor that varies from batch to batch (Adam alone is blind to a constant factor)
CLIPPING = SB3_LIKE.replace(max_grad_norm=0.05)


@pytest.mark.parametrize("config", [SB3_LIKE, CLIPPING], ids=["as-configured", "clipping-acts"])
def test_our_learner_configured_as_sb3_makes_sb3s_update_on_the_same_batch_and_weights(config):
    ours, model = _one_update_each(config, (50.0, 1.0, 50.0))
    # float precision of three Adam steps: where a gradient is near 0, m / sqrt(v) turns round-off of the gradient
    # into up to ~1e-3 of a step (lr = 1e-3); measured worst 1.0e-6 of 38,886 parameters, against > 1e-4 for any one
    # of SB3's choices left out (the next test)
    atol = 2e-3 * config.learning_rate
    for lin, w, b in zip(_linears(model.q_net), ours.online.weights, ours.online.biases, strict=True):
        np.testing.assert_allclose(w[0].detach().T.numpy(), lin.weight.detach().numpy(), rtol=1e-5, atol=atol)
        np.testing.assert_allclose(b[0, 0].detach().numpy(), lin.bias.detach().numpy(), rtol=1e-5, atol=atol)


def test_the_comparison_fails_where_the_configurations_differ():
    """The same comparison finds ours apart from SB3's when one of SB3's choices is left out (so it can fail)."""
    for change in ({"max_grad_norm": 0.0}, {"input_normalisation": "batch"}, {"target": "double"}):
        ours, model = _one_update_each(CLIPPING.replace(**change), (50.0, 1.0, 50.0), sb3_config=CLIPPING)
        worst = max(float((w[0].detach().T - lin.weight.detach()).abs().max())
                    for lin, w in zip(_linears(model.q_net), ours.online.weights))
        assert worst > 1e-4, change


# --------------------------------------------------------------------------------------------------- the plan
def test_the_ladder_walks_from_sb3s_configuration_to_the_papers_best_one_choice_at_a_time():
    configs = []
    for rung in LADDER:
        if rung.variant:
            configs.append(variant_setting(SETTING, rung.variant, WORLD).config())
        else:
            configs.append(variant_setting(rung.table_setting, "replay100k", WORLD).config())
    first = configs[0]
    assert (first.target, first.max_grad_norm, first.input_normalisation, first.regularisation, first.exploration,
            first.replay_capacity) == ("dqn", 10.0, "none", "none", "epsilon_greedy", 100_000)
    changed = [sorted(k for k, v in a.to_dict().items() if b.to_dict()[k] != v) for a, b in itertools.pairwise(configs)]
    assert changed == [["target"], ["max_grad_norm"], ["input_normalisation"], ["regularisation"], ["exploration"]]
    last = configs[-1]  # the paper's best configuration as Table I runs it (replay 100,000)
    assert last == PAPER_SETTINGS["goal_tutoring_penalty"].config().replace(replay_capacity=100_000)
    assert (last.target, last.max_grad_norm, last.input_normalisation, last.regularisation, last.exploration) == (
        "double", 0.0, "batch", "l1", "boltzmann")
    assert [r.source for r in LADDER[1:]] == ["paper", "open", "paper", "paper", "paper"]
    p = get_protocol(PROFILE)
    assert (p.runs, p.episodes, p.steps_per_episode) == (10, 100, 1500)
    assert set(SB3_EQUIVALENT) == {"replay_capacity", "target", "max_grad_norm", "input_normalisation",
                                   "regularisation"}


# --------------------------------------------------------------------------------------------------- the rules
@pytest.mark.parametrize(("ours", "verdict"), [(60.0, "equivalent"), (48.0, "below SB3"), (72.0, "above SB3"),
                                               (54.5, "inconclusive")])
def test_every_outcome_of_the_equivalence_verdict(ours, verdict):
    sb3 = runs(60.0, 1.5, seed=1)
    got, rel = equivalence_verdict(runs(ours, 1.5, seed=2), sb3)
    assert got == verdict, rel
    assert rel.difference == pytest.approx(ours / 60.0 - 1)
    assert EQUIVALENCE_MARGIN == 0.10


def test_the_equivalence_verdict_without_records_says_not_run():
    assert equivalence_verdict(np.array([]), runs(60.0))[0] == "not run"


def _ladder(levels, sources=("-", "paper", "open", "paper", "paper", "paper"), sd=1.0):
    return [(f"r{i}", f"change {i}", src, runs(m, sd, seed=10 + i)) for i, (m, src) in enumerate(zip(levels, sources))]


def test_the_ladder_names_the_rungs_that_move_the_level_and_those_that_do_not():
    reading = ladder_reading(_ladder([60, 60.2, 52, 52.1, 58, 57.9]), runs(60.0, seed=3))
    assert [s.moves for s in reading.steps] == ["no move shown", "down", "no move shown", "up", "no move shown"]
    text = reading.sentence()
    assert "Change 2 (an open choice of ours) moves the level down by" in text
    assert "change 4 (the paper's choice) moves the level up by" in text
    assert "Change 1, change 3, change 5 move it by no amount" in text


def test_a_paper_choice_that_costs_most_of_the_gap_is_a_finding():
    reading = ladder_reading(_ladder([60, 60, 60, 52, 52, 52]), runs(60.0, seed=3))
    assert reading.costly is not None and reading.costly.name == "r3"
    assert "the paper's setting and the paper's level disagree" in reading.sentence()


def test_an_open_choice_that_costs_most_of_the_gap_is_a_named_sensitivity():
    reading = ladder_reading(_ladder([60, 60, 52, 52, 52, 52]), runs(60.0, seed=3))
    assert reading.costly.name == "r2" and reading.costly.source == "open"
    assert "a named sensitivity of Table I" in reading.sentence()


def test_no_single_choice_owns_a_gap_spread_over_small_drops():
    reading = ladder_reading(_ladder([60, 58, 56, 54, 52, 50], sd=0.5), runs(60.0, seed=3))
    assert reading.costly is None and reading.gap.ci_low > 0
    assert "No single choice costs most of the gap" in reading.sentence()


def test_without_a_gap_nothing_owns_it():
    reading = ladder_reading(_ladder([60, 52, 60, 60, 60, 60]), runs(59.0, seed=3))
    assert reading.costly is None and "does not score above" in reading.sentence()
    assert "change 1, the paper's own, lowers the level" in reading.sentence()
    paper_drop = ladder_reading(_ladder([60, 60, 60, 52, 52, 52]), runs(52.0, seed=3))
    assert paper_drop.costly is None and "change 3, the paper's own, lowers the level" in paper_drop.sentence()
    with pytest.raises(ValueError):
        ladder_reading(_ladder([60])[:1], runs(60.0))


def _modes(a, d, e, f, n=17, sd=2.0):
    return {m: runs(v, sd, n, seed=20 + i) for i, (m, v) in enumerate({"a": a, "d": d, "e": e, "f": f}.items())}


@pytest.mark.parametrize(("e", "f", "explanation"), [
    (22, 50, "movement of the weights alone explains it"),
    (50, 22, "the updates explain it, not learning from the episode itself"),
    (22, 22, "learning within the episode"),
    (36, 21, "not movement of the weights alone; the records cannot tell"),
    (50, 36, ("the records cannot tell whether movement of the weights alone explains it (withholding the episode "
             "keeps the score)")),
])
def test_every_explanation_of_the_rival_reading(e, f, explanation):
    out = rival_reading(_modes(53, 20, e, f))
    assert out["explanation"].startswith(explanation), out


def test_no_gain_means_nothing_to_explain_and_shares_are_paired():
    assert rival_reading(_modes(20, 20, 20, 20))["explanation"] == "no gain of learning on to explain"
    a, d = runs(50.0, 2, 17, 1), runs(20.0, 2, 17, 2)
    point, low, high = retained_share(d + 0.5 * (a - d), a, d)
    assert point == pytest.approx(0.5) and low == pytest.approx(0.5) and high == pytest.approx(0.5)
    with pytest.raises(ValueError):
        retained_share(a[:5], a, d)


def test_the_command_line_prints_the_protocols_runs_in_their_order(capsys):
    from famula_lib.experiments.command.cli import main
    from famula_lib.experiments.registry.trust_plan import trust_commands

    assert main(["plan", "trust"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [" ".join(c) for c in trust_commands()]
    assert [line.split("--variant ")[1].split()[0] for line in lines[:4]] == [r.variant for r in LADDER[:4]]
    assert lines[4].endswith("--replay 100000 --runs 10")


# --------------------------------------------------------------------------------------------------- the section
def _records(levels, sb3=60.0):
    from famula_lib.experiments.paper.trust_report import TrustRecords

    rungs = {r.name: (None if m is None else {"train": runs(m, 1.0, seed=30 + i), "greedy": runs(m / 3, 1.0, seed=40 + i)})
             for i, (r, m) in enumerate(zip(LADDER, levels))}
    return TrustRecords(rungs, None if sb3 is None else {"train": runs(sb3, 1.0, seed=50), "greedy": runs(20, 1, seed=51)})


def test_the_section_opens_with_its_answer_once_the_equivalence_records_are_there():
    from famula_lib.experiments.paper.trust_report import TRUST_HEADING, ladder_figure, trust_answer, trust_markdown

    pending = _records([60, None, None, None, 54, 53], sb3=None)
    assert trust_answer(pending) is None
    lines = trust_markdown(records=pending)
    assert lines[0].startswith(TRUST_HEADING) and lines[2].startswith("Not answered yet")
    assert "Pending: rung double, rung noclip, rung normalised, SB3 at 10 runs" in lines[4]
    partial = _records([60.5, None, None, None, 54, 53])
    assert trust_answer(partial).startswith("Our code, configured as SB3's DQN, scores as SB3 does (train reading")
    full = _records([60.5, 60.4, 53, 53.1, 54, 53])
    answer = trust_answer(full)
    assert "No gradient clipping instead of norm 10 (an open choice of ours) moves the level down" in answer
    assert trust_markdown(records=full, figure_links=False)[2] == answer
    assert trust_answer(_records([48, None, None, None, 54, 53])).startswith(
        "Our code, configured as SB3's DQN, scores below SB3")
    fig = ladder_figure(full)
    assert len(fig.axes[0].lines) >= 2  # SB3's level and the paper's 59 %


def test_the_rival_reading_is_told_per_memory_from_its_file(tmp_path):
    import json

    from famula_lib.experiments.paper.trust_report import rival_lines
    from famula_lib.experiments.studies.score_reading import reading_path

    assert all("pending" in line for line in rival_lines(tmp_path))
    path = reading_path("goal_tutoring_penalty", "full", WORLD, tmp_path, "replay100k", rival=True)
    path.parent.mkdir(parents=True)
    modes = _modes(53, 20, 22, 22)
    path.write_text(json.dumps({"scores": {m: v.tolist() for m, v in modes.items()}, "run_ids": list(range(8, 25)),
                                "git_commit": "abc1234"}))
    lines = rival_lines(tmp_path)
    assert lines[0].startswith("- replay 100,000 (17 networks, runs 8-24, at abc1234): learning within the episode.")
    assert "e keeps" in lines[0] and ": loses" in lines[0] and "pending" in lines[1]
