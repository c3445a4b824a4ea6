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
# # 02 · Model (Section III): returns, Q-values, policies, rewards
#
# > *"Reinforcement learning is a machine learning framework where learning is driven by the desire to maximize some
# > notion of cumulative reward R (Equation 1) [...] Deep Q-learning problems consist of three components."*
# > (Section III)
#
# The three components are a **reward** function with its discounted sum (eq. 1), an **action-value function**
# Q (eq. 2) and a **policy** that acts on Q (eqs. 9 and 10 of Section V-B). This notebook shows each of them on
# recorded episodes of the clock table: the return of a scripted episode, the Q-values that an untrained and a briefly
# trained network give its states, the action distributions of the two policies, and the four reward terms of
# Section V-A firing along one rollout. The code lives in `famula_lib/experiments/studies/model_study.py` (tested
# in `tests/test_model_study.py`), the learner in `famula_lib/learner/agent.py`.

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | teach | full: episode length and how long the network is trained (famula_lib/experiments/studies/model_study.py)
seed = 0  # seed of the recorded episodes and of the trained network

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, seed=int)  # stops on an unknown or ill-typed parameter

# %%
import matplotlib.pyplot as plt
import numpy as np
import torch

from famula_lib.experiments.studies.model_study import (
    EVENT_NAMES,
    constant_policy,
    discounted_return,
    discounted_returns,
    idle_policy,
    model_study_size,
    policy_probabilities,
    printed_boltzmann_probs,
    q_values_along,
    record_rollout,
    reward_event_counts,
    train_briefly,
    untrained_agent,
)
from famula_lib.world.env import ClockTableEnv
from famula_lib.experiments.registry.settings import BEST, get_setting
from famula_lib.learner.exploration import Exploration, q_entropy
from famula_lib.experiments.reading.plots import figure_path
from famula_lib.world.policies import RandomPolicy, ScriptedPolicy
from famula_lib.world.rewards import RewardParams

size = model_study_size(profile)
setting = get_setting(BEST)  # the paper's best configuration, as notebooks 05-08 train it
config = setting.config()  # DQNConfig's defaults (the paper's values where it gives them) and the tuned choices
print(size)
print(f"gamma = {config.gamma} (the paper gives none; an open choice of DQNConfig)")

# %% [markdown]
# ## The reward and its discounted sum (eq. 1)
#
# > *"A scalar reward function which gives the system positive or negative feedback r on how well it performs.
# > Future rewards are discounted by a factor gamma per timestep, giving precedence to current over later rewards."*
#
# $$R = \sum_t \gamma^t r_t \qquad (1)$$
#
# We record one episode of the scripted policy of notebook 01 (it reads the true state and pushes the long hand) with
# all reward signals on, and compute eq. 1 with `discounted_return(rewards, gamma)`. The return *from* step t on,
#
# $$G_t = \sum_{k \ge t} \gamma^{k-t} r_k = r_t + \gamma\, G_{t+1},$$
#
# is what Q(s_t, a_t) of eq. 2 estimates in expectation; `discounted_returns` computes every G_t by the recursion
# (G_0 is eq. 1). Near the episode's end G_t is truncated: the episode stops after 1500 steps, the sum with it.

# %%
T = size.episode_steps
env = ClockTableEnv(max_steps=T)  # all rewards: goal-derived, tutoring, penalties
episode = record_rollout(env, [("scripted", ScriptedPolicy(), T)], seed=seed)
r = episode.rewards
R = discounted_return(r, config.gamma)
G = {g: discounted_returns(r, g) for g in (0.9, config.gamma)}
assert np.isclose(G[config.gamma][0], R)
print(f"scripted episode: {T} steps, score {episode.score:.1f} % (steps in which a hand moved)")
print(f"undiscounted sum of rewards: {r.sum():.2f}")
print(f"eq. 1 with gamma = {config.gamma}: R = {R:.2f}   (with gamma = 0.9: {discounted_return(r, 0.9):.2f})")
print(f"bound r_max / (1 - gamma) = {1 / (1 - config.gamma):.0f} for a reward of 1 at every step")

fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
t = np.arange(T)
a1.plot(t, r, ".", ms=2)
a1.set(ylabel="reward r_t", title="rewards of a scripted episode (all reward signals on)")
for g, values in G.items():
    a2.plot(t, values, label=f"gamma = {g:g}")
a2.set(xlabel="time-step t", ylabel="return G_t", title="discounted return from each step on (G_0 is eq. 1)")
a2.legend()
fig.tight_layout()
fig.savefig(figure_path("model_returns.png", profile), dpi=120)
plt.show()

# %% [markdown]
# With gamma = 0.99 a reward 100 steps (10 s) ahead still counts 0.37 of a reward now; with 0.9 it counts 3e-5.
# The discount sets how far the Q-network must look ahead, and the largest return it can see,
# r_max / (1 - gamma) = 100.
#
# ## Q-values (eq. 2) of an untrained and a briefly trained network
#
# > *"An action-value function which assesses the value of the current states' partial observation s in terms of
# > expected discounted future reward a robot can maximally achieve when taking action a in current state s and
# > following the policy pi afterwards"*
#
# $$Q_\pi(s, a) = \mathbb{E}[r_t + \gamma r_{t+1} + \dots + \gamma^n r_n \mid s_t = s, a_t = a] \qquad (2)$$
#
# The network of Fig. 3 (notebook 03) gives all 6 actions' values of a state at once. Below, the states of the
# scripted episode above go through two networks with the same initial weights: one untrained, one trained by Double
# DQN for a few episodes of its own (one run, the paper's best setting as notebooks 05-08 train it: all rewards,
# Boltzmann, L1, one update every 4 steps). The untrained
# network's values are those of its random initial weights; its input normalisation has seen no batch yet, so it passes
# the raw distances (metres), and all states look alike to it. The trained network estimates what acting greedily on
# its own values would earn from these states, not what the scripted policy earns, so the scripted G_t (grey,
# right-hand axis) is a scale, not a target: a network that had learned to keep a hand moving would value these states
# near 100. The plot shows the first 300 steps (30 s); the numbers are over the whole episode.

# %%
untrained = untrained_agent(config, 1, env.observation_space.shape[0], seed=seed)
trainer = train_briefly(config, runs=1, episodes=size.train_episodes, steps=size.train_steps, seed=seed,
                        env_kwargs={"n_rays": setting.n_rays, "rewards": setting.rewards})
q_untrained = q_values_along(untrained, episode.states)[0]  # (T, 6)
q_trained = q_values_along(trainer.agent, episode.states)[0]
print(f"trained for {size.train_episodes} episode(s) of {size.train_steps} steps "
      f"({trainer.agent.updates} updates); training scores: "
      + ", ".join(f"{rec.scores[0]:.1f} %" for rec in trainer.records))
for name, q in (("untrained", q_untrained), ("trained", q_trained)):
    spread = q.max(axis=1) - q.min(axis=1)
    ent = q_entropy(torch.from_numpy(q)).numpy()
    print(f"{name:9s}: mean Q {q.mean():7.3f}, mean spread max - min over actions {spread.mean():.3f}, "
          f"mean entropy of softmax(Q) (eq. 11) {ent.mean():.3f} nats (uniform: {np.log(6):.3f})")

window = slice(0, min(T, 300))  # the first 30 s, to keep the 6 curves readable
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharex=True)
for ax, (name, q) in zip(axes, (("untrained", q_untrained), ("briefly trained", q_trained))):
    for a in range(q.shape[1]):
        ax.plot(t[window], q[window, a], lw=0.8, label=f"a = {a}" + (" (nothing)" if a == 5 else ""))
    ax.set(xlabel="time-step of the scripted episode", ylabel="Q(s_t, a)", title=f"{name} network")
