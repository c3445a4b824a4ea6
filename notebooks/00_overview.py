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
# # 00 · Overview: what the paper asks, what it claims, how to run this artifact
#
# **Paper.** *A Deep Reinforcement Learning Based Model Supporting Object Familiarization*, by Philipp Cimiano
# (Semantic Computing Group, CITEC, Bielefeld University), written within the FAMULA project ("This research is
# embedded in the FAMULA [2] project", Section II). The text we work from gives no venue and no year, so we cite it by
# title, author and institute. A simulated fingertip slides over a table and learns, by deep Q-learning alone, to keep
# a toy clock's two hands moving: a model of the infant's "propensity to systematically explore the connection between
# own actions and their perceptual consequences". The robot sees only star-shaped distance scans, acts with 6 discrete
# pushes, and is rewarded for *inducing change*.
#
# **The question.** Which reward structure, exploration strategy and regularisation let a Double DQN learn to keep the
# clock moving, measured as the percentage of time-steps in which a clock hand moves?
#
# ## The answer
#
# The screen that opens the README and `paper_results.md`, computed here from the committed records: each claim of the
# paper, the paper's number, ours with *the paper's learner* and ours with *the long memory* (the setups below).
#
# ## The setups you will meet
#
# The paper gives no physical constant of its world, so we had to choose one; the first choice was a world where
# nothing learns, and notebook 04's learnability map chose another by a rule fixed in advance. Four setups follow
# from that. Each notebook names the one it shows, by these names:
#
# | name | world (the fingertip's drive) | learner | memory (replay) | where you meet it |
# |---|---|---|---|---|
# | **the first world** | `plausible` (25 mN), fixed before any learning | the paper's, one update every 4 steps | 1500 steps | 01-04; the first Table I in `paper_results.md` |
# | **the paper's learner** | `drive_50mN`, chosen by notebook 04's rule | the paper's, one update per step | 1500 steps, the paper's | 05-08, Table I |
# | **the long memory** | `drive_50mN` | the same | 100,000 steps (our one change, pre-registered) | 05-08, Table I at 25 runs with a replay of 100,000 (a deviation from the paper's 1500) |
# | **the teaching run** | `drive_100mN` (100 mN), where one run learns in minutes | the same, exploration annealed over 5 episodes | 100,000 steps | 03's run; `PROFILE=teach` in 05-07 |
#
# Each setup has one best number, the mean of its best setting's runs over their last 10 episodes: the answer below
# gives it for the paper's learner and the long memory.

# %%
from IPython.display import Markdown, display

from famula_lib.experiments.paper.answer import answer_screen

display(Markdown(answer_screen()))

# %% [markdown]
# ## The paper's claims, one per line, and where this artifact tests each
#
# | # | claim (section) | tested in |
# |---|---|---|
# | C1 | The clock's hands are easier to move at their outer end (static friction, the law of the lever) and keep turning by inertia (II) | [01_scenario](01_scenario.ipynb) |
# | C2 | ELU instead of ReLU because up to 1/4 of a ReLU network's units became constantly negative (IV) | [03_q_network](03_q_network.ipynb) |
# | C3 | Double DQN limits the overestimation of action values (IV) | [03_q_network](03_q_network.ipynb) |
# | - | In which world can the paper's learner learn at all? The learnability map and the rule that chooses the world of Table I | [04_learnability](04_learnability.ipynb) |
# | C4 | Goal-derived reward alone is insufficient to learn a good policy: 47 / 38 % (V-A, Table I) | [05_reward_structure](05_reward_structure.ipynb) |
# | C5 | Adding tutoring rewards improves performance significantly and gives the highest maximum score, 69 % (V-A) | [05_reward_structure](05_reward_structure.ipynb) |
# | C6 | All three reward signals combined give the best average score, 59 % (V-A) | [05_reward_structure](05_reward_structure.ipynb) |
# | C7 | Boltzmann exploration clearly outperforms epsilon-greedy, 59 vs 39 % (V-B) | [06_exploration](06_exploration.ipynb) |
# | C8 | Epsilon-greedy explores only a limited area of the operating space (V-B) | [06_exploration](06_exploration.ipynb) |
# | C9 | L1 regularisation improves the differentiation of Q-values in opportunistic states (V-C) | [07_regularization](07_regularization.ipynb) |
# | C10 | L1 beats no regularisation, 59 vs 53 %; L2 is minimally worse than L1 (V-C) | [07_regularization](07_regularization.ipynb) |
# | C11 | Dropout (rho = 0.5) lowers performance drastically, to 5 % (V-C) | [07_regularization](07_regularization.ipynb) |
# | C12 | Table I and Figure 4 as a whole | [08_table_i_figure_4](08_table_i_figure_4.ipynb) |
#
# Links point at the executed notebooks (`notebooks/executed/NN_name.ipynb`); their
# sources are `notebooks/NN_name.py`, which `make lab` opens as notebooks. `paper_results.md` (at the repository's
# top) gives the verdict on each claim.
#
# ## How to run
#
# ```
# make reproduce                 # every notebook, headless (papermill), PROFILE=full: the paper's protocol
# make reproduce PROFILE=teach   # about 11 minutes: every setting trained small where the learner learns fast
# make reproduce PROFILE=quick   # the first world small: minutes, at the random band
# make test                      # pytest over tests/ and nbval over every notebook (PROFILE=smoke)
# make lab                       # JupyterLab; the notebooks' .py sources open as notebooks
# make site                      # the executed notebooks as an offline website, build/site/index.html
# ```
#
# Each notebook has one `parameters` cell; `profile` picks the size of everything it runs.

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | teach | full

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str)  # stops on an unknown or ill-typed parameter

