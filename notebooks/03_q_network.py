# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 03 · Q-network (Section IV): the network, Double DQN's target, replay, ELU against ReLU
#
# > *"To estimate the Q function we implemented a 6 layer neural network (Figure 3) similar to the deep q-learning
# > network (DQN) in [6], which estimates the expected discounted future reward for each of the 6 actions."*
# > (Section IV)
#
# This notebook shows the network of Fig. 3 and measures two of Section IV's claims on agents trained here:
#
# * **C3**: Double DQN (eq. 5) limits *"the overestimation of action-values conventional Q-learning is known for"*
#   (Section III), against plain DQN's target (eq. 4);
# * **C2**: ELU rather than ReLU, because with ReLU *"the activations of up to 1/4 of the network became constantly
#   negative"*.
#
# Its numbers go to `results/<profile>/q_network.json`, which notebook 08 reads to judge both claims. The learner is
# `famula_lib/learner/agent.py`, the network `famula_lib/learner/network.py`, the measurements `famula_lib/experiments/studies/q_network_study.py`.

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | teach | full: runs x episodes of each trained agent (famula_lib/experiments/studies/model_study.py)
seed = 0  # the runs' seeds derive from it; every agent below uses the same ones

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, seed=int)  # stops on an unknown or ill-typed parameter

# %%
import time

import matplotlib.pyplot as plt
import numpy as np

from famula_lib.experiments.studies.model_study import q_network_study_size, value_horizon
from famula_lib.experiments.runs.results_file import q_network_results_path, write_results
from famula_lib.experiments.studies.q_network_study import (
    greedy_value_drift,
    layer_table,
    q_network_summary,
    replay_sample_stats,
    train_probed,
)
from famula_lib.experiments.registry.settings import BEST, get_setting
from famula_lib.learner.network import QNetwork, parameter_count
from famula_lib.artifact.notebook import code_version
from famula_lib.experiments.reading.plots import figure_path

size = q_network_study_size(profile)
setting = get_setting(BEST)  # the paper's best configuration, as notebooks 05-08 train it
config = setting.config()  # Double DQN, ELU, Boltzmann, L1, replay 1500, batches of 32, one update every 4 steps
env_kwargs = {"n_rays": setting.n_rays, "rewards": setting.rewards}
print(size)
print(f"setting {setting.name!r}: rewards {setting.rewards}, changes to DQNConfig's defaults {dict(setting.dqn)}")
print(f"each agent: {size.runs} runs x {size.episodes} episodes x {size.steps_per_episode} steps "
      f"(the paper's protocol: 25 x 100 x 1500)")

# %% [markdown]
# ## The network (Fig. 3)
#
# > *"The robot perceives its environment in terms of a 5-fold circular distance scan [...] Two successive
# > observations are concatenated into one 10 dimensional vector which is fed as input into the 6-layer network with 96
# > nodes per layer. [...] The network uses exponential linear units (ELU) in the first 5 layers and a linear
# > projection in the output"*
#
# $$s_t = o_{t-1} \oplus o_t \quad (8), \qquad
# f(x) = \begin{cases} x & x > 0 \\ \alpha (e^x - 1) & x \le 0 \end{cases} \quad (6), \qquad
# f_{ReLU}(x) = \max(0, x) \quad (7)$$
#
# The input is *"normalized to zero mean and unit variance with per-batch normalization"*: a training batch with its
# own statistics, a single state (when acting) with their running average (`famula_lib/learner/network.py` gives the details
# the paper leaves open). Q(s, . ; theta) gives all 6 actions' values in one pass.

# %%
print(QNetwork(10))
print()
print(f"{'layer':22s}{'inputs':>8s}{'outputs':>9s}  {'activation':30s}{'parameters':>11s}")
for row in layer_table(10, 6, config.hidden, config.layers, "ELU (eq. 6)"):
    print(f"{row['layer']:22s}{row['inputs']:8d}{row['outputs']:9d}  {row['activation']:30s}{row['parameters']:11,d}")
print(f"{'total':22s}{'':8s}{'':9s}  {'':30s}{parameter_count(10):11,d}")

