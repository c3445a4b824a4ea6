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
# # 04 · Reward structure (Section V-A)
#
# > *"Tutoring reward (r = 0.15) is given with 10% chance when the robot moves towards one of the clock hands. Goal
# > derived reward with magnitude r = 1 is given every time-step the robot achieves to move a clock hand. [...]
# > Penalty rewards are given when the robot tries to leave its operating area on the table (r = -1) or when the
# > robot stalls for more than 10 time-steps (r = -0.15)."*
#
# > *"Goal derived reward alone seems to be insufficient to learn a good policy. Goal derived reward in combination
# > with small tutoring rewards improves the performance of the learned models significantly and achieves the highest
# > maximum score of all models. [...] the average score [...] is best when all three reward signals are combined."*
#
# The three settings differ only in their reward signals (`famula_lib/world/rewards.py`; "towards" and "stalled" are
# defined there); all use Boltzmann exploration and L1 regularisation, the paper's best configuration. Each is trained
# under the profile's protocol (the paper: 25 runs x 100 episodes x 1500 steps), or loaded when its records exist.

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | full
seed = 0  # the settings' seed; every run's streams derive from (seed, run)

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, seed=int)

# %%
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from famula_lib.experiments.records import run_setting
from famula_lib.experiments.settings import get_protocol
from famula_lib.experiments.findings import reward_findings
from famula_lib.experiments.plots import figure_path, section_curves
from famula_lib.experiments.report import section_tables

protocol = get_protocol(profile)
names = ["goal", "goal_tutoring", "goal_tutoring_penalty", "random"]
records = {n: run_setting(n, profile, seed=seed) for n in names}
print(protocol)

# %% [markdown]
# ## Learning curves
#
# The score after every training episode (the percentage of its steps in which a hand moved), mean +- one standard
# deviation over runs. The grey band is the random policy (mean +- one standard deviation of its episodes), the dashed
# lines the paper's score_avg (named at the top edge when they lie above our range); the y axis fits our curves, and
# the narrow right-hand panel shows the same on the paper's 0-100 scale.

# %%
fig = section_curves(records, f"reward structure: training score per episode ({profile})")
fig.savefig(figure_path("reward_structure_curves.png", profile), dpi=120)
plt.show()

# %% [markdown]
# ## Table I rows of this section
#
# A run's score is the mean over its last 10 episodes (the paper does not say which episodes; see notebook 07), read
# on the training episodes and on the greedy evaluation episode played after each one.

# %%
tables = section_tables(records, "V-A")
display(Markdown(tables["table"]))

# %% [markdown]
# ## Where the fingertip went
#
# The fingertip's position in every step of each setting's last 10 episodes, over all runs, on an 8 x 8 grid over the
# operating area (the records' histograms), one colour scale for all panels. The fraction of steps in the outer
# ring of cells says how much of its time a policy spends against the boundary, where no hand can be reached.

# %%
from famula_lib.experiments.plots import occupancy_figure

last_occupancy = {r.setting.label: r.positions[:, -10:].sum(axis=(0, 1)) for r in records.values()}
fig = occupancy_figure(last_occupancy, f"fingertip occupancy, last 10 episodes, all runs ({profile})")
fig.savefig(figure_path("reward_occupancy.png", profile), dpi=120)
plt.show()

# %% [markdown]
# ## The paper's claims against our runs
#
# Verdict rules (`famula_lib/experiments/report.py`): *reproduced* when our 95 % bootstrap interval of the difference excludes 0
# on the paper's side and reaches the paper's difference; *direction only* when it excludes 0 on the paper's side but
# falls short of the paper's difference; *not reproduced* when it excludes 0 on the other side or excludes the paper's
# own difference; *inconclusive* otherwise.

# %%
for measure in ("train", "greedy"):
    print(f"reading: {measure} episodes")
    display(Markdown(tables[measure]))

# %% [markdown]
# ## Exercises: predict, then run
#
# Write your prediction down first, then check. Exercises 1 and 2 read the records already loaded (seconds); 3 trains.
# The readings are `famula_lib/experiments/report.py`'s, the rules
# [famula_lib/experiments/claims.py](../famula_lib/experiments/claims.py)'s.
#
# 1. **Which episodes count.** A run's score is the mean of its last 10 episodes. Predict how C6 (all three rewards
#    minus goal + tutoring) moves if it is the mean of *all* the episodes: run
#    `display(Markdown(section_tables(records, "V-A", last=100)["train"]))` (profile full: 100 episodes) and compare
#    with the table above (full: +1.4 [+1.0, +1.8], direction only).
# 2. **What would reproduce C6.** The paper's C6 is +6 points. With our interval +1.0 to +1.8 (25 runs, full), predict
#    the verdict if we had four times as many runs and the same mean: the interval about halves in width. Check by
#    rule: `verdict(Comparison(1.4, 1.2, 1.6, 0.9), 6)` (both from `famula_lib.experiments.report`).
# 3. **A quick run.** Run this notebook with `profile="quick"` (5 runs x 10 episodes, a few minutes here;
#    `make reproduce PROFILE=quick ONLY=04` writes it to `build/executed/quick/`, the committed copy stays). Predict
#    where the three reward settings lie against the random band, and whether C4-C6 keep their verdicts.
#
# <details><summary>Worked answers (open after predicting)</summary>
#
# 1. **Smaller, still direction only** (full: +0.9 [+0.8, +1.1]). The first episodes, while the temperature anneals
#    from 1 to 0.01, score near the random policy's 3 % for every setting; the settings part only as their policies
#    settle, so averaging in the early episodes pulls every setting towards 3 % and the differences towards 0.
# 2. **Still direction only.** The rule (`verdict`) asks for an interval that excludes 0 on the paper's side *and*
#    reaches the paper's difference; more runs narrow the interval around +1.4 and take it further from +6. More runs
#    cannot turn a small effect into the paper's large one; only a different result could.
# 3. **All at the random band, and not reproduced.** The quick profile's 10 episodes are the annealing phase, in
#    which every policy is still close to random. As a stand-in, the full records' runs 0-4 over their first 10
#    episodes give 3.2 % (goal), 3.1 % (+ tutoring), 2.4 % (all three) against random's 2.8 %. C4 even turns round
#    (+0.8 [+0.1, +1.4], goal alone ahead: *not reproduced*, the other side), and C5 and C6 hold 0 but exclude the
#    paper's +15 and +6: *not reproduced* too, by the rule's "excludes the paper's own difference". A verdict from 10
#    annealing episodes says little about learning; that is what the full profile is for.
#
# </details>

# %% [markdown]
# ## What we found
#
# Computed from the records above by `reward_findings` (`famula_lib/experiments/findings.py`), on the same readings
# and rules as the tables.

# %%
display(Markdown(reward_findings(records)))

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