axes[1].legend(fontsize=7, ncol=2)
twin = axes[1].twinx()  # the scripted policy's return, on its own scale
twin.plot(t[window], G[config.gamma][window], color="grey", lw=1, ls="--")
twin.set_ylabel("scripted G_t (dashed)", color="grey")
fig.tight_layout()
fig.savefig(figure_path("model_q_values.png", profile), dpi=120)
plt.show()

# %% [markdown]
# **What the briefly trained network shows**, computed from the run above (`brief_training_reading`,
# `famula_lib/experiments/studies/model_study.py`). This is the first world (`plausible`), where the paper's learner
# does not learn even in 100 episodes (notebook 04, and the first world's Table I in `paper_results.md`); here it is
# a few episodes of one run.

# %%
from famula_lib.experiments.studies.model_study import brief_training_reading

print(brief_training_reading([rec.scores[0] for rec in trainer.records], q_untrained, q_trained))

# %% [markdown]
# ## Two policies on the Q-values: epsilon-greedy (eq. 9) and Boltzmann (eq. 10)
#
# > *"A policy pi which determines the optimal action given the current state-action value assessment."*
#
# **Epsilon-greedy** (eq. 9) takes the greedy action $\arg\max_a Q(s_t, a)$ with probability $1 - \epsilon$ and a
# uniformly random action with probability $\epsilon$, so $\pi(a) = \epsilon / 6 + (1 - \epsilon)[a = a_{max}]$;
# epsilon decays linearly from 1 to 0.01 over the first 10 episodes.
#
# **Boltzmann** (eq. 10) is printed as
#
# $$\pi_t(a) = \frac{e^{Q(s_t, a) - Q(s_t, a_{max})} / T_t}{\sum_a e^{Q(s_t, a) - Q(s_t, a_{max})} / T_t},$$
#
# where the parenthesis is misplaced: T divides numerator and denominator alike and cancels, leaving softmax(Q) at
# every temperature. The text needs T to matter ("with temperatures close to zero, this exploration scheme behaves like
# Equation 9"), so we read the exponent as $(Q(s_t, a) - Q(s_t, a_{max})) / T_t$:
#
# $$\pi_t(a) = \mathrm{softmax}_a\big((Q(s_t, a) - Q(s_t, a_{max})) / T_t\big).$$
#
# Subtracting $Q_{max}$ changes nothing in the softmax; it keeps every exponential at most 1, so a small T cannot
# overflow. The paper gives no temperatures; ours (an open choice of `DQNConfig`) mirror epsilon's: 1 down to 0.01.
# Below, both policies on the trained network's Q-values of the scripted episode's state where they differ most.

# %%
t_star = int(np.argmax(q_trained.max(axis=1) - q_trained.min(axis=1)))
q_star = q_trained[t_star]
print(f"state of step {t_star}: Q = {np.round(q_star, 3)}")
epsilons, temperatures = (1.0, 0.5, 0.1, 0.01), (10.0, 1.0, 0.1, 0.01)
probs = policy_probabilities(q_star, epsilons, temperatures)
for label, p in probs.items():
    print(f"{label:15s} pi = {np.round(p, 3)}")
print("eq. 10 as printed, T = 0.01:", np.round(printed_boltzmann_probs(q_star, 0.01), 3))
print("eq. 10 as printed, T = 10:  ", np.round(printed_boltzmann_probs(q_star, 10.0), 3),
      " (the same: T cancels)")
for name, start, end in (("epsilon_greedy", config.epsilon_start, config.epsilon_end),
                         ("boltzmann", config.temperature_start, config.temperature_end)):
    ex = Exploration(name, start, end, config.anneal_episodes)
    print(f"{ex}: at episodes 0, 5, 10, 50: " + ", ".join(f"{ex.parameter(e):.3g}" for e in (0, 5, 10, 50)))

fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
width = 0.2
for ax, keys, title in ((axes[0], [f"epsilon = {e:g}" for e in epsilons], "epsilon-greedy (eq. 9)"),
                        (axes[1], [f"T = {x:g}" for x in temperatures], "Boltzmann (eq. 10, T inside the exponent)")):
    for i, key in enumerate(keys):
        ax.bar(np.arange(6) + (i - 1.5) * width, probs[key], width, label=key)
    ax.set(xticks=range(6), xlabel="action", title=title)
    ax.legend(fontsize=8)
axes[0].set_ylabel(f"pi(a | s) at step {t_star}")
fig.tight_layout()
fig.savefig(figure_path("model_policies.png", profile), dpi=120)
plt.show()

# %% [markdown]
# Epsilon-greedy ignores how much better the greedy action is: every other action gets epsilon / 6, whatever its
# value. Boltzmann weighs the actions by their values on the scale T: a large T against the spread of the Q-values
# gives near-uniform choice, a small one the greedy action. This is the adaptivity Section V-B credits it with: in a
# state where the values differ little it explores more than in one where one action stands out.
#
# ## The reward terms along a rollout (Section V-A)
#
# > *"Tutoring reward (r = 0.15) is given with 10% chance when the robot moves towards one of the clock hands. Goal
# > derived reward with magnitude r = 1 is given every time-step the robot achieves to move a clock hand. [...] Penalty
# > rewards are given when the robot tries to leave its operating area on the table (r = -1) or when the robot stalls
# > for more than 10 time-steps (r = -0.15)."*
#
# `famula_lib/world/rewards.py` defines each (the paper leaves open what "moves towards" and "stalls" mean; the module's
# docstring gives our reading). One rollout in four phases provokes all four terms: the scripted policy (goal and
# tutoring), random actions, a constant push along +x into the right-hand boundary (boundary penalty) and doing
# nothing (stall penalty).

# %%
phases = [
    ("scripted", ScriptedPolicy(), size.phase_steps[0]),
    ("random", RandomPolicy(seed), size.phase_steps[1]),
    ("push +x (into the wall)", constant_policy(0), size.phase_steps[2]),
    ("nothing", idle_policy, size.phase_steps[3]),
]
rollout = record_rollout(ClockTableEnv(max_steps=sum(n for *_, n in phases)), phases, seed=seed)
counts = reward_event_counts(rollout)
rp = RewardParams()
magnitude = {"goal": rp.goal_reward, "tutoring": rp.tutoring_reward, "boundary_penalty": rp.boundary_penalty,
             "stall_penalty": rp.stall_penalty}
print(f"{'phase':26s}" + "".join(f"{name:>18s}" for name in EVENT_NAMES) + f"{'sum of rewards':>16s}")
for label, a, b in rollout.phases:
    print(f"{label:26s}" + "".join(f"{counts[label][name]:18d}" for name in EVENT_NAMES)
          + f"{rollout.rewards[a:b].sum():16.2f}")
print("magnitudes:", magnitude)

fig, (a1, a2) = plt.subplots(2, 1, figsize=(11, 4.6), sharex=True, gridspec_kw={"height_ratios": [1.3, 1]})
steps = np.arange(len(rollout))
for i, name in enumerate(EVENT_NAMES):
    fired = np.flatnonzero(rollout.events[name])
    a1.plot(fired, np.full(fired.size, i), "|", ms=9, label=f"{name} ({magnitude[name]:+g})")
a1.set(yticks=range(len(EVENT_NAMES)), yticklabels=EVENT_NAMES, ylim=(-0.6, len(EVENT_NAMES) - 0.4),
       )
a1.set_title("reward terms firing along one rollout, in four phases", pad=16)
a2.step(steps, rollout.rewards, where="post", lw=0.8)
a2.set(xlabel="time-step", ylabel="reward r_t")
for ax in (a1, a2):
    for k, (label, a, b) in enumerate(rollout.phases):
        ax.axvspan(a, b, color=f"C{k}", alpha=0.08)
        if ax is a1:
            ax.text((a + b) / 2, 1.01, label, ha="center", va="bottom", fontsize=8, transform=ax.get_xaxis_transform())