# %% [markdown]
# ## The learner, written to be read
#
# One update of Double DQN, for one run, as `famula_lib/learner/reference.py` writes it: the network above as an
# `nn.Module`, autograd and `torch.optim.Adam`. It samples 32 transitions from the replay, computes the target of
# eq. 5 without gradients (the online network theta selects the next action, the target network theta^- evaluates it),
# and takes one Adam step on the loss
#
# $$L(\theta) = \frac{1}{32} \sum_i \mathrm{huber}\big(Q(s_i, a_i; \theta) - Y_i\big) + \lambda_1 \,
# \overline{|\theta|}$$
#
# with the L1 penalty on the mean |theta| over all weights and biases (Section V-C; L2 and dropout are options). Every
# tau steps theta^- becomes a copy of theta; actions come from eq. 9 or 10.
#
# The agents below train with `famula_lib/learner/agent.py` instead: R runs in lock-step, stacked weights, a
# hand-written backward pass and counter-based random streams. That is the same maths made fast:
# `tests/test_reference.py` starts both learners from the same weights, with the same transitions and random draws,
# and after 221 updates finds the same actions, weights and Q-values to float precision.

# %%
# NBVAL_CHECK_OUTPUT
import inspect

from famula_lib.learner.reference import ReferenceDQN

print(inspect.getsource(ReferenceDQN.learn))

# %% [markdown]
# ## Training the reference learner: one run, a few minutes
#
# The same learner, trained. `train_reference` (`famula_lib/learner/reference.py`) is its loop, for one run, written
# in the style of CleanRL's single-file DQN: it reads top to bottom, every hyperparameter is a field of `DQNConfig`
# (`famula_lib/learner/config.py`, which says for each one whether the paper gives it), and the paper's equation
# numbers stand beside the lines that implement them. What it learns from:
#
# > *"For deterministic policies we can reformulate Q(s, a) (Equation 2) recursively by the so called Bellmann
# > equation"* (Section IV)
#
# $$Q_\pi(s, a) = \mathbb{E}\big[r_t + \gamma\, Q_\pi(s_{t+1}, a_{t+1}) \mid s_t = s, a_t = a\big] \quad (3)$$
#
# (the paper prints $Q(s, a)$ inside the expectation; the recursion is on the next state and action). A Q-network
# turns eq. 3 into a regression: its estimate $Q(S_t, A_t; \theta)$ is pulled towards a target built from the next
# state's estimate, by the target network $\theta^-$ (a copy of $\theta$ every tau steps):
#
# $$Y^{DQN}_t = R_{t+1} + \gamma \max_a Q(S_{t+1}, a; \theta^-_t) \quad (4) \qquad
# Y^{Double}_t = R_{t+1} + \gamma\, Q\big(S_{t+1}, \arg\max_a Q(S_{t+1}, a; \theta_t); \theta^-_t\big) \quad (5)$$
#
# ```text
# Algorithm: Double DQN, one run (train_reference; its hyperparameters c = DQNConfig)
#  1: initialise the online network theta (Fig. 3), the target network theta^- <- theta,
#     and an empty replay D of capacity c.replay_capacity
#  2: for episode e = 0, 1, ..., E - 1:
#  3:     reset the world; s_0 = o_0 (+) o_0                                                 (8)
#  4:     for t = 0, 1, ..., 1499:
#  5:         T <- T_0 + (T_end - T_0) min(1, (e + t / 1500) / c.anneal_episodes)        linear annealing
#  6:         a_t ~ softmax((Q(s_t, . ; theta) - max_a Q(s_t, a; theta)) / T)                  (10)
#  7:         act in the world: observe r_{t+1}, s_{t+1} = o_t (+) o_{t+1}, and whether a hand moved
#  8:         D <- D + (s_t, a_t, r_{t+1}, s_{t+1}, terminated)        the oldest leaves when D is full
#  9:         every c.tau steps: theta^- <- theta                                       target copy
# 10:         once c.learning_starts transitions are stored, every c.train_frequency steps:
# 11:             sample c.batch_size = 32 transitions (s, a, r, s', d) from D, uniformly
# 12:             Y <- r + gamma (1 - d) Q(s', argmax_a Q(s', a; theta); theta^-)     (5), no gradient
# 13:             L <- mean huber(Q(s, a; theta) - Y) + lambda_1 mean |theta|           (L1, Section V-C)
# 14:             theta <- theta - Adam step on grad_theta L
# 15:     score_e <- % of the episode's 1500 steps in which a clock hand moved             (Section V)
# ```
#
# Lines 6-9 are `act` and `observe`, lines 11-14 `ReferenceDQN.learn` printed above. The loop itself is the next
# cell, **yours to edit**: `train_loop` is `train_reference` (`famula_lib/learner/reference.py`) without its progress
# bar, returning the trained agent too; `tests/test_notebook_loop.py` checks that, as committed, it trains exactly
# as `train_reference` does. Change a line (learn only every 4 steps, act greedily from the start, drop the target
# copy), run it and the training cell after it, and compare the curve with the committed one.