# %%
# NBVAL_CHECK_OUTPUT
from famula_lib.experiments.registry.settings import PROFILES

for name, protocol in PROFILES.items():
    marker = "  <- this run" if name == profile else ""
    print(f"{name:6s} runs={protocol.runs:3d} episodes={protocol.episodes:4d} steps={protocol.steps_per_episode:5d}"
          f" calibration episodes={protocol.calibration_episodes:3d}{marker}")

# %% [markdown]
# ## The headline, computed from the committed records

# %%
# NBVAL_CHECK_OUTPUT
from famula_lib.experiments.paper.summary import headline

print(headline())

# %% [markdown]
# ## What each profile can show, and what it costs
#
# | profile | size | what it can show | time here (2 cores) |
# |---|---|---|---|
# | `smoke` | 2 runs x 2 episodes x 100 steps | that every cell runs (the tests and nbval use it); nothing is learned | seconds per notebook |
# | `quick` | 5 runs x 10 episodes x 1500 steps in the first world | the annealing phase only: scores stay at the random band | about 4 min for the first world's notebooks (measured 2026-12-12) |
# | `teach` | 2 runs x 12 episodes x 1500 steps of every setting in `drive_100mN`, a replay of 100,000, the temperature annealed over 5 episodes | learning: in notebooks 05-07 the curves leave the random band for good from episode 4-10 and end at 31-56 % by episode 12 (the random policy: 20 %), dropout's below it (measured at b4a1517); notebook 03's reference run the same. Not which setting is better: 2 runs cannot say. Everything else is read from the committed records | 655 s for `make reproduce PROFILE=teach` from a fresh clone of d27e947 (after 154 s of `make setup`): about 5 min of training on both cores, then 342 s of notebooks, 03's reference run included (measured 2026-12-17, nothing else running) |
# | `full` | 25 runs x 100 episodes x 1500 steps, the paper's | the committed records: Table I in every world and at replay 100,000, the claims | about 29 min of notebooks on a fresh clone, 22 of them notebook 03's retraining (measured 2026-12-22, 2 cores shared with two training runs; `docs/reproducing.md`); about 9 h of training from nothing, plus the paper-scale table |
#
# Notebook 03 also trains the reference learner once on the clock, where it visibly learns (world `drive_100mN`, a
# replay of 100,000: 14 episodes at `quick` and `full`, about 4.3 minutes of one core measured on 2026-12-17; 10 at
# `teach`).
#
# ## Exercises: predict, then run
#
# 1. **How big is a profile?** *Predict:* how many environment steps does the `full` profile train per setting, and
#    how many does `quick`? *Check:* the table of profiles printed above; then `python -m famula_lib list`.
# 2. **Where does a claim live?** Pick C7 (Boltzmann against epsilon-greedy). *Predict:* which two settings of Table I
#    does it compare, and which reading decides it? *Check:* `famula_lib/experiments/reading/claims.py` (`TABLE_CLAIMS`) and
#    `famula_lib/experiments/reading/relative.py` (`PRIMARY_READING`), then its row in `paper_results.md`.
# 3. **A run of your own.** *Predict:* will `make reproduce PROFILE=quick` change `notebooks/executed/` or
#    `paper_results.md`? *Check:* run it (about 4 minutes here), then `git status`.
#
# <details><summary>Worked answers</summary>
#
# 1. Full: 25 x 100 x 1500 = 3,750,000 steps per setting; quick: 5 x 10 x 1500 = 75,000.
# 2. `goal_tutoring_penalty` (Boltzmann) against `epsilon_greedy`, both with all rewards and L1. The train reading
#    is the paper's (Figure 4's caption), and the relative reading decides (the effect as a fraction of
#    epsilon-greedy's level); the greedy and absolute readings are shown beside it.
# 3. No. A smaller profile writes to `build/executed/quick/`, `figures/quick/` and `build/paper_results_quick.md`;
#    only the full profile writes the committed copies.
#
# </details>

# ## Provenance

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