fig.tight_layout()
fig.savefig(figure_path("model_reward_timeline.png", profile), dpi=120)
plt.show()

# %% [markdown]
# The goal-derived reward fires wherever a hand moves (including the steps it coasts on after a push), the tutoring
# reward sparsely on the way to a hand, the boundary penalty on every step the fingertip pushes against the wall, and
# the stall penalty once the fingertip has been at rest for more than 10 steps; a fingertip pressed against the wall is
# at rest too, so both penalties can fire together there. The rewards are summed: one step can earn
# 1 + 0.15 - 1 - 0.15.

# %% [markdown]
# ## What we found

# %%
from IPython.display import Markdown, display

from famula_lib.experiments.reading.findings import model_findings

display(Markdown(model_findings(counts, float(probs["T = 0.01"].max()),
                                bool(np.allclose(printed_boltzmann_probs(q_star, 0.01),
                                                 printed_boltzmann_probs(q_star, 10.0))))))

# %% [markdown]
# ## Exercises: predict, then run
#
# Write your prediction down first, then add a cell here and run it; each takes seconds. The functions are those
# imported at the top; the reward magnitudes and definitions are the fields of `RewardParams` in
# [famula_lib/world/rewards.py](../famula_lib/world/rewards.py).
#
# 1. **The discount's horizon.** Predict `discounted_return(np.ones(1500), 0.99)` and `discounted_return(np.ones(1500),
#    0.9)`: the return of an episode in which a hand moves at every one of its 1500 steps. Check: run both.
# 2. **The temperature's two ends.** Predict `policy_probabilities(q_star, (), (1000.0, 0.001))` for the state
#    `q_star` above: the Boltzmann policy (eq. 10 as we read it) at a very high and a very low temperature. Then
#    predict `printed_boltzmann_probs(q_star, 1000.0)`, eq. 10 as printed. Check: run them.
# 3. **A more patient stall penalty.** In the last code cell, give the rollout's environment
#    `reward_params=RewardParams(stall_steps=20)` (one argument of `ClockTableEnv(...)`; today 10). Predict the stall
#    penalty counts of the "push +x (into the wall)" and the "nothing" phases (profile quick or full, seed 0: 100
#    steps each; today they print 81 and 100). Check: the printed table.
#
# <details><summary>Worked answers (open after predicting)</summary>
#
# 1. **100.0 and 10.0.** A constant reward of 1 sums to (1 - gamma^1500) / (1 - gamma); gamma^1500 is 3e-7 for 0.99
#    and 0 for 0.9, so the sums are the bounds 1 / (1 - gamma) printed above. The discount, not the episode's length,
#    sets how far ahead the Q-values look: 1 / (1 - gamma) = 100 steps (10 s) for 0.99, 10 steps (1 s) for 0.9.
# 2. **Uniform, then greedy.** At T = 1000, (Q - Q_max) / T is about 0 for every action: 1/6 = 0.167 each, like
#    epsilon = 1. At T = 0.001 all the probability goes to the action of the largest Q (1.0, the others 0), like
#    epsilon = 0. Eq. 10 as printed gives softmax(Q) whatever T, the same numbers as at T = 0.01 and T = 10 above:
#    its T cancels, which is why we read it with T inside the exponent.
# 3. **71 and 100.** The penalty starts after 20 steps at rest instead of 10, so the wall phase loses 10 penalised
#    steps (81 becomes 71); the idle phase keeps all 100, because the fingertip pressed against the wall was already
#    at rest for more than 20 steps when the idle phase began, and the counter runs on. Goal, tutoring and boundary
#    counts do not change: `stall_steps` enters only the stall penalty.
#
# </details>

# %% [markdown]
# ## Provenance

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