# %%
from famula_lib.experiments.studies.reference_run import (
    TEACHING_CHANGES,
    TEACHING_WORLD,
    random_band,
    run_reading,
    save_gif,
    teaching_config,
    teaching_run,
    training_figure,
    watch,
    world_env_factory,
)
from famula_lib.learner.reference import RECORD_FIELDS, ReferenceDQN
from famula_lib.learner.streams import env_seed, run_seed


def train_loop(c, make_env, episodes, steps_per_episode=1500, seed=0, verbose=False):
    """One run of Double DQN (c: the DQNConfig); returns the per-episode records and the trained agent."""
    T = steps_per_episode
    env = make_env()
    obs, _ = env.reset(seed=env_seed(seed, 0, 0))
    agent = ReferenceDQN(c, obs_dim=len(obs), n_actions=int(env.action_space.n), seed=run_seed(seed, 0))
    records = {name: np.zeros(episodes) for name in RECORD_FIELDS}
    updates = 0
    for episode in range(episodes):
        start = time.perf_counter()
        obs, _ = env.reset(seed=env_seed(seed, 0, episode))  # s_0 = o_0 (+) o_0, eq. 8
        moved, losses, episode_return, resets = 0, [], 0.0, 0
        for t in range(T):
            action, _ = agent.act(obs, progress=episode + t / T)  # eq. 9 or 10, annealed over c.anneal_episodes
            next_obs, reward, terminated, truncated, info = env.step(action)
            moved += bool(info["moving"])  # what the paper's score counts
            episode_return += float(reward)
            agent.observe(obs, action, reward, next_obs, terminated)  # into the replay D; every c.tau: theta^- <- theta
            loss = agent.learn()  # once c.learning_starts are stored, every c.train_frequency steps: eq. 5, one Adam step
            if loss is not None:
                losses.append(loss)
                updates += 1
            obs = next_obs
            if (terminated or truncated) and t + 1 < T:  # an episode that ends early starts again
                resets += 1
                obs, _ = env.reset(seed=env_seed(seed, 0, episode, resets))
        records["episode"][episode] = episode + 1
        records["score"][episode] = 100.0 * moved / T
        records["td_loss"][episode] = float(np.mean(losses)) if losses else float("nan")
        records["return"][episode] = episode_return
        records["exploration"][episode] = agent.exploration.parameter(episode + 1)
        records["updates"][episode] = updates
        records["seconds"][episode] = time.perf_counter() - start
        if verbose:
            print(f"episode {episode + 1:4d}  score {records['score'][episode]:5.1f} %  TD loss "
                  f"{records['td_loss'][episode]:.4f}  return {episode_return:8.1f}  "
                  f"{agent.exploration.name} {records['exploration'][episode]:.3f}  "
                  f"{records['seconds'][episode]:.1f} s")
    return records, agent

# %% [markdown]
# **Where it learns.** Not every world lets one run learn in minutes. Notebook 04's learnability map trained the
# paper's learner along the fingertip's drive: learning is fastest at high drive with a long replay. At 100 mN
# (`drive_100mN`) with a replay of 100,000 transitions its 4 runs rose from the random policy's ~19 % to ~37 % at
# episode 10 and ~77 % over episodes 31-40; in `plausible` (25 mN), the world of the agents below, nothing learned in 100
# episodes. So the teaching run trains in `drive_100mN`, with the long replay and, so that a run of a few minutes
# shows the learned policy rather than mostly exploration, Boltzmann's temperature annealed over 5 episodes instead of
# 10 (`TEACHING_CHANGES`; everything else is the paper's learner). The run's size is set by the profile (`smoke`: a
# few hundred steps, to check that it runs). The grey band is the random policy's score in the same world, mean +-
# one standard deviation over a few episodes (`random_band`, with `famula_lib/world/policies.py`'s `RandomPolicy`).
# From a shell: `python -m famula_lib.experiments.studies.reference_run --world drive_100mN --episodes 14 --replay 100000
# --anneal-episodes 5 --seed 0` (`--help` lists every hyperparameter).

# %%
teach_run = teaching_run(profile)
teach_config = teaching_config()
print(f"world {TEACHING_WORLD}: {teach_run.episodes} episodes x {teach_run.steps_per_episode} steps, seed {seed}; "
      f"changes to DQNConfig's defaults: {TEACHING_CHANGES}")
band = random_band(TEACHING_WORLD, teach_run.random_episodes, teach_run.steps_per_episode, seed=seed)
print(band)
t0 = time.perf_counter()
reference_records, reference_agent = train_loop(teach_config,
                                                world_env_factory(TEACHING_WORLD, teach_run.steps_per_episode),
                                                teach_run.episodes, teach_run.steps_per_episode, seed=seed,
                                                verbose=True)
print(f"{time.perf_counter() - t0:.0f} s of training, {reference_records['updates'][-1]:.0f} gradient updates")

fig = training_figure(reference_records, band, title=f"one run of the reference learner in {TEACHING_WORLD}",
                      anneal_episodes=teach_config.anneal_episodes)
fig.savefig(figure_path("q_network_reference_run.png", profile), dpi=120)
plt.show()

# %% [markdown]
# **How to read it.** The sentence below is computed from the run above (`run_reading`): how long the training score
# stays at the random policy's level while the temperature falls from 1 to 0.01 over the first 5 episodes, from
# which episode on it stays above the band, and where it ends. At the `quick` and `full` profiles (14 episodes of 1500 steps, about
# 15 s each on one core here) it shows learning; at the smoke profile the run is a few hundred steps and shows only
# that the loop runs. The TD loss may grow meanwhile: the targets it regresses on grow as rewards come more often, so
# a rising loss is not a failing learner. One run is one draw; notebook 04's map shows the spread over runs. This is
# the training score, with exploration (after the annealing T = 0.01 is nearly greedy). To see what the paper's
# 10-episode annealing does to the same run, predict it, then train it with `teaching_config(anneal_episodes=10.0)`.

# %%
print(run_reading(reference_records, band))

# %% [markdown]
# ## Watch the agent you just trained
#
# The network trained above plays one more episode from a start it has not trained on (`reset(seed=1000 + seed)`),
# greedily (argmax Q, no exploration), twice: once with **learning off** (the frozen network: what the *greedy*
# reading of notebooks 05-08 measures) and once with **learning on** (every transition stored and an update whenever
# one is due, as in training; a copy of the agent, so the first stays as trained). Each frame gives the time and the
# score so far. *Predict first:* which of the two keeps a hand moving longer?

# %%
import copy

from IPython.display import Markdown, display

from famula_lib.experiments.runs.records import REPO_ROOT

watched = {}
for learning in (False, True):
    frames, score, updates = watch(copy.deepcopy(reference_agent) if learning else reference_agent,
                                   world_env_factory(TEACHING_WORLD, teach_run.steps_per_episode),
                                   teach_run.steps_per_episode, seed=1000 + seed, learning=learning,
                                   label=f"learning {'on' if learning else 'off'}  ")
    name = f"q_network_watch_learning_{'on' if learning else 'off'}.gif"
    watched[learning] = save_gif(frames, figure_path(name, profile))
    print(f"learning {'on' if learning else 'off'}: {score:.1f} % of the steps with a hand moving ({updates} updates)")
display(Markdown("".join(f"![the trained agent, learning {'on' if k else 'off'}](../../{p.relative_to(REPO_ROOT)}) "
                         for k, p in watched.items())))

# %% [markdown]
# ## Training the agents, briefly
#
# Three agents of `size.runs` runs each, batched in lock-step (`famula_lib/learner/training.py`), all with the same seeds,
# hence the same initial weights and the same first episode, and all in the paper's best setting as the Table I runs
# of notebooks 05-08 train it (all rewards, Boltzmann exploration, L1, replay of 1500, batches of 32, one update every
# 4 steps: `famula_lib/experiments/registry/settings.py`) but for one change each:
#
# | agent | target | activation |
# |---|---|---|
# | `elu` (the paper's) | Double DQN, eq. 5 | ELU, eq. 6 |
# | `dqn` | DQN, eq. 4 | ELU |
# | `relu` | Double DQN, eq. 5 | ReLU, eq. 7 |
#
# This is far shorter than the paper's 100 episodes (see the sizes above): enough to see the mechanisms, not the final
# scores (Table I is notebook 08's). After every episode a probe records which hidden units activated on the states
# in the replay buffer (below).

# %%
studies, seconds = {}, {}
for name, cfg in (("elu", config), ("dqn", config.replace(target="dqn")), ("relu", config.replace(activation="relu"))):
    t0 = time.perf_counter()
    studies[name] = train_probed(cfg, size, seed=seed, env_kwargs=env_kwargs)
    seconds[name] = time.perf_counter() - t0
    sc = studies[name].scores
    print(f"{name:5s}: {seconds[name]:6.1f} s; training score of the last episode {sc[:, -1].mean():5.1f} % "
          f"(runs: {np.round(sc[:, -1], 1)})")
elu, dqn, relu = studies["elu"], studies["dqn"], studies["relu"]

# %% [markdown]
# ## Double DQN's target (eq. 5) against DQN's (eq. 4)
#
# > *"Because of the max operation in the target, Q-learning and DQN tend to overestimate action values [7]. We adapt
# > the idea of Double Q-learning [9] and decompose the max operation in the target into action selection and action
# > evaluation."*
#
# $$Y^{DQN}_t = R_{t+1} + \gamma \max_a Q(S_{t+1}, a; \theta^-_t) \quad (4)$$
# $$Y^{Double}_t = R_{t+1} + \gamma\, Q(S_{t+1}, \arg\max_a Q(S_{t+1}, a; \theta_t); \theta^-_t) \quad (5)$$
#
# Both on the same replay batch (32 transitions per run) of the `elu` agent, taken after every training episode: the
# target network theta^- evaluates, and in eq. 5 the online network theta picks the action. Where both networks pick
# the same action the targets agree; elsewhere eq. 4's is higher, by construction (a maximum is at least any one value).
# The gap is the upward bias that eq. 4 adds *per update*; fed back through the bootstrap, it accumulates. It depends
# on how far the online network has moved since the last copy (every tau = 1000 steps): an episode of 1500 steps that
# ends on a multiple of 1000 ends right after a copy, where both networks are equal and the gap is trivially 0. So we
# average over the other episodes (`target_age` > 0 steps since the copy).

# %%
ages = elu.target_age
gaps = elu.target_gaps()  # (runs, episodes)
stale = elu.stale()
print("episode:             " + "".join(f"{e + 1:8d}" for e in range(len(ages))))
print("steps since a copy:  " + "".join(f"{a:8d}" for a in ages))
print("mean eq. 4 - eq. 5:  " + "".join(f"{g:8.4f}" for g in gaps.mean(axis=0)))
used = gaps[:, stale] if stale.size else gaps
print(f"over the {stale.size} episode(s) with a stale target network: mean gap {used.mean():.4f} "
      f"(per run {np.round(used.mean(axis=1), 4)})")
targets = elu.targets[stale[-1] if stale.size else -1]  # one batch per run, at the last such episode
print(f"that batch: mean eq. 5 target {targets.double.mean():.3f}, mean eq. 4 target {targets.dqn.mean():.3f}; "
      f"online and target network pick the same next action in {targets.same_action.mean():.0%} of the transitions")

fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
lo, hi = min(targets.double.min(), targets.dqn.min()), max(targets.double.max(), targets.dqn.max())
a1.plot([lo, hi], [lo, hi], color="grey", lw=0.8)
for r in range(targets.dqn.shape[0]):
    a1.plot(targets.double[r], targets.dqn[r], ".", alpha=0.6)
a1.set(xlabel="Double DQN target (eq. 5)", ylabel="DQN target (eq. 4)", title="one replay batch per run, both targets")
a2.hist(targets.gap.ravel(), bins=30)
a2.set(xlabel="eq. 4 - eq. 5", ylabel="transitions", title="the max operation's upward bias")
fig.tight_layout()
fig.savefig(figure_path("q_network_targets.png", profile), dpi=120)
plt.show()

# %% [markdown]
# ## Overestimation: the Q-values against the returns they predict
#
# The gap above is eq. 4's bias on one batch, with the other network's values held fixed. Its consequence shows in the
# values an agent ends up with. Two views, for the `elu` agent (trained with eq. 5) and the `dqn` agent (eq. 4), which
# differ in nothing else:
#
# * the mean greedy value $\max_a Q(s, a)$ over the states in the replay buffer, after every episode (as in van Hasselt
#   et al.'s comparison of DQN and Double DQN);
# * each run's greedy policy (eq. 9; no exploration, no learning) played from a start no training episode used, its
#   estimate Q(s_t, a_t) against the discounted return G_t it then observes (eq. 1 from step t on; the rollout runs
#   `value_horizon` more steps so that every G_t is complete to within 1e-3 / (1 - gamma)). Q - G > 0 is
#   overestimation.
#
# With the few episodes trained here the values are far from settled and a greedy policy that pushes into a wall
# collects penalties its Q-values do not foresee, so these numbers are indicative, not a verdict on their own.

# %%
print(f"greedy evaluation: {size.eval_steps} steps compared, {value_horizon(config.gamma)} more to complete G_t")
drift = {name: greedy_value_drift(studies[name].agent, size.eval_steps, seed=seed, env_kwargs=env_kwargs)
         for name in ("elu", "dqn")}
for name, d in drift.items():
    label = "Double DQN (eq. 5)" if name == "elu" else "DQN (eq. 4)       "
    print(f"{label}: mean max_a Q on its replay states {studies[name].mean_max_q[:, -1].mean():7.3f}; greedy "
          f"rollout: mean Q {d.q_taken.mean():7.3f}, mean G {d.returns.mean():7.3f}, Q - G {d.drift().mean():7.3f} "
          f"(median run {np.median(d.drift()):.3f}; runs: {np.round(d.drift(), 2)}), score {d.scores.mean():.1f} %")

fig, (a0, a1, a2) = plt.subplots(1, 3, figsize=(14, 3.8), gridspec_kw={"width_ratios": [1, 1.4, 0.8]})
steps = np.arange(size.eval_steps)
for k, (name, d) in enumerate(drift.items()):
    label = "Double DQN" if name == "elu" else "DQN"
    mq = studies[name].mean_max_q
    episodes = np.arange(1, mq.shape[1] + 1)
    a0.plot(episodes, mq.T, color=f"C{k}", lw=0.6, alpha=0.5)
    a0.plot(episodes, mq.mean(axis=0), color=f"C{k}", lw=2, label=label)
    a1.plot(steps, d.q_taken[0], color=f"C{k}", lw=0.9, label=f"{label}: Q(s_t, a_t)")
    a1.plot(steps, d.returns[0], color=f"C{k}", lw=0.9, ls="--", label=f"{label}: observed G_t")
    a2.plot(np.full(d.drift().size, k) + np.linspace(-0.1, 0.1, d.drift().size), d.drift(), "o", color=f"C{k}")
    a2.plot([k - 0.2, k + 0.2], [d.drift().mean()] * 2, "k-", lw=2)
a0.set(xlabel="training episode", ylabel="mean max_a Q(s, a)", title="value estimates on the replay's states")
a0.legend(fontsize=8)
a1.set(xlabel="step of the greedy rollout", ylabel="value", title="run 0, greedy: estimate against outcome")
a1.legend(fontsize=7)
a2.axhline(0, color="grey", lw=0.8)
a2.set(xticks=[0, 1], xticklabels=["Double DQN\n(eq. 5)", "DQN\n(eq. 4)"], ylabel="mean Q - G per run",
       xlim=(-0.5, 1.5), title="greedy overestimation")
fig.tight_layout()
fig.savefig(figure_path("q_network_value_drift.png", profile), dpi=120)
plt.show()

# %% [markdown]
# **How to read it.** Compare the two agents' mean value estimates on their replay states (printed above, per run):
# where the agent trained with eq. 4 holds higher values than the one trained with eq. 5 while its greedy policy earns
# no more, that is the upward drift that Double DQN is meant to limit. The greedy rollouts are noisier: a greedy
# policy that pushes into a wall collects penalties its Q-values do not foresee, and one or two such runs can set the
# mean, so compare the median runs as well.

# %% [markdown]
# ## Experience replay
#
# > *"We trained in batches of 32 examples sampled uniformly from buffered experiences which consists of transitions
# > from the last 1500 time-steps. This so called 'experience replay' breaks correlation in strongly correlated data such
# > as time-series in reinforcement learning by storing samples in a fixed-size buffer and training on random (mostly
# > non-successive) subsamples."*
#
# Each run has its own ring buffer (`famula_lib/learner/replay.py`). Below, the ages of the transitions that 200 batches of
# 32 draw from the `elu` agent's buffer at the end of training: uniform over the last 1500 steps (2.5 minutes of play),
# and how often two transitions of one batch are successive time-steps.

# %%
stats = replay_sample_stats(elu.agent, batch_size=config.batch_size, n_batches=200, seed=seed)
print(f"capacity {stats['capacity']}, stored {stats['size']} transitions per run, batch of {config.batch_size}; "
      f"a stored state has shape {tuple(elu.agent.replay.states.shape[2:])}")
print(f"mean age {stats['ages'].mean():.0f} steps (uniform: {(stats['size'] - 1) / 2:.0f}); "
      f"successive pairs among a batch's sorted transitions: {stats['successive_fraction']:.1%}")
fig, ax = plt.subplots(figsize=(6, 3))
ax.hist(stats["ages"].ravel(), bins=30)
ax.set(xlabel="age of a replayed transition (time-steps)", ylabel="draws", title="uniform replay of the last 1500 steps")
fig.tight_layout()
fig.savefig(figure_path("q_network_replay.png", profile), dpi=120)
plt.show()

# %% [markdown]
# ## ELU against ReLU: units that never activate
#
# > *"[...] instead of the originally proposed ReLU activations because we found that due to the sparse but strong
# > updates in this setting the activations of up to 1/4 of the network became constantly negative. ReLUs can not
# > recover from constantly negative input because the gradient is zero which leads to vanishing updates."*
#
# A hidden unit is counted as **dead** on a set of states when its pre-activation is <= 0 for every one of them. The
# states are those in the run's replay buffer (the last 1500 it acted in), normalised as when acting. For ReLU such a
# unit outputs 0 with gradient 0 on all of them: no update can reach its incoming weights through these states. For ELU
# the same unit outputs a negative value with gradient e^x > 0, so it can recover; we count it the same way to compare.
# The `relu` and `elu` agents start from the same weights; we also count at initialisation (the initial networks on
# the first episode's states, normalised by their own statistics). Only the first layer is then identical in both:
# deeper layers see different inputs, since ELU passes negative values on where ReLU passes zeros.

# %%
for name, study in (("relu", relu), ("elu", elu)):
    final = study.final_dead()
    per_layer = study.dead[:, -1].mean(axis=0)
    print(f"{name:4s}: at initialisation {study.dead_init.mean():.1%}; after {size.episodes} episodes "
          f"{final.mean():.1%} of the {config.layers} x {config.hidden} hidden units (largest run {final.max():.1%}); "
          f"per layer {np.round(100 * per_layer, 1)} %")

fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.8))
layers = np.arange(1, config.layers + 1)
for k, (name, study) in enumerate((("ReLU (eq. 7)", relu), ("ELU (eq. 6)", elu))):
    d = 100 * study.dead[:, -1]  # (runs, layers)
    a1.bar(layers + (k - 0.5) * 0.38, d.mean(axis=0), 0.38, color=f"C{k}", alpha=0.7, label=name)
    for r in range(d.shape[0]):
        a1.plot(layers + (k - 0.5) * 0.38, d[r], ".", color="k", ms=3)
    episodes = np.arange(1, study.dead.shape[1] + 1)
    by_run = 100 * study.dead.mean(axis=2)  # (runs, episodes)
    a2.plot(episodes, by_run.T, color=f"C{k}", lw=0.6, alpha=0.5)
    a2.plot(episodes, by_run.mean(axis=0), color=f"C{k}", lw=2, label=f"{name}, mean of {by_run.shape[0]} runs")
a1.set(xlabel="hidden layer", ylabel="% units never active", xticks=layers,
       title=f"after {size.episodes} episodes (dots: runs)")
a1.legend()
a2.axhline(25, color="grey", ls="--", lw=1)
a2.text(1, 25.5, "the paper: up to 1/4", fontsize=8, color="grey")
a2.set(xlabel="training episode", ylabel="% of the network never active", title="over training",
       ylim=(0, max(30, float(100 * relu.dead.mean(axis=2).max()) + 3)))
a2.legend(fontsize=8)
fig.tight_layout()
fig.savefig(figure_path("q_network_dead_units.png", profile), dpi=120)
plt.show()

# %% [markdown]
# **How to read it.** A ReLU network has inactive units before any update: with the `nn.Linear` initialisation the
# deeper layers' pre-activations vary little over the narrow set of states that one episode visits, and a unit whose
# bias is negative stays negative on all of them. The claim is about what training does, so compare the count after
# training with the count at initialisation (both printed above). The paper reports "up to 1/4" of a ReLU network
# becoming constantly negative; ELU units that are negative on every state still get a gradient and can come back, as
# Section IV argues. The per-layer counts show where the units are lost. The profile sets the training's size (the
# full profile: a fifth of the paper's episodes, with 10 of its 25 runs).

# %% [markdown]
# ## The numbers for the report
#
# Notebook 08 reports claims C2 and C3 from this file, with the sizes and the code version that made them. The
# verdicts follow the report's rule for a claimed direction (`famula_lib/experiments/reading/tables.py`): *reproduced* when the 95 %
# bootstrap interval of the per-run difference excludes 0 on the claimed side, *not reproduced* when it excludes 0 on
# the other, *inconclusive* otherwise.
#
# * **C2**: ReLU minus ELU, the fraction of never-active hidden units after training.
# * **C3**: eq. 4 minus eq. 5, the mean value estimate max_a Q on the replay's states after training (the consequence
#   of the per-update gap, which is >= 0 by construction and so decides nothing by itself); and, as a second
#   reading, the greedy rollouts' Q - G.

# %%
summary = q_network_summary(profile, seed, size, relu, elu, dqn, drift["elu"], drift["dqn"], code=code_version())
summary["train_seconds"] = seconds
path = write_results(q_network_results_path(profile), summary)
print("written:", path.relative_to(path.parents[2]))
for key in ("dead_fraction_relu", "dead_fraction_relu_max", "dead_fraction_elu", "dead_fraction_elu_max",
            "overestimation_dqn_minus_double", "mean_max_q_double", "mean_max_q_dqn", "q_minus_return_double",
            "q_minus_return_dqn"):
    print(f"{key:34s} {summary[key]:.4f}")
for key in ("c2", "c3", "c3_greedy"):
    diff, low, high = summary[f"verdict_{key}_difference"]
    print(f"verdict {key:10s} {summary[f'verdict_{key}']:15s} difference {diff:+.4f} [{low:+.4f}, {high:+.4f}]")

# %% [markdown]
# **A caveat on C2 and C3.** These agents train in `plausible` (25 mN), where the paper's learner learns little: in
# the committed full-profile run (`results/full/q_network.json`: 10 runs x 20 episodes) the last training episode
# scored 1.6 % (`elu`), 1.7 % (`dqn`) and 1.0 % (`relu`), below the random policy's 3.1 % in that world (Table I's
# random row, 25 x 100 episodes), and the greedy rollouts of C3's second reading scored 0.2-0.3 %. So the dead units
# (C2) and the overestimation (C3) were measured on networks that had learned little about the clock: they show what
# ReLU and eq. 4's max do to a network under these updates, not what they do to one that has learned the task. The
# teaching run above shows where this learner does learn (`drive_100mN`, replay 100,000).
#
# **The same measurements on networks that learn** (issue "robust", item 4): the paper's best configuration in
# `drive_50mN` with a replay of 100,000, and its twins that differ in one choice each (ReLU; eq. 4), 10 runs each on
# seeds of their own, their final networks read by the same functions and judged by the same rules. Committed in
# `results/drive_50mN/multiverse/learning_networks.json` (`python -m famula_lib plan multiverse` makes it); read here,
# not retrained:

# %%
from famula_lib.experiments.studies.learning_networks import learning_networks_lines

display(Markdown("\n".join(learning_networks_lines())))

# %% [markdown]
# ## What we found

# %%
from IPython.display import Markdown, display

from famula_lib.experiments.reading.findings import q_network_findings

display(Markdown(q_network_findings(summary)))

# %% [markdown]
# ## Exercises: predict, then run
#
# Write your prediction down first, then check. The first takes a second; the other two change one line of the
# training cell and rerun the notebook from there, under `profile="quick"` (about a minute of training per agent; the
# last cell then rewrites `results/quick/q_network.json`, not the committed `results/full/` that notebook 08 reads).
#
# 1. **Counting the weights.** Predict `parameter_count(10, hidden=64)` (64 units per hidden layer instead of 96) and
#    `parameter_count(20)` (two frames of a 10-ray scan, as Fig. 2 draws it, instead of 5 rays). Check: run both
#    (`parameter_count` is imported above from `famula_lib.learner.network`).
# 2. **A smaller replay.** In the training cell, train the `elu` agent with `config.replace(replay_capacity=500)`
#    instead of `config`. Predict the two numbers of the experience-replay section: the mean age of a replayed
#    transition (today 749 steps) and the fraction of successive pairs in a sorted batch (today 2.0 %).
# 3. **A target network copied every episode.** Train the `elu` agent with `config.replace(tau=1500)` (the episode's
#    length) instead of `config`. Predict the rows "steps since a copy" and "mean eq. 4 - eq. 5" of the Double DQN
#    cell. Check: the printed table.
#
# <details><summary>Worked answers (open after predicting)</summary>
#
# 1. **17,734 and 39,846.** Each layer has inputs x outputs weights and one bias per output: 10 x 64 + 64, four
#    hidden-to-hidden layers of 64 x 64 + 64 and 64 x 6 + 6 sum to 17,734 (38,886 with 96 units). Twice as many rays
#    only widen the first layer: 10 more inputs x 96 = 960 more weights, 39,846.
# 2. **About 250 steps and about 6 %.** Uniform replay over the last 500 transitions gives ages uniform on 0-499,
#    mean 249.5. A batch of 32 uniform draws from N slots has neighbours one step apart with a probability of
#    about 32 / N: 2.1 % for N = 1500, 6.0 % for 500 (three times as often: still "mostly non-successive").
# 3. **Every age 0, every gap near 0.** With tau = 1500 the copy falls on the last step of every episode, when the
#    targets are taken, so the online and target networks are (nearly) the same network: they pick the same next
#    action almost everywhere and the two targets agree to ~1e-4, like the committed run's episodes 2, 4, ... with
#    age 0. The cell then finds no episode with a stale target network and averages over all of them. The
#    per-update bias of eq. 4 exists only while the two networks differ: Double DQN's benefit depends on tau.
#
# </details>

# %% [markdown]
# ## Provenance

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
